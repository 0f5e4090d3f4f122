"""TOPP-RA path speeds of one retimed piece: its constraints, extra path-speed bounds, the time law.

* :func:`path_speeds`: TOPP-RA's time-optimal rest-to-rest path speeds on a grid under joint
  velocity and acceleration limits and an optional bound on the path speed
  (:func:`constant_bound`, :func:`tip_speed_bound`), by a solver that uses the structure of
  these constraints (the default) or by the toppra library (:func:`joint_constraints`, cached,
  and a path-speed bound; toppra is imported only for this solver);
* :func:`time_law`: the grid times and constant path accelerations of such a profile;
* :func:`trapezoid`, :func:`straight_bounds`: the exact profile of a straight joint move.

Units: ``s`` in the piece's path coordinate (m of tip path, or rad of joint path), ``sd`` per
second, limits in rad/s and rad/s^2. Used by :mod:`planners.retime`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
from scipy.interpolate import CubicSpline

from planners import _accel
from planners.errors import LimitsError

__all__ = [
    "TipGain",
    "joint_constraints",
    "constant_bound",
    "tip_speed_bound",
    "path_speeds",
    "SpeedSolver",
    "time_law",
    "trapezoid",
    "straight_bounds",
]


def time_law(s: np.ndarray, sd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grid times (N,) and constant accelerations (N-1,) of a path-velocity profile."""
    ds = s[1:] - s[:-1]
    den = sd[:-1] + sd[1:]
    if np.any(den <= 0.0):
        raise LimitsError("the retimed path stops inside a piece (the limits leave no feasible speed)")
    t = np.concatenate([[0.0], np.cumsum(2.0 * ds / den)])
    sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * ds)
    return t, sdd


def trapezoid(length: float, v: float, a: float) -> tuple[np.ndarray, np.ndarray]:
    """Time-optimal rest-to-rest profile over ``length``: grid s (N,) and path speeds sd (N,)."""
    if length * a > v * v:  # reaches the speed limit
        s1 = 0.5 * v * v / a
        return np.array([0.0, s1, length - s1, length]), np.array([0.0, v, v, 0.0])
    return np.array([0.0, 0.5 * length, length]), np.array([0.0, math.sqrt(length * a), 0.0])


TipGain = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""``gain(q (N, n), dq_ds (N, n)) -> (N,)``: pen-tip speed per unit path speed, |J(q) dq/ds|."""


def _toppra() -> Any:
    """The toppra library (imported on first use, through :mod:`planners._toppra`: only the
    ``"toppra"`` solver needs it, and its import costs a command ~10 ms)."""
    from planners._toppra import toppra  # toppra without matplotlib (see there)

    return toppra


@functools.cache
def _path_speed_bound() -> type:
    """The class of a toppra constraint sd <= bound(s) (made once, when first asked for: it
    subclasses toppra's ``LinearConstraint``)."""
    base: Any = _toppra().constraint.LinearConstraint

    class PathSpeedBound(base):
        """TOPP-RA constraint sd <= bound(s) with ``bound`` evaluated at the grid points."""

        def __init__(self, bound: Callable[[np.ndarray], np.ndarray]):
            super().__init__()
            self.dof = -1
            self._bound = bound

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            ub = np.asarray(self._bound(np.asarray(gridpoints, float)), float)
            xbound = np.column_stack([np.zeros(len(ub)), ub * ub])
            return None, None, None, None, None, None, xbound

    return PathSpeedBound


_CONSTRAINTS: dict[bytes, list] = {}


def joint_constraints(vl: np.ndarray, al: np.ndarray) -> list:
    """TOPP-RA joint velocity and acceleration constraints (cached: they do not depend on the path)."""
    key = np.r_[vl, al].tobytes()
    found = _CONSTRAINTS.get(key)
    if found is None:
        toppra = _toppra()
        found = [
            toppra.constraint.JointVelocityConstraint(np.column_stack([-vl, vl])),
            toppra.constraint.JointAccelerationConstraint(
                np.column_stack([-al, al]), discretization_scheme=toppra.constraint.DiscretizationType.Interpolation
            ),
        ]
        if len(_CONSTRAINTS) > 64:
            _CONSTRAINTS.clear()
        _CONSTRAINTS[key] = found
    return found


def constant_bound(cap: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """A speed bound ``bound(s) -> cap`` that ignores ``s`` (``cap`` given at the grid points)."""

    def bound(s: np.ndarray) -> np.ndarray:
        return cap

    return bound


def _toppra_library(path: CubicSpline, grid: np.ndarray, vl, al, speed_bound) -> np.ndarray | None:
    """toppra's own TOPP-RA (seidel solver, interpolation discretisation) on ``grid``: the path
    speeds (N,), or None when it finds none."""
    toppra = _toppra()
    constraints = joint_constraints(vl, al)
    if speed_bound is not None:
        constraints = constraints + [_path_speed_bound()(speed_bound)]
    inst = toppra.algorithm.TOPPRA(
        constraints,
        toppra.SplineInterpolator(path.x, path(path.x)),
        gridpoints=grid,
        solver_wrapper="seidel",
        parametrizer="ParametrizeConstAccel",
    )
    return inst.compute_parameterization(0.0, 0.0)[1]


def _rest_to_rest(sd: np.ndarray | None, n_waypoints: int) -> np.ndarray:
    """Path speeds (N,) clipped at 0, both ends at rest; LimitsError when there are none or
    some are not finite (no feasible parameterisation)."""
    if sd is None or not np.all(np.isfinite(sd)):
        raise LimitsError(
            f"TOPP-RA found no time parameterisation within the joint limits for a piece of {n_waypoints} waypoints"
        )
    sd = np.maximum(np.asarray(sd, float), 0.0)
    sd[0] = sd[-1] = 0.0
    return sd


def _reachability(path: CubicSpline, grid: np.ndarray, vl, al, speed_bound) -> np.ndarray:
    """TOPP-RA's time-optimal rest-to-rest path speeds (N,) on ``grid`` (N,), computed here.

    The same problem as toppra's (:func:`_toppra_library`; the reachability analysis of Pham &
    Pham 2018:
    the joint velocity limits ``vl`` (n,) as bounds on ``x = sd^2`` at every grid point, the
    acceleration limits ``al`` (n,) on ``q'(s) u + q''(s) x`` with toppra's interpolation
    discretisation, i.e. at both ends of every interval with ``x_{i+1} = x_i + 2 d_i u_i``,
    ``speed_bound`` as ``x <= bound^2``), solved with the structure of these constraints
    instead of a general 2-D LP per stage:

    * every constraint row bounds ``u`` between two parallel lines ``-r - w x <= u <= r - w x``;
      the largest ``x`` at which all these bands overlap (and ``x_{i+1} >= 0`` can be reached)
      is computed for all stages at once (:func:`_static_bound`);
    * the backward pass (controllable sets ``[0, K_i]``: 0 is always controllable, so only the
      upper ends) is ``K_i = min(X_i, min_p (g_p K_{i+1} + h_p))``, the pairs of the lower
      lines with the reach ``u <= (K_{i+1} - x) / (2 d_i)``;
    * the forward pass takes the largest ``u`` that stays in the next controllable set.

    Only the two scalar recursions are sequential (plain floats). Tested against toppra's
    seidel solver (the durations agree to 1e-5).
    """
    grid = np.asarray(grid, float)
    r, w, x_max = _rows(path, grid, vl, al, speed_bound)
    d2 = 2.0 * (grid[1:] - grid[:-1])
    K = _controllable(r, w, x_max, d2)
    return np.sqrt(np.maximum(_forward(r, w, K, d2), 0.0))  # nan and inf stay not finite


def _rows(
    path: CubicSpline,
    grid: np.ndarray,
    vl: np.ndarray,
    al: np.ndarray,
    speed_bound: Callable[[np.ndarray], np.ndarray] | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The acceleration rows of every stage as bands ``-r - w x <= u <= r - w x`` (N-1, 2n) each,
    and the static bound on ``x`` (N,) (velocity, speed bound, rows without ``u``, the overlap
    of all bands, the reach of ``x_{i+1} >= 0``). After the path's derivatives, compiled
    (``planners._cscan.rows``: the same floats) where it was built."""
    d1, dd = path(grid, 1), path(grid, 2)  # (N, n)
    if _accel.cscan is not None:
        r, w = np.empty((len(grid) - 1, 2 * d1.shape[1])), np.empty((len(grid) - 1, 2 * d1.shape[1]))
        x_max = np.empty(len(grid))
        _accel.cscan.rows(d1, dd, grid, np.ascontiguousarray(vl, float), np.ascontiguousarray(al, float), r, w, x_max)
    else:
        h2 = 2.0 * (grid[1:] - grid[:-1])[:, None]
        cu = np.concatenate([d1[:-1], d1[1:] + h2 * dd[1:]], axis=1)  # at s_i, and at s_{i+1} via x + 2 d u
        cx = np.concatenate([dd[:-1], dd[1:]], axis=1)
        lim = np.concatenate([al, al])[None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            x_max = np.min(np.where(d1 != 0.0, (vl / np.abs(d1)) ** 2, np.inf), axis=1)
            moving = np.abs(cu) > 1e-12 * (np.abs(cx) + 1.0)
            r = np.where(moving, lim / np.abs(cu), np.inf)
            w = np.where(moving, cx / cu, 0.0)
            still = np.where(moving | (cx == 0.0), np.inf, lim / np.abs(cx))  # |cx x| <= a
        stage = np.minimum(still.min(axis=1), _static_bound(r, w, h2[:, 0]))
        x_max[:-1] = np.minimum(x_max[:-1], stage)
    if speed_bound is not None:
        x_max = np.minimum(x_max, np.asarray(speed_bound(grid), float) ** 2)
    return r, w, x_max


def _static_bound(r: np.ndarray, w: np.ndarray, h2: np.ndarray) -> np.ndarray:
    """Per stage (N-1,), the largest ``x >= 0`` where every lower line ``-r_p - w_p x`` stays
    under every upper line ``r_q - w_q x`` and under nothing that ``u >= -x / h2`` (``x_{i+1} >=
    0``) forbids: ``(w_q - w_p) x <= r_p + r_q`` and ``(w_q - 1 / h2) x <= r_q``. (Compiled
    within ``planners._cscan.rows``.)"""
    fin = np.isfinite(r)
    rr = np.where(fin, r, 0.0)
    ww = np.where(fin, w, 0.0)
    # Each pair once (p < q): of (p, q) and (q, p) the one with the positive slope counts, and
    # fl(w_q - w_p) = -fl(w_p - w_q), fl(r_p + r_q) = fl(r_q + r_p): |slope| gives its value.
    p, q = np.triu_indices(r.shape[1], k=1)
    slope = np.abs(ww[:, q] - ww[:, p])
    both = fin[:, p] & fin[:, q]
    with np.errstate(divide="ignore", invalid="ignore"):
        pair = np.where(both & (slope > 0.0), (rr[:, p] + rr[:, q]) / slope, np.inf)
        c = ww - 1.0 / h2[:, None]
        reach = np.where(fin & (c > 0.0), rr / c, np.inf)
    return np.minimum(pair.min(axis=1, initial=np.inf), reach.min(axis=1))


def _controllable(r: np.ndarray, w: np.ndarray, x_max: np.ndarray, h2: np.ndarray) -> np.ndarray:
    """Upper ends ``K`` (N,) of the controllable sets ``[0, K_i]`` (``K_{N-1} = 0``: at rest).
    Compiled (``planners._cscan.controllable``: the same floats) where it was built."""
    if _accel.cscan is not None:
        K_out = np.empty(len(x_max))
        _accel.cscan.controllable(r, w, x_max, h2, K_out)
        return K_out
    k = 1.0 / h2[:, None] - w  # lower line -r - w x <= (K - x) / h2  <=>  k x <= K / h2 + r
    with np.errstate(divide="ignore", invalid="ignore"):
        ok = np.isfinite(r) & (k > 0.0)
        g = np.where(ok, 1.0 / (h2[:, None] * k), 0.0).tolist()
        h = np.where(ok, r / k, np.inf).tolist()
    xm = x_max.tolist()
    n = len(xm)
    K = [0.0] * n
    nxt = 0.0
    for i in range(n - 2, -1, -1):
        best = xm[i]
        for gp, hp in zip(g[i], h[i]):
            v = gp * nxt + hp
            if v < best:
                best = v
        nxt = K[i] = best if best > 0.0 else 0.0
    return np.asarray(K)


def _forward(r: np.ndarray, w: np.ndarray, K: np.ndarray, h2: np.ndarray) -> np.ndarray:
    """The greedy forward pass from rest: the largest ``u`` under every upper line
    ``r - w x`` that keeps ``x_{i+1}`` in ``[0, K_{i+1}]``; returns ``x`` (N,). Compiled
    (``planners._cscan.forward``: the same floats) where it was built."""
    if _accel.cscan is not None:
        x_out = np.empty(len(K))
        _accel.cscan.forward(r, w, K, h2, x_out)
        return x_out
    rl = r.tolist()
    wl = w.tolist()
    Kl = K.tolist()
    hl = h2.tolist()
    n = len(Kl)
    x = [0.0] * n
    xi = 0.0
    for i in range(n - 1):
        u = (Kl[i + 1] - xi) / hl[i]
        for rq, wq in zip(rl[i], wl[i]):
            v = rq - wq * xi
            if v < u:
                u = v
        xn = xi + hl[i] * u
        xi = x[i + 1] = 0.0 if xn < 0.0 else (Kl[i + 1] if xn > Kl[i + 1] else xn)
    return np.asarray(x)


SpeedSolver = Literal["reachability", "toppra"]
"""``"reachability"``: :func:`_reachability` (the default); ``"toppra"``: the toppra library."""


def path_speeds(
    path: CubicSpline,
    grid: np.ndarray,
    vl: np.ndarray,
    al: np.ndarray,
    n_waypoints: int,
    speed_bound: Callable[[np.ndarray], np.ndarray] | None = None,
    solver: SpeedSolver = "reachability",
) -> np.ndarray:
    """TOPP-RA's time-optimal rest-to-rest path speeds (N,) on ``grid`` (N,) along ``path``
    (``q(s)``) under joint velocity and acceleration limits ``vl``, ``al`` (n,) and an optional
    bound on the path speed at the grid points, by ``solver``: the structured solver
    :func:`_reachability` (the default, about 3x faster) or the toppra library.

    Raises
    ------
    LimitsError
        No feasible parameterisation (``n_waypoints`` names the piece's size in the message).
    ValueError
        An unknown solver.
    """
    sd: np.ndarray | None
    if solver == "reachability":
        sd = _reachability(path, np.asarray(grid, float), vl, al, speed_bound)
    elif solver == "toppra":
        sd = _toppra_library(path, grid, vl, al, speed_bound)
    else:
        raise ValueError(f"unknown path-speed solver {solver!r} (choose from reachability, toppra)")
    return _rest_to_rest(sd, n_waypoints)


def straight_bounds(
    q: np.ndarray,
    s: np.ndarray,
    v_max: np.ndarray,
    a_max: np.ndarray,
    tip_speed_limit: float | None,
    tip_gain: TipGain | None,
) -> tuple[float, float, np.ndarray]:
    """Path speed and acceleration limits of a straight joint move, and its dq/ds (n,)."""
    dq_ds = (q[1] - q[0]) / (s[1] - s[0])
    d = np.abs(dq_ds)
    with np.errstate(divide="ignore"):
        v_s = float(np.min(np.where(d > 0, v_max / d, np.inf)))
        a_s = float(np.min(np.where(d > 0, a_max / d, np.inf)))
    if tip_speed_limit is not None:
        gain = 1.0
        if tip_gain is not None:
            w = np.linspace(0.0, 1.0, 9)[:, None]
            gain = float(np.max(tip_gain(q[0] + w * (q[1] - q[0]), np.repeat(dq_ds[None, :], 9, axis=0))))
        v_s = min(v_s, tip_speed_limit / max(gain, 1e-12))
    if not (math.isfinite(v_s) and math.isfinite(a_s)):
        raise LimitsError("a straight piece has no joint motion to time")
    return v_s, a_s, dq_ds


def tip_speed_bound(
    path: CubicSpline, tip_speed_limit: float | None, tip_gain: TipGain | None
) -> Callable[[np.ndarray], np.ndarray] | None:
    """The tip speed limit as a bound on the path speed (None without a limit)."""
    if tip_speed_limit is None:
        return None
    if tip_gain is None:
        return lambda ss: np.full(len(ss), float(tip_speed_limit))
    return lambda ss: tip_speed_limit / np.maximum(tip_gain(path(ss), path(ss, 1)), 1e-12)
