"""Settings of the whole test suite."""

import os

# The suite evaluates the optimal-control NLP symbolically: its results do not depend on what a
# cache holds, and it does not start a compiler for each NLP it builds (tests/test_compiled_nlp.py
# sets the policy it tests).
os.environ.setdefault("LONGJUMP_OCP_NLP_COMPILE", "off")
