"""The planners' optional compiled kernels (C extensions built by ``pip install``), or None.

Each name is the compiled module, or None when it was not built (no C compiler at install time)
or when the environment sets ``HANDWRITE_NO_C=1``; the callers then run the Python code that the
C code reproduces bit for bit (tests/planners/test_cscan.py). Callers read the name at call time
(``_accel.cscan``), so a test or bench may set it to None to select the Python path.
"""

from __future__ import annotations

import os
from types import ModuleType

__all__ = ["cscan"]

cscan: ModuleType | None
"""planners._cscan: the TOPP-RA recursions and ``TimedPiece.time_at``'s Newton rounds."""

if os.environ.get("HANDWRITE_NO_C") == "1":
    cscan = None
else:
    try:
        from planners import _cscan as cscan
    except ImportError:
        cscan = None
