"""The planners' optional compiled kernels (C extensions built by ``pip install``), or None.

Each name is the compiled module, or None when it was not built (no C compiler at install time)
or when the environment sets ``HANDWRITE_NO_C=1``; the callers then run the Python code that the
C code reproduces bit for bit (tests/planners/test_cscan.py, test_cjerk.py). Callers read the name at call time
(``_accel.cscan``), so a test or bench may set it to None to select the Python path.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType

__all__ = ["cjerk", "cscan"]

cjerk: ModuleType | None
"""planners._cjerk: the dense jerk check's kernel (``planners.dense_check.check_ratios_c``)."""
cscan: ModuleType | None
"""planners._cscan: TOPP-RA's rows and recursions (``planners.path_speeds``) and ``TimedPiece.time_at``."""


def _compiled(name: str) -> ModuleType | None:
    """``planners.<name>``, or None where it was not built or HANDWRITE_NO_C=1."""
    if os.environ.get("HANDWRITE_NO_C") == "1":
        return None
    try:
        return importlib.import_module(f"planners.{name}")
    except ImportError:
        return None


cjerk = _compiled("_cjerk")
cscan = _compiled("_cscan")
