"""The solvers' console output, kept off the user's terminal unless asked for.

CasADi routes the messages of IDAS ("the corrector convergence failed ...", "mxstep steps taken ...")
through Python's ``sys.stdout``/``sys.stderr``. They are the solvers' own bookkeeping: a failure that
matters reaches the caller as an exception and becomes a status with its reason, and a recovered
step needs no word. With ``LONGJUMP_OCP_DEBUG=1`` (what ``longjump-ocp --debug`` sets for its run)
they are shown.
"""

from __future__ import annotations

import contextlib
import io
import os
from collections.abc import Iterator

#: The environment variable that shows tracebacks and the solvers' console output.
DEBUG_ENV = "LONGJUMP_OCP_DEBUG"


def debugging() -> bool:
    return os.environ.get(DEBUG_ENV, "") not in ("", "0")


@contextlib.contextmanager
def solver_output_hidden() -> Iterator[None]:
    """Inside the block, what the solvers print is dropped (kept with :data:`DEBUG_ENV` set)."""
    if debugging():
        yield
        return
    sink = io.StringIO()
    with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
        yield


def quietly(f, *args, **kwargs):
    """``f(*args, **kwargs)`` with the solvers' console output hidden."""
    with solver_output_hidden():
        return f(*args, **kwargs)


class Stages:
    """Counts the stages of a long run for a ``progress(done, total, text)`` callback (None: silent):
    ``tell(text)`` reports the current stage, ``tell(text, 1)`` one stage done."""

    def __init__(self, progress, total: int):
        self.progress, self.done, self.total = progress, 0, total

    def tell(self, text: str, step: int = 0) -> None:
        self.done += step
        if self.progress is not None:
            self.progress(self.done, self.total, text)
