"""A cubic spline's derivatives, joints by samples, with SciPy's floats (for the dense jerk check).

``CubicSpline.__call__(s, nu)`` gives (len(s), n) and costs about 40 us a call on the jerk
check's ~300 samples, most of it Python and layout; the check needs q', q'' and q''' on both
sides of the breakpoints (four calls) and then reduces over the n joints, which NumPy does
faster along rows of a (n, len(s)) array. Here the same sums as SciPy's ``_ppoly.evaluate``
(interval ``x[i] <= s < x[i + 1]``, the last one closed, the end ones beyond the ends as
SciPy extrapolates; the local coefficients ``c[k]`` highest power first, ``ds = s - x[i]``)::

    q'   = (0 + c[2]) + (c[1] ds) 2 + (c[0] (ds ds)) 3
    q''  = (0 + c[1] 2) + (c[0] ds) 6
    q''' = 0 + c[0] 6

operation by operation (SciPy multiplies by ``z = 1.0`` first: no change), on (n, len(s))
arrays. tests/planners/test_exact_rewrites.py compares them with ``path(s, nu)`` byte for byte.

:func:`breakpoints` and :func:`coefficients` read the spline's arrays without SciPy's properties
(``PPoly.x`` is ``self._asarray(self._x)``, array-API dispatch, about 1.4 us a read against
0.04; a dense check reads them four times): the same arrays (scipy is pinned,
``scipy==1.17.1``; tests/planners/test_cjerk.py checks that they are ``path.x`` and ``path.c``).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from planners._np import clip

__all__ = ["breakpoints", "coefficients", "d12_by_joint", "d3_sides_by_joint"]


def breakpoints(path: CubicSpline) -> np.ndarray:
    """``path.x`` (K+1,), the breakpoints."""
    return path._x


def coefficients(path: CubicSpline) -> np.ndarray:
    """``path.c`` (4, K, n), the local coefficients, highest power first."""
    return path._c


def _interval(x: np.ndarray, s: np.ndarray) -> np.ndarray:
    """SciPy's interval of each ``s`` (len(s),)."""
    return clip(np.searchsorted(x, s, side="right") - 1, 0, len(x) - 2)


def d12_by_joint(path: CubicSpline, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``path(s, 1).T`` and ``path(s, 2).T``, each (n, len(s))."""
    x = breakpoints(path)
    i = _interval(x, s)
    ds = s - x.take(i)
    c = coefficients(path).transpose(0, 2, 1).take(i, axis=2)  # (4, n, len(s))
    d1 = (0.0 + c[2]) + c[1] * ds * 2.0 + c[0] * (ds * ds) * 3.0
    d2 = (0.0 + c[1] * 2.0) + c[0] * ds * 6.0
    return d1, d2


def d3_sides_by_joint(path: CubicSpline, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`planners.jerk.spline_d3_sides` transposed: q''' (n, len(s)) just before and just
    after ``s`` (1e-9 of the path's length either side, within the path)."""
    x = breakpoints(path)
    eps = 1e-9 * max(float(x[-1] - x[0]), 1e-12)
    d3 = 0.0 + coefficients(path)[0].T * 6.0  # (n, intervals): q''' is constant on each
    lo = _interval(x, np.maximum(s - eps, x[0]))
    hi = _interval(x, np.minimum(s + eps, x[-1]))
    return d3.take(lo, axis=1), d3.take(hi, axis=1)
