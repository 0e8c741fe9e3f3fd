"""The paper apart from the engine: Seyfarth, Blickhan & Van Leeuwen (2000), J. Exp. Biol. 203, 741-750.

- :mod:`.targets`: every number the paper reports that the replication checks, each once, with where
  in the paper it is and the tolerance of its verdict; the paper's cases.
- :mod:`.replicate`: runs the cases (:func:`replicate` writes the report folder); :mod:`.cases` the
  readings and the computed data; :mod:`.verdicts` the rows; :mod:`.compare` the verdict helpers;
  :mod:`.figures` and :mod:`.markdown` the report's figures and text.
- :mod:`.fig7`: Fig. 7 by optimisation and sweeps; :mod:`.sensitivity`: the gradient report with the
  paper's one-at-a-time changes.

The core package never imports this one (a test holds the line); this package may import anything.
"""

from . import targets
from .fig7 import load_fig7, run_fig7
from .fig7 import save as save_fig7
from .sensitivity import PAPER_CHANGES, build_report

# The function replicate lives in .replicate (importing it here would hide the module of that name).
__all__ = ["PAPER_CHANGES", "build_report", "load_fig7", "run_fig7", "save_fig7", "targets"]
