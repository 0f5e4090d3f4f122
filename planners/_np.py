"""NumPy's ``clip`` ufunc itself, for the planners' inner loops.

``np.clip(a, lo, hi)`` dispatches in Python (``np.clip`` -> ``ndarray.clip`` ->
``numpy._core._methods._clip``) to this ufunc, ``um.clip(a, lo, hi)``; called directly it gives
the same numbers with a third of the overhead on the small arrays the planners clip (about 1.8
against 5 us for 300 floats; numpy is pinned, 2.4).
"""

import numpy as np
from numpy._core import umath

clip: np.ufunc = umath.clip  # type: ignore[attr-defined]  # numpy's stubs do not list it

__all__ = ["clip"]
