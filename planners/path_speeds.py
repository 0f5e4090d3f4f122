"""TOPP-RA path speeds of one retimed piece: its constraints, extra path-speed bounds, the time law.

* :func:`toppra_speeds`: TOPP-RA's time-optimal rest-to-rest path speeds on a grid under joint
  velocity and acceleration limits (:func:`joint_constraints`, cached) and an optional bound on
  the path speed (:class:`PathSpeedBound`; :func:`constant_bound`, :func:`tip_speed_bound`);
* :func:`time_law`: the grid times and constant path accelerations of such a profile;
* :func:`trapezoid`, :func:`straight_bounds`: the exact profile of a straight joint move.

Units: ``s`` in the piece's path coordinate (m of tip path, or rad of joint path), ``sd`` per
second, limits in rad/s and rad/s^2. Used by :mod:`planners.retime`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from planners._toppra import toppra  # toppra without matplotlib (see there)
from planners.errors import LimitsError

__all__ = [
    "TipGain",
    "PathSpeedBound",
    "joint_constraints",
    "constant_bound",
    "tip_speed_bound",
    "toppra_speeds",
    "time_law",
    "trapezoid",
    "straight_bounds",
]


def time_law(s: np.ndarray, sd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grid times (N,) and constant accelerations (N-1,) of a path-velocity profile."""
    ds = np.diff(s)
    den = sd[:-1] + sd[1:]
    if np.any(den <= 0.0):
        raise LimitsError("the retimed path stops inside a piece (the limits leave no feasible speed)")
    t = np.r_[0.0, np.cumsum(2.0 * ds / den)]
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


_LinearConstraint: Any = toppra.constraint.LinearConstraint


class PathSpeedBound(_LinearConstraint):
    """TOPP-RA constraint sd <= bound(s) with ``bound`` evaluated at the grid points."""

    def __init__(self, bound: Callable[[np.ndarray], np.ndarray]):
        super().__init__()
        self.dof = -1
        self._bound = bound

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
        ub = np.asarray(self._bound(np.asarray(gridpoints, float)), float)
        xbound = np.column_stack([np.zeros(len(ub)), ub * ub])
        return None, None, None, None, None, None, xbound


_CONSTRAINTS: dict[bytes, list] = {}


def joint_constraints(vl: np.ndarray, al: np.ndarray) -> list:
    """TOPP-RA joint velocity and acceleration constraints (cached: they do not depend on the path)."""
    key = np.r_[vl, al].tobytes()
    found = _CONSTRAINTS.get(key)
    if found is None:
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


def toppra_speeds(
    tp,
    grid: np.ndarray,
    vl: np.ndarray,
    al: np.ndarray,
    n_waypoints: int,
    speed_bound: Callable[[np.ndarray], np.ndarray] | None = None,
) -> np.ndarray:
    """TOPP-RA's time-optimal path speeds (N,) on ``grid`` from rest to rest (``speed_bound``:
    an extra bound on the path speed at the grid points)."""
    constraints = joint_constraints(vl, al)
    if speed_bound is not None:
        constraints = constraints + [PathSpeedBound(speed_bound)]
    inst = toppra.algorithm.TOPPRA(
        constraints, tp, gridpoints=grid, solver_wrapper="seidel", parametrizer="ParametrizeConstAccel"
    )
    _, sd, _ = inst.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        raise LimitsError(
            f"TOPP-RA found no time parameterisation within the joint limits for a piece of {n_waypoints} waypoints"
        )
    sd = np.maximum(np.asarray(sd, float), 0.0)
    sd[0] = sd[-1] = 0.0
    return sd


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
