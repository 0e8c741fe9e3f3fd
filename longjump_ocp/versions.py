"""The versions a result records: the package's own and those of the libraries that computed it.

This module imports nothing of the package, so every layer (the result folders, the data files
that name their maker) reads it.
"""

from __future__ import annotations

import platform


def package_version(unknown: str = "0+unknown") -> str:
    """The installed longjump-ocp's version, ``unknown`` for a source tree never installed."""
    from importlib import metadata  # (here: ~17 ms of start-up that most commands never need)

    try:
        return metadata.version("longjump-ocp")
    except metadata.PackageNotFoundError:
        return unknown


def versions() -> dict:
    """{library: version} of longjump-ocp, CasADi, NumPy and Python, as a result folder records them."""
    import casadi as ca  # lazy: reading or checking a result folder needs no CasADi (start-up time)
    import numpy as np

    return {"longjump_ocp": package_version("unknown (not installed)"), "casadi": ca.__version__,
            "numpy": np.__version__, "python": platform.python_version()}
