"""Time-optimal retiming of joint paths with TOPP-RA under velocity and acceleration limits.

The joint path is split at its breaks (pen events, corners, the top of the approach) and
every piece is retimed from rest to rest:

* path coordinate ``s`` = arc length of the planned pen-tip polyline (m) (where the tip does
  not move, the joint-space arc length);
* an optional pen-tip speed limit ``v``: a bound ``ds/dt <= v / |J(q(s)) q'(s)|`` at every
  grid point (an extra TOPP-RA constraint; ``J`` is Drake's tip Jacobian, supplied by the
  caller as ``tip_gain``), also checked densely;
* ``q(s)``: a not-a-knot cubic spline through the piece's waypoints;
* TOPP-RA (:func:`planners.path_speeds.path_speeds`: its structured reachability solver by
  default, or the ``toppra`` library's seidel solver, ``RetimeSettings.solver``) on a grid of
  ``grid_per_interval`` intervals per waypoint interval, joint velocity and acceleration
  constraints (interpolation discretisation), and the constant-acceleration time law;
* a piece with two waypoints, or shorter than ``short_piece_m``, is a straight joint-space move
  with the exact time-optimal trapezoidal (or triangular) profile; a piece that does not move
  is dropped.

TOPP-RA enforces the limits at grid points only. Every piece is therefore checked at
``check_rate_hz``; grid intervals where a ratio exceeds ``target_ratio`` are subdivided and the
piece is retimed again (at most ``max_refine`` times); should the limits still be passed, the
piece is retimed with all its limits scaled down by the largest ratio.

Jerk limit (default, ``RetimeSettings.jerk_limit``; the robot's ``j_max``): every piece is
then made jerk-limited by :mod:`planners.jerk` (TOPP-RA with a jerk speed cap, then a
moving-average filter of the time law: rest to rest with zero acceleration, C2, on the same
path), checked densely (check rate plus every knot and breakpoint time) for velocity,
acceleration and jerk, slowed down locally where a limit is passed (TOPP-RA re-solved with a
lower speed bound there only), and stretched uniformly in time by what is left over. The jerk-free
TOPP-RA solve of each piece is kept for comparison (``JointTrajectory.jerk_free_duration``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from planners.dense_check import Check, jerk_check
from planners.errors import InvalidPathError, LimitsError
from planners.ik import JointPath
from planners.jerk import (
    CubicLaw,
    JerkSettings,
    filter_law,
    filter_width,
    jerk_speed_cap,
    straight_law,
    time_scaled,
)
from planners.path_speeds import (
    SpeedSolver,
    TipGain,
    constant_bound,
    path_speeds,
    straight_bounds,
    time_law,
    tip_speed_bound,
    trapezoid,
)
from planners.trajectory import JointTrajectory, TimedPiece
from robots.registry import RobotSpec

__all__ = ["RetimeSettings", "retime", "retime_piece"]

log = logging.getLogger(__name__)  # silent unless the application configures logging (NullHandler on ``planners``)

# toppra's own logger has a NullHandler (toppra/__init__.py), so its warnings stay quiet unless the
# application configures logging; its level is left alone (no setLevel at import).


@dataclass(frozen=True)
class RetimeSettings:
    """Settings of :func:`retime`.

    Attributes
    ----------
    grid_per_interval : int
        TOPP-RA grid intervals per waypoint interval.
    min_grid_intervals : int
        At least this many grid intervals per TOPP-RA piece.
    short_piece_m : float
        Pieces whose tip path is shorter than this (m) become straight joint moves.
    check_rate_hz : float
        Rate of the per-piece dense limit check.
    target_ratio : float
        Pieces whose dense ratio exceeds this are retimed with scaled-down limits.
    max_refine : int
        At most this many grid refinements per piece (intervals where a limit is passed are cut
        into ``subdivide`` parts).
    subdivide : int
    max_rescale : int
        After that, at most this many re-solves with all limits of the piece scaled down by the
        largest ratio.
    jerk_limit : bool
        Limit the jerk too (the robot's ``j_max``; :mod:`planners.jerk`). False: TOPP-RA's
        jerk-free, constant-acceleration plan.
    jerk : JerkSettings
    solver : str
        How TOPP-RA's problem is solved (:func:`planners.path_speeds.path_speeds`):
        ``"reachability"`` (with the structure of the constraints, the default, about 3x faster)
        or ``"toppra"`` (the toppra library, seidel solver); the same profiles to about 1e-5.
    """

    grid_per_interval: int = 3
    min_grid_intervals: int = 8
    short_piece_m: float = 1e-4
    check_rate_hz: float = 2000.0
    target_ratio: float = 1.001
    max_refine: int = 4
    subdivide: int = 4
    max_rescale: int = 3
    jerk_limit: bool = True
    jerk: JerkSettings = JerkSettings()
    solver: SpeedSolver = "reachability"


def _dense_ratio(
    piece: TimedPiece,
    v_max: np.ndarray,
    a_max: np.ndarray,
    rate_hz: float,
    tip_speed_limit: float | None = None,
    tip_gain: TipGain | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Sample times (N,) and the largest limit ratio at each (N,) of a piece."""
    n = max(int(math.ceil(piece.duration * rate_hz)) + 1, 2)
    tl = np.unique(np.r_[np.linspace(0.0, piece.duration, n), piece.t])
    q, qd, qdd = piece.evaluate(tl)
    ratio = np.maximum((np.abs(qd) / v_max).max(axis=1), (np.abs(qdd) / a_max).max(axis=1))
    if tip_speed_limit is not None:
        if tip_gain is None:  # s is the tip's arc length
            speed = piece.law(tl)[1]
        else:
            speed = tip_gain(q, qd)  # |J qd|: the gain of the time derivative is the tip speed
        ratio = np.maximum(ratio, speed / tip_speed_limit)
    return tl, ratio


def _straight_piece(
    q: np.ndarray,
    s: np.ndarray,
    v_max: np.ndarray,
    a_max: np.ndarray,
    path: CubicSpline,
    pen_down: bool,
    t0: float,
    tip_speed_limit: float | None,
    tip_gain: TipGain | None,
) -> TimedPiece:
    """A straight joint-space move with the exact time-optimal rest-to-rest profile."""
    v_s, a_s, _ = straight_bounds(q, s, v_max, a_max, tip_speed_limit, tip_gain)
    grid, sd = trapezoid(float(s[1] - s[0]), v_s, a_s)
    grid = grid + s[0]
    t, sdd = time_law(grid, sd)
    return TimedPiece(t0=t0, t=t, s=grid, sd=sd, sdd=sdd, path=path, pen_down=pen_down)


def retime_piece(
    q: np.ndarray,
    s: np.ndarray,
    v_max: np.ndarray,
    a_max: np.ndarray,
    *,
    pen_down: bool = False,
    t0: float = 0.0,
    tip_speed_limit: float | None = None,
    tip_gain: TipGain | None = None,
    settings: RetimeSettings = RetimeSettings(),
    j_max: np.ndarray | None = None,
) -> TimedPiece:
    """Retime one piece from rest to rest.

    Parameters
    ----------
    q : np.ndarray
        (M, n) joint waypoints (rad), M >= 2.
    s : np.ndarray
        (M,) strictly increasing path coordinate of the waypoints.
    v_max, a_max : np.ndarray
        (n,) velocity and acceleration limits.
    pen_down : bool
    t0 : float
        Start time of the piece in the trajectory.
    tip_speed_limit : float, optional
        Pen-tip speed limit (m/s).
    tip_gain : callable, optional
        Tip speed per unit path speed (see ``TipGain``); without it ``s`` is taken to be the
        tip's arc length (gain 1).
    settings : RetimeSettings
    j_max : np.ndarray, optional
        (n,) jerk limits (rad/s^3): a jerk-limited, C2 piece (see :mod:`planners.jerk`);
        without them TOPP-RA's constant-acceleration piece.

    Returns
    -------
    TimedPiece

    Raises
    ------
    LimitsError
        TOPP-RA finds no feasible parameterisation.
    """
    return _retime_piece(
        q,
        s,
        v_max,
        a_max,
        pen_down=pen_down,
        t0=t0,
        tip_speed_limit=tip_speed_limit,
        tip_gain=tip_gain,
        settings=settings,
        j_max=j_max,
    )[0]


def _retime_piece(
    q,
    s,
    v_max,
    a_max,
    *,
    pen_down: bool,
    t0: float,
    tip_speed_limit: float | None,
    tip_gain: TipGain | None,
    settings: RetimeSettings,
    j_max: np.ndarray | None,
) -> tuple[TimedPiece, float]:
    """:func:`retime_piece` and the duration of the piece's jerk-free TOPP-RA solve (s)."""
    q = np.asarray(q, float)
    s = np.asarray(s, float)
    if len(s) < 2 or np.any(np.diff(s) <= 0):
        raise InvalidPathError("a piece needs at least two waypoints with increasing path coordinate")
    straight = len(s) == 2 or (s[-1] - s[0]) < settings.short_piece_m
    if straight:
        q = q[[0, -1]]
        s = s[[0, -1]]
    path = CubicSpline(s, q, bc_type="not-a-knot")
    if straight:
        free = _straight_piece(q, s, v_max, a_max, path, pen_down, t0, tip_speed_limit, tip_gain)
        if j_max is None:
            return free, free.duration
        return _straight_jerk_piece(free, q, s, v_max, a_max, j_max, tip_speed_limit, tip_gain, settings), free.duration
    m = max(settings.grid_per_interval, int(math.ceil(settings.min_grid_intervals / (len(s) - 1))))
    frac = np.linspace(0.0, 1.0, m + 1)[:-1]
    grid = np.concatenate([(s[:-1, None] + (s[1:] - s[:-1])[:, None] * frac[None, :]).ravel(), s[-1:]])
    solver = settings.solver
    speed_bound = tip_speed_bound(path, tip_speed_limit, tip_gain)
    scale = 1.0
    piece = None
    for it in range(settings.max_refine + settings.max_rescale + 1):
        bound = None if speed_bound is None else (lambda ss, f=speed_bound, k=scale: k * f(ss))
        sd = path_speeds(path, grid, v_max * scale, a_max * scale, len(s), bound, solver)
        t, sdd = time_law(grid, sd)
        piece = TimedPiece(t0=t0, t=t, s=grid, sd=sd, sdd=sdd, path=path, pen_down=pen_down)
        if j_max is not None and not settings.jerk.refine_free:
            break  # the jerk-limited piece is checked (and corrected) on its own
        tl, ratio = _dense_ratio(piece, v_max, a_max, settings.check_rate_hz, tip_speed_limit, tip_gain)
        bad = ratio > settings.target_ratio
        if not np.any(bad):
            break
        if it < settings.max_refine:
            # Subdivide the grid intervals (and their neighbours) where the limits are passed.
            cells = np.unique(np.clip(np.searchsorted(t, tl[bad], side="right") - 1, 0, len(grid) - 2))
            cells = np.unique(np.clip(np.r_[cells - 1, cells, cells + 1], 0, len(grid) - 2))
            sub = np.linspace(0.0, 1.0, settings.subdivide + 1)[1:-1]
            extra = (grid[cells, None] + (grid[cells + 1] - grid[cells])[:, None] * sub[None, :]).ravel()
            grid = np.union1d(grid, extra)
        else:
            # Last resort: retime the whole piece with proportionally lower limits.
            scale /= float(ratio.max())
    assert piece is not None
    if j_max is not None:  # on the jerk-free solve's grid (refined only with JerkSettings.refine_free)
        return _curve_jerk_piece(
            path, piece, v_max, a_max, j_max, speed_bound, tip_speed_limit, tip_gain, settings
        ), piece.duration
    return piece, piece.duration


# --------------------------------------------------------------------------------------------
# Jerk-limited pieces (planners.jerk)
# --------------------------------------------------------------------------------------------


def _law_piece(law: CubicLaw, path: CubicSpline, pen_down: bool, t0: float) -> TimedPiece:
    return TimedPiece(t0=t0, t=law.t, s=law.s, sd=law.sd, sdd=law.sdd, path=path, pen_down=pen_down, sddd=law.sddd)


def _stretch(law: CubicLaw, check: Check, free: TimedPiece, settings: JerkSettings) -> CubicLaw:
    """Stretch ``law`` uniformly in time so that every ratio is at most the target.

    Raises LimitsError when the result is more than ``settings.max_stretch`` times the jerk-free
    piece (jerk limits the path cannot follow in any sensible time).
    """
    target = settings.target_ratio
    k = max(1.0, check.rv / target, math.sqrt(check.ra / target), math.cbrt(check.rj / target))
    out = time_scaled(law, k) if k > 1.0 else law
    _refuse_long(out.duration, free, settings)
    return out


def _refuse_long(duration: float, free: TimedPiece, settings: JerkSettings) -> None:
    """LimitsError if a jerk-limited piece of ``duration`` (s) is more than ``max_stretch`` times
    its jerk-free form (checked before the dense check too: a huge filter window would make it
    take forever)."""
    if not (math.isfinite(duration) and duration <= settings.max_stretch * max(free.duration, 1e-3)):
        raise LimitsError(
            f"the jerk limits cannot be met along this path: a {free.duration:.3f} s piece would take "
            f"{duration:.3g} s (more than {settings.max_stretch:g} x)"
        )


def _curve_jerk_piece(
    path: CubicSpline,
    free: TimedPiece,
    v_max,
    a_max,
    j_max,
    speed_bound,
    tip_speed_limit: float | None,
    tip_gain: TipGain | None,
    settings: RetimeSettings,
) -> TimedPiece:
    """The jerk-limited form of a jerk-free TOPP-RA piece along a spline path (same grid).

    TOPP-RA under the jerk speed cap (re-solved only where the cap binds), the filter, the
    dense check; a jerk excess of the ``q' sddd`` term widens the filter (``max_widen``, the
    shortest result after the stretch is kept); then the local slow-down
    (:func:`_local_slowdown`); what is left is removed by a uniform time stretch.
    """
    js = settings.jerk
    grid = free.s
    cap = jerk_speed_cap(path, grid, j_max, js.speed_factor)
    if speed_bound is not None:
        cap = np.minimum(cap, speed_bound(grid))
    sd = free.sd
    if np.any(sd > cap):
        sd = path_speeds(path, grid, v_max, a_max, len(path.x), constant_bound(cap), settings.solver)
    t, sdd = time_law(grid, sd)
    w = js.width_factor * filter_width(path, grid, sdd, j_max)
    _refuse_long(t[-1] + w, free, js)
    best: tuple[float, CubicLaw, Check] | None = None
    for _ in range(js.max_widen + 1):
        law = filter_law(t, grid, sd, sdd, w)
        cost, check = _cost(law, path, free, v_max, a_max, j_max, js.check_rate_hz, tip_speed_limit, tip_gain, js)
        if best is None or cost < best[0]:
            best = (cost, law, check)
        if check.rj <= js.target_ratio or not check.law_dominated:
            break
        w *= check.rj
    assert best is not None
    first = best
    best = _local_slowdown(
        path, free, grid, cap, sd, w, best, v_max, a_max, j_max, tip_speed_limit, tip_gain, js, settings.solver
    )
    _, law, check = best
    if best is not first:
        # The locally slowed law has sharper acceleration peaks than a 1 kHz check resolves: its
        # final check (which sets the uniform stretch) at the verify rate.
        rate = max(js.verify_rate_hz, js.check_rate_hz)
        _, check = _cost(law, path, free, v_max, a_max, j_max, rate, tip_speed_limit, tip_gain, js)
    return _law_piece(_stretch(law, check, free, js), path, free.pen_down, free.t0)


def _cost(
    law: CubicLaw,
    path: CubicSpline,
    free: TimedPiece,
    v_max,
    a_max,
    j_max,
    rate_hz: float,
    tip_speed_limit,
    tip_gain,
    js: JerkSettings,
) -> tuple[float, Check]:
    """The dense check of ``law`` on ``path`` at ``rate_hz`` (plus knots and breakpoints) and its
    cost: the duration after the uniform stretch the check asks for, s."""
    check = jerk_check(
        _law_piece(law, path, free.pen_down, free.t0),
        v_max,
        a_max,
        j_max,
        rate_hz,
        tip_speed_limit,
        tip_gain,
        js.target_ratio,
    )
    return law.duration * max(float(check.stretch.max(initial=1.0)), 1.0), check


def _lowered_cap(grid: np.ndarray, sd: np.ndarray, check: Check, w: float) -> np.ndarray:
    """Path-speed bound (len(grid),) that slows the TOPP-RA profile ``sd`` (len(grid),) down only
    near the samples of ``check`` that pass a limit: by their stretch ``k`` (speed / k, so the
    ``sd^2`` acceleration terms / k^2 and the ``sd^3`` jerk term / k^3), over the stretch of path
    the filter window mixes (``sd w`` either side, at least one grid interval); inf elsewhere.
    ``check`` has such a sample (the caller's condition).

    The (samples, grid) test is made on the grid points that can pass it only: those within the
    widest reach (plus their ``hg``) of the nearest such sample. Rounding is monotone, so the
    nearest sample in ``s`` is the nearest in floats too and a narrower reach never passes
    where the widest fails: the other points would fail it for every sample, as before."""
    bad = check.stretch > 1.0
    sb, kb = check.s[bad], check.stretch[bad]
    reach = np.maximum(check.sd[bad] * w, 0.0)
    h = np.diff(grid)
    hg = np.r_[h[:1], np.maximum(h[:-1], h[1:]), h[-1:]]  # the larger neighbouring grid interval
    ss = np.sort(sb)
    pos = np.searchsorted(ss, grid)
    gap = np.minimum(np.abs(grid - ss[np.maximum(pos - 1, 0)]), np.abs(grid - ss[np.minimum(pos, len(ss) - 1)]))
    cand = np.flatnonzero(gap <= np.fmax.reduce(reach) + hg)  # fmax: a nan reach passes nowhere
    near = np.abs(grid[None, cand] - sb[:, None]) <= (reach[:, None] + hg[None, cand])
    k = np.ones(len(grid))
    k[cand] = np.where(near, kb[:, None], 1.0).max(axis=0)
    return np.where(k > 1.0, sd / k, np.inf)


def _local_slowdown(
    path: CubicSpline,
    free: TimedPiece,
    grid,
    cap,
    sd,
    w: float,
    best: tuple[float, CubicLaw, Check],
    v_max,
    a_max,
    j_max,
    tip_speed_limit,
    tip_gain,
    js: JerkSettings,
    solver: SpeedSolver,
) -> tuple[float, CubicLaw, Check]:
    """Local correction before the uniform stretch: where the filtered law passes a limit, the
    TOPP-RA speed is capped lower in that neighbourhood only (:func:`_lowered_cap`), TOPP-RA and
    the filter re-run (window ``w``, widened by a jerk excess of the ``q' sddd`` term); at most
    ``js.max_local`` times, the shortest result after its own uniform stretch (by the
    check-rate check) kept."""
    check = best[2]
    for _ in range(js.max_local):
        if check.stretch.max(initial=1.0) <= js.local_above:
            break  # a small excess: the uniform stretch is cheaper than another solve
        cap = np.minimum(cap, _lowered_cap(grid, sd, check, w))
        if check.law_dominated and check.rj > js.target_ratio:
            w *= check.rj  # a jerk excess of the q' sddd term: a wider window (as in the first widening)
        sd = path_speeds(path, grid, v_max, a_max, len(path.x), constant_bound(cap), solver)
        t, sdd = time_law(grid, sd)
        law = filter_law(t, grid, sd, sdd, w)
        cost, check = _cost(law, path, free, v_max, a_max, j_max, js.check_rate_hz, tip_speed_limit, tip_gain, js)
        if cost < best[0]:
            best = (cost, law, check)
    return best


def _straight_jerk_piece(
    free: TimedPiece,
    q,
    s,
    v_max,
    a_max,
    j_max,
    tip_speed_limit: float | None,
    tip_gain: TipGain | None,
    settings: RetimeSettings,
) -> TimedPiece:
    """The jerk-limited (double-S) form of a straight joint move."""
    length = float(s[1] - s[0])
    v_s, a_s, dq_ds = straight_bounds(q, s, v_max, a_max, tip_speed_limit, tip_gain)
    grid, sd, w = straight_law(length, v_s, a_s, float(np.max(np.abs(dq_ds) / j_max)))
    grid = grid + s[0]
    t, sdd = time_law(grid, sd)
    _refuse_long(t[-1] + w, free, settings.jerk)
    law = filter_law(t, grid, sd, sdd, w)
    piece = _law_piece(law, free.path, free.pen_down, free.t0)
    check = jerk_check(
        piece, v_max, a_max, j_max, settings.jerk.check_rate_hz, tip_speed_limit, tip_gain, settings.jerk.target_ratio
    )
    law = _stretch(law, check, free, settings.jerk)
    return _law_piece(law, free.path, free.pen_down, free.t0)


def _piece_coordinate(points: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Path coordinate by tip arc length (or joint arc length) of all waypoints (M,), and the
    waypoints (M', n) and coordinates (M',) left after dropping repeats."""
    dp = np.linalg.norm(np.diff(points, axis=0), axis=1)
    dq = np.linalg.norm(np.diff(q, axis=0), axis=1)
    if dp.sum() > 1e-9:
        keep = np.r_[True, dp > 1e-10]
        step = dp
        tip = True
    else:
        keep = np.r_[True, dq > 1e-10]
        step = dq
        tip = False
    s_all = np.r_[0.0, np.cumsum(step)]
    return s_all, q[keep], s_all[keep], tip


def _checked_breaks(path: JointPath, breaks: np.ndarray | None, tip_speed_limit: float | None) -> np.ndarray:
    """The sorted break indices (with 0 and K - 1) of ``path``; InvalidPathError for breaks
    outside [0, K - 1] or a tip speed limit that is not a positive number (m/s)."""
    K = len(path.q)
    if tip_speed_limit is not None and not (math.isfinite(tip_speed_limit) and tip_speed_limit > 0):
        raise InvalidPathError(f"tip speed limit must be a positive number of m/s, got {tip_speed_limit!r}")
    b = np.asarray(path.breaks if breaks is None else breaks, int)
    if np.any(b < 0) or np.any(b >= K):
        raise InvalidPathError(f"breaks must lie in [0, {K - 1}]")
    return np.unique(np.r_[0, b, K - 1])


def retime(
    path: JointPath,
    spec: RobotSpec,
    *,
    breaks: np.ndarray | None = None,
    tip_speed_limit: float | None = None,
    tip_gain: TipGain | None = None,
    settings: RetimeSettings | None = None,
) -> JointTrajectory:
    """Time-optimal trajectory through a joint path, rest to rest between breaks.

    Parameters
    ----------
    path : JointPath
        Joint waypoints (K, n) with their planned tip points and pen flags.
    spec : RobotSpec
        Velocity and acceleration limits.
    breaks : np.ndarray, optional
        Waypoint indices where the path is split (default: ``path.breaks``); 0 and K - 1 are
        always breaks.
    tip_speed_limit : float, optional
        Pen-tip speed limit (m/s) on every piece.
    tip_gain : callable, optional
        ``gain(q, dq_ds) -> |J(q) dq_ds|`` (N,), the pen-tip speed per unit path speed (e.g.
        :meth:`planners.ik.JointPathSolver.tip_gain`); enforces the tip speed limit on the
        actual tip motion. Without it the tip's arc length stands in for it.
    settings : RetimeSettings, optional

    Returns
    -------
    JointTrajectory

    Raises
    ------
    LimitsError
        No feasible time parameterisation.
    InvalidPathError
        Bad breaks or a non-positive tip speed limit.
    """
    settings = settings or RetimeSettings()
    K = len(path.q)
    b = _checked_breaks(path, breaks, tip_speed_limit)
    pieces: list[TimedPiece] = []
    waypoint_t = np.zeros(K)
    j_max = spec.j_max if settings.jerk_limit else None
    free_duration = 0.0
    t0 = 0.0
    for a, e in zip(b[:-1], b[1:]):
        s_all, q, s, tip = _piece_coordinate(path.points[a : e + 1], path.q[a : e + 1])
        if len(s) < 2:
            waypoint_t[a : e + 1] = t0
            continue  # does not move
        piece, free = _retime_piece(
            q,
            s,
            spec.v_max,
            spec.a_max,
            pen_down=bool(np.all(path.pen_down[a : e + 1])),
            t0=t0,
            tip_speed_limit=tip_speed_limit if tip else None,
            tip_gain=tip_gain,
            settings=settings,
            j_max=j_max,
        )
        waypoint_t[a : e + 1] = t0 + piece.time_at(s_all)
        pieces.append(piece)
        t0 += piece.duration
        free_duration += free
    log.debug("pieces %s: %.4f s (jerk-free %.4f s)", b.tolist(), t0, free_duration)
    return JointTrajectory(
        pieces,
        path.joint_names,
        path.q[0],
        waypoint_times=waypoint_t,
        jerk_free_duration=free_duration if j_max is not None else None,
    )
