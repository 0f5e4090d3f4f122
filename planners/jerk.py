"""Jerk-limited time laws: the pieces :func:`planners.retime.retime` builds on TOPP-RA's profile.

The joint jerk along a path ``q(s)`` timed by ``s(t)`` is::

    qddd = q'''(s) sd^3 + 3 q''(s) sd sdd + q'(s) sddd

TOPP-RA bounds ``sd`` (velocity, acceleration) but not this. The method here:

1. **Speed cap.** ``sd <= c min_j (j_max_j / |q_j'''(s)|)^(1/3)`` at every grid point
   (:func:`jerk_speed_cap`, ``c = 0.9``), an extra TOPP-RA constraint, bounds the first term.
   ``q'''`` of the cubic spline is constant between its breakpoints; at a breakpoint the larger
   side counts.
2. **Moving-average filter of the time law** (:func:`filter_law`). TOPP-RA's law has constant
   ``sdd`` between grid points and jumps at them. Its moving average over a window ``w``,
   ``f(u) = (1/w) int_{u-w}^{u} s(t) dt`` (``s`` held at its ends outside the piece), is::

       f'(u) = (s(u) - s(u - w)) / w,  f''(u) = (sd(u) - sd(u - w)) / w,  f'''(u) = (sdd(u) - sdd(u - w)) / w

   an exact piecewise cubic (knots ``t_i`` and ``t_i + w``): it starts and ends at rest with
   zero acceleration, is C2, stays on the path (only the time law changes, ``s`` runs over the
   same range monotonically), and its path jerk is bounded by the jumps of ``sdd`` over ``w``.
   The window is chosen from ``|q'| |sdd(u) - sdd(u - w)| / w <= j_max`` (:func:`filter_width`).
   The piece gets ``w`` longer (2-8 ms).
3. **Check and correct** (in :func:`planners.retime.retime_piece`): a dense check at 1 kHz and
   at every knot / breakpoint time (both one-sided jerks). The window starts at half of
   :func:`filter_width`; a jerk excess dominated by the ``q' sddd`` term widens it (at most
   twice, the shortest result kept: measured cheaper than starting wide). Where TOPP-RA's
   profile holds an acceleration limit by fast changes of ``sdd`` (the spline's ``q''``
   zig-zags between IK waypoints), the filter smooths them away and the filtered law passes
   the limit there. **Local slow-down** (``max_local``): the speed bound is lowered only near
   the samples that pass a limit, by the stretch each needs (``sd / k``, ``k = max(rv, ra^1/2,
   rj^1/3)``, over ``sd w`` of path either side), TOPP-RA and the filter re-run (the window
   widened when the jerk excess is the law's own ``q' sddd`` term), at most three times; the
   shortest result kept, checked at ``verify_rate_hz``. What is left is removed by stretching
   the piece's time uniformly (:func:`time_scaled`: velocity / k, acceleration / k^2, jerk /
   k^3), which is exact, so every limit holds whatever the slow-down achieved.

Straight two-waypoint moves (the pen-up hops, ``q'' = q''' = 0``) use the trapezoid's filtered
form (a double-S profile) with the acceleration chosen to minimise the filtered duration
(:func:`straight_law`).

Units: ``s`` in the piece's path coordinate (m of tip path, or rad of joint path), ``t`` in s,
``j_max`` in rad/s^3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from planners._np import clip
from planners.path_speeds import trapezoid

__all__ = [
    "JerkSettings",
    "CubicLaw",
    "filter_law",
    "filter_width",
    "jerk_speed_cap",
    "time_scaled",
    "straight_law",
    "spline_d3_sides",
]


@dataclass(frozen=True)
class JerkSettings:
    """Settings of the jerk-limited retiming.

    Attributes
    ----------
    speed_factor : float
        ``c`` of the speed cap ``sd <= c min_j (j_max_j / |q_j'''|)^(1/3)``.
    target_ratio : float
        The dense check's goal for every limit ratio (the final time stretch aims here).
    width_factor : float
        The filter window is this times :func:`filter_width` (1: the window that bounds the
        ``q' sddd`` term by itself; less trades a shorter piece for a jerk excess that the time
        stretch removes, which measured cheaper).
    max_widen : int
        At most this many widenings of the filter window per piece.
    refine_free : bool
        Refine the grid of the jerk-free TOPP-RA solve where its own dense check fails (as the
        jerk-free plan does) before the jerk stage. False (the default, faster): the first solve
        is used as it is; its duration (``jerk_free_duration``) is then within about 0.5 % of
        the refined jerk-free plan's.
    check_rate_hz : float
        Rate of the per-piece dense check of the jerk-limited law (also checked at every knot
        and breakpoint time).
    max_local : int
        At most this many local slow-downs per piece before the uniform stretch (TOPP-RA
        re-solved with the speed capped lower only near where the filtered law passes a limit).
    local_above : float
        Only a piece whose largest needed stretch exceeds this is slowed down locally.
    verify_rate_hz : float
        A locally slowed law gets its final check at this rate (its acceleration peaks can fall
        between 1 kHz samples), which sets its uniform stretch.
    max_stretch : float
        A piece that would take more than this many times its jerk-free duration is refused
        (:class:`planners.errors.LimitsError`: jerk limits the path cannot follow).
    """

    speed_factor: float = 0.9
    target_ratio: float = 1.0
    width_factor: float = 0.5
    max_widen: int = 2
    max_local: int = 3
    local_above: float = 1.01
    verify_rate_hz: float = 3000.0
    max_stretch: float = 20.0
    check_rate_hz: float = 1000.0
    refine_free: bool = False

    def __post_init__(self) -> None:
        if not (0.0 < self.speed_factor <= 2.0 and 0.5 < self.target_ratio <= 1.0 and 0.0 < self.width_factor <= 4.0):
            raise ValueError("speed_factor must lie in (0, 2], target_ratio in (0.5, 1], width_factor in (0, 4]")


@dataclass(frozen=True, eq=False)
class CubicLaw:
    """A piecewise-cubic time law ``s(t)`` (the arrays of :class:`planners.trajectory.TimedPiece`).

    ``t, s, sd`` (N,) at the knots; ``sdd`` (N-1,) at the start of each interval; ``sddd``
    (N-1,) constant on each interval.
    """

    t: np.ndarray
    s: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    sddd: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1])


def _law_at(
    t: np.ndarray, s: np.ndarray, sd: np.ndarray, sdd: np.ndarray, cum: np.ndarray, x: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A constant-acceleration law held at rest outside ``[0, T]``, at times ``x``: s - s0, sd,
    sdd and the integral of s - s0 from 0 (each (len(x),))."""
    T = t[-1]
    i = clip(np.searchsorted(t, x, side="right") - 1, 0, len(sdd) - 1)
    tau = clip(x, 0.0, T) - t[i]
    a = sdd[i]
    r = s[i] - s[0]
    pos = r + tau * (sd[i] + 0.5 * a * tau)
    vel = sd[i] + a * tau
    integral = cum[i] + tau * (r + tau * (0.5 * sd[i] + a * tau / 6.0))
    before, after = x < 0.0, x > T
    end = s[-1] - s[0]
    pos = np.where(before, 0.0, np.where(after, end, pos))
    vel = np.where(before | after, 0.0, vel)
    acc = np.where(before | after, 0.0, a)
    integral = np.where(before, 0.0, np.where(after, cum[-1] + end * (x - T), integral))
    return pos, vel, acc, integral


def filter_law(t: np.ndarray, s: np.ndarray, sd: np.ndarray, sdd: np.ndarray, w: float) -> CubicLaw:
    """The moving average over ``w`` (s) of a constant-acceleration rest-to-rest law.

    Parameters
    ----------
    t, s, sd : np.ndarray
        (N,) knot times (``t[0] = 0``), path coordinates and path speeds (``sd[0] = sd[-1] = 0``).
    sdd : np.ndarray
        (N-1,) constant path acceleration on each interval.
    w : float
        Window (s), > 0.

    Returns
    -------
    CubicLaw
        Over ``[0, T + w]``, from ``s[0]`` to ``s[-1]``, at rest with zero acceleration at both
        ends, C2, the path jerk constant between knots.
    """
    t, s, sd, sdd = (np.asarray(x, float) for x in (t, s, sd, sdd))
    if not (math.isfinite(w) and w > 0.0):
        raise ValueError(f"filter window must be a positive number of s, got {w!r}")
    h = t[1:] - t[:-1]
    r = s[:-1] - s[0]
    cum = np.concatenate([[0.0], np.cumsum(h * (r + h * (0.5 * sd[:-1] + sdd * h / 6.0)))])
    u = np.unique(np.concatenate([t, t + w]))
    u = u[np.concatenate([[True], u[1:] - u[:-1] > 1e-12])]
    u[-1] = t[-1] + w
    mid = 0.5 * (u[:-1] + u[1:])
    # The law at u, u - w, mid and mid - w in one call (it works element by element).
    pos, vel, acc, integral = _law_at(t, s, sd, sdd, cum, np.concatenate([u, u - w, mid, mid - w]))
    k, m = len(u), len(mid)
    p1, p0 = pos[:k], pos[k : 2 * k]
    v1, v0 = vel[:k], vel[k : 2 * k]
    i1, i0 = integral[:k], integral[k : 2 * k]
    am1, am0 = acc[2 * k : 2 * k + m], acc[2 * k + m :]
    f = s[0] + (i1 - i0) / w
    f[0], f[-1] = s[0], s[-1]
    fd = np.maximum((p1 - p0) / w, 0.0)
    fd[0] = fd[-1] = 0.0
    fdd = (v1 - v0) / w
    fdd[0] = 0.0
    return CubicLaw(t=u, s=f, sd=fd, sdd=fdd[:-1], sddd=(am1 - am0) / w)


def time_scaled(law: CubicLaw, k: float) -> CubicLaw:
    """The same law ``k >= 1`` times slower: speeds / k, accelerations / k^2, jerks / k^3."""
    return CubicLaw(t=law.t * k, s=law.s, sd=law.sd / k, sdd=law.sdd / k**2, sddd=law.sddd / k**3)


def spline_d3_sides(path: CubicSpline, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q''' (len(s), n) just before and just after ``s`` (it jumps at the spline's breakpoints;
    1e-9 of the path's length either side, within the path)."""
    eps = 1e-9 * max(float(path.x[-1] - path.x[0]), 1e-12)
    return path(np.maximum(s - eps, path.x[0]), 3), path(np.minimum(s + eps, path.x[-1]), 3)


def _spline_d3(path: CubicSpline, s: np.ndarray) -> np.ndarray:
    """|q'''| (len(s), n) at ``s``, the larger of both sides at the spline's breakpoints."""
    lo, hi = spline_d3_sides(path, s)
    return np.maximum(np.abs(lo), np.abs(hi))


def jerk_speed_cap(path: CubicSpline, grid: np.ndarray, j_max: np.ndarray, factor: float) -> np.ndarray:
    """Path-speed cap (len(grid),) ``factor * min_j (j_max_j / |q_j'''|)^(1/3)`` (inf where q''' = 0)."""
    d3 = _spline_d3(path, np.asarray(grid, float))
    with np.errstate(divide="ignore"):
        cap = np.cbrt(np.where(d3 > 0.0, j_max / d3, np.inf)).min(axis=1)
    return factor * cap


def filter_width(path: CubicSpline, s: np.ndarray, sdd: np.ndarray, j_max: np.ndarray) -> float:
    """The window (s) that bounds the ``q' sddd`` jerk term of the filtered law by ``j_max``.

    ``s`` (N,) grid, ``sdd`` (N-1,) TOPP-RA's path accelerations. The filtered path jerk is
    ``(sdd(u) - sdd(u - w)) / w``; its joint part ``|q_j'| |sdd(u) - sdd(u - w)|`` is at most twice
    the largest tangential acceleration ``|q_j' sdd|`` of the joint.
    """
    d1 = np.abs(path(s, 1))  # (N, n)
    tangential = np.maximum(d1[:-1], d1[1:]) * np.abs(sdd)[:, None]
    return float(max(2.0 * np.max(tangential / j_max), 1e-4))


def straight_law(length: float, v: float, a: float, gain: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The fastest filtered trapezoid over ``length`` (a double-S profile).

    Parameters
    ----------
    length : float
        Path length (> 0).
    v, a : float
        Path speed and acceleration limits.
    gain : float
        ``max_j |q_j'| / j_max_j`` (s^3 per path unit): every joint jerk ``|q_j'| sddd`` stays
        within ``j_max_j`` while the path jerk ``sddd`` is at most ``1 / gain``.

    Returns
    -------
    (grid s (M,), path speeds (M,), window w)
        The trapezoid (acceleration ``lam a``, ``lam`` chosen over a fine set in (0, 1]) to be
        filtered with window ``w``: ``w = lam a gain`` when the cruise lasts at least ``w``, else
        ``2 lam a gain``.
    """
    lam = np.geomspace(1.0, 1e-3, 120)
    al = lam * a
    reach = length * al > v * v
    vv = np.where(reach, v, np.sqrt(length * al))
    t_acc = vv / al
    cruise = np.where(reach, (length - vv * t_acc) / v, 0.0)
    w = al * gain
    w = np.where(cruise >= w, w, 2.0 * w)
    total = 2.0 * t_acc + cruise + w
    k = int(np.argmin(total))
    grid, sd = trapezoid(length, v, float(al[k]))
    return grid, sd, float(w[k])
