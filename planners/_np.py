"""NumPy's own ufuncs behind ``np.clip`` and ``np.linalg.solve``, for the planners' inner loops.

Both are private NumPy names, kept in this one file: numpy is pinned (``numpy==2.4.6`` in
pyproject.toml), and tests/planners/test_exact_rewrites.py checks that they give the public
functions' floats; after a NumPy bump that moves them, these two lines are the place to mend
(or to go back to ``np.clip`` and ``np.linalg.solve``: the same numbers, only slower).

- ``clip``: ``np.clip(a, lo, hi)`` dispatches in Python (``np.clip`` -> ``ndarray.clip`` ->
  ``numpy._core._methods._clip``) to this ufunc, ``um.clip(a, lo, hi)``; called directly it gives
  the same numbers in about 1.3 against 3.4 us for 300 floats, and a plan makes about 390 calls
  (iiwa, digits 0-9: about 0.8 ms of a 60 ms plan).
- ``solve1``: the gufunc (LAPACK gesv) that ``np.linalg.solve(a, b)`` calls for a vector ``b``,
  without its Python checks and its ``errstate`` (which turns a singular ``a`` into
  ``LinAlgError``: call it only where ``a`` cannot be singular); ``solve1(a, b,
  signature="dd->d")`` takes about 1.9 against 6.2 us for 6 x 6, and a plan makes about 220 calls
  (about 1 ms).
"""

import numpy as np
from numpy._core import umath
from numpy.linalg import _umath_linalg

clip: np.ufunc = umath.clip  # type: ignore[attr-defined]  # numpy's stubs do not list it
solve1 = _umath_linalg.solve1

__all__ = ["clip", "solve1"]
