"""The project's one joint-trajectory type, its dense limit check and its CSV files.

A :class:`JointTrajectory` is a sequence of rest-to-rest pieces. Each piece is a geometric
joint path ``q(s)`` (a cubic spline over the path coordinate ``s``) and a piecewise-cubic time
law ``s(t)`` between its knots::

    s(t)   = s_i + sd_i tau + sdd_i tau^2 / 2 + sddd_i tau^3 / 6,   tau = t - t_i,   t_i <= t < t_{i+1}
    q      = q(s),   qd = q'(s) sd,   qdd = q''(s) sd^2 + q'(s) sdd,
    qddd   = q'''(s) sd^3 + 3 q''(s) sd sdd + q'(s) sddd

TOPP-RA's output (``ParametrizeConstAccel``) has ``sddd = 0`` (constant path acceleration
between grid points, jumping at them); the jerk-limited law of :mod:`planners.jerk` is C2
(``sdd`` continuous, the path jerk ``sddd`` piecewise constant). Positions, velocities,
accelerations and jerks can be sampled at any rate, vectorised. Before ``t = 0`` and after
the end the arm holds its first / last pose at rest.

Files (CONTRACT.md): ``joints.csv`` = ``time,<joints>,<joints>_vel,<joints>_acc,pen_down``
at a fixed rate from 0 to the end; ``path.csv`` = ``time,x,y,z,pen_down``. Both are written
to a temporary file in the same folder and renamed when complete.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from scipy.interpolate import CubicSpline

from common.files import atomic_write_text
from planners import _accel
from planners._np import clip
from planners.errors import SampleRateError, TrajectoryFileError
from robots.registry import RobotSpec

__all__ = [
    "TimedPiece",
    "JointTrajectory",
    "JointSamples",
    "LimitCheck",
    "TrajectoryLike",
    "check_limits",
    "sample_times",
    "write_joints_csv",
    "read_joints_csv",
    "write_path_csv",
    "read_path_csv",
]

_NEWTON_ROUNDS = 8  # TimedPiece.time_at's Newton rounds at most (then bisection on the lanes left)


class TrajectoryLike(Protocol):
    """What the simulation and the writers need from a trajectory (duck typing)."""

    duration: float
    joint_names: tuple[str, ...]

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def pen_down(self, t: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True, eq=False)
class TimedPiece:
    """One rest-to-rest piece of a trajectory.

    Attributes
    ----------
    t0 : float
        Start time of the piece in the trajectory (s).
    t : np.ndarray
        (N,) local times of the grid points (s), ``t[0] = 0``.
    s : np.ndarray
        (N,) path coordinate at the grid points.
    sd : np.ndarray
        (N,) path velocity at the grid points (``sd[0] = sd[-1] = 0``).
    sdd : np.ndarray
        (N - 1,) path acceleration at the start of each interval (constant on it when
        ``sddd`` is None).
    path : CubicSpline
        ``q(s)``, (n,) values.
    pen_down : bool
        Pen on the paper along this piece.
    sddd : np.ndarray or None
        (N - 1,) constant path jerk on each interval (None: zero, TOPP-RA's law).
    """

    t0: float
    t: np.ndarray
    s: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    path: CubicSpline
    pen_down: bool
    sddd: np.ndarray | None = None

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def time_at(self, s_query: np.ndarray) -> np.ndarray:
        """Local times (M,) at which the piece reaches path coordinates ``s_query`` (M,). With a
        jerk, compiled where it was built (``planners._cscan.time_at``: the same rounds, the same floats)."""
        if self.sddd is not None and _accel.cscan is not None:
            sq = np.ascontiguousarray(s_query, float)
            out = np.empty(sq.shape)
            _accel.cscan.time_at(self.s, self.t, self.sd, self.sdd, self.sddd, sq, out, _NEWTON_ROUNDS)
            return out
        sq = clip(np.asarray(s_query, float), self.s[0], self.s[-1])
        i = clip(np.searchsorted(self.s, sq, side="right") - 1, 0, len(self.sdd) - 1)
        d = sq - self.s[i]
        if self.sddd is not None:  # s(t) is monotone on each interval: safeguarded Newton, vectorised
            h = (self.t[1:] - self.t[:-1])[i]
            sd, sdd, sddd = self.sd[i], self.sdd[i], self.sddd[i]
            half_sdd, half_sddd = 0.5 * sdd, 0.5 * sddd
            with np.errstate(divide="ignore", invalid="ignore"):  # start: the law without its jerk
                den = sd + np.sqrt(np.maximum(sd * sd + 2.0 * sdd * d, 0.0))
                tau = clip(np.where(den > 0, 2.0 * d / den, 0.5 * h), 0.0, h)
            tol = 1e-14 * (np.abs(self.s[1:] - self.s[:-1])[i] + 1e-300)

            def cubic(x, k=slice(None)):
                return x * (sd[k] + x * (half_sdd[k] + x * sddd[k] / 6.0)) - d[k]

            # At a knot (d = 0) and at the end of the law (at rest: a multiple root there, where
            # Newton would crawl) the answer is known.
            end = sq >= self.s[-1]
            tau[end] = h[end]
            end |= d <= 0.0
            tau[d <= 0.0] = 0.0
            moving = ~end
            with np.errstate(divide="ignore", invalid="ignore"):
                prev = None
                for rounds in range(_NEWTON_ROUNDS):  # Newton steps, clipped to [0, h]
                    f = cubic(tau)
                    if (np.abs(f) <= tol).all():
                        break
                    nt = tau - f / (sd + tau * (sdd + half_sddd * tau))
                    nt = np.where(np.isfinite(nt) & moving, clip(nt, 0.0, h), tau)
                    # A fixed point of the step: the rounds left would change nothing, so stopping
                    # gives all the rounds' floats. Bytes, not ==: a nan lane (kept as it was)
                    # equals itself, and the test is bit for bit.
                    if nt.tobytes() == tau.tobytes():
                        break
                    if prev is not None and _settled(tau, nt, prev):
                        # The rounds left alternate: the next stops at its tolerance check with nt,
                        # the one after cannot (tau failed it); else an even number of them ends
                        # at nt, an odd one at tau. Stopping here gives their floats.
                        if (_NEWTON_ROUNDS - 1 - rounds) % 2 == 0 or (np.abs(cubic(nt)) <= tol).all():
                            tau = nt
                        break
                    prev, tau = tau, nt
            left = np.flatnonzero((np.abs(cubic(tau)) > tol) & moving)
            if len(left):  # the few Newton did not finish (near rest): bisection on those only
                lo, hi = np.zeros(len(left)), h[left]
                mid = 0.5 * (lo + hi)
                for _ in range(48):
                    f = cubic(mid, left)
                    if np.all(np.abs(f) <= tol[left]):
                        break
                    lo, hi = np.where(f < 0, mid, lo), np.where(f < 0, hi, mid)
                    mid = 0.5 * (lo + hi)
                tau[left] = mid
            return self.t[i] + np.where(d > 0.0, tau, 0.0)
        root = np.sqrt(np.maximum(self.sd[i] ** 2 + 2.0 * self.sdd[i] * d, 0.0))
        den = self.sd[i] + root
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = np.where(den > 0, 2.0 * d / den, 0.0)
        return self.t[i] + tau

    def law(self, tl: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The time law at local times ``tl`` (clipped to the piece): s, sd, sdd, sddd, each (len(tl),)."""
        tl = clip(np.asarray(tl, float), 0.0, self.t[-1])
        i = clip(np.searchsorted(self.t, tl, side="right") - 1, 0, len(self.sdd) - 1)
        tau = tl - self.t[i]
        a = self.sdd[i]
        j = np.zeros(len(tl)) if self.sddd is None else self.sddd[i]
        sd = np.maximum(self.sd[i] + tau * (a + 0.5 * j * tau), 0.0)
        s = clip(self.s[i] + tau * (self.sd[i] + tau * (0.5 * a + j * tau / 6.0)), self.s[0], self.s[-1])
        return s, sd, a + j * tau, j

    def evaluate(self, tl: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd (len(tl), n) at local times ``tl`` (clipped to the piece)."""
        s, sd, sdd, _ = self.law(tl)
        q = self.path(s)
        d1 = self.path(s, 1)
        d2 = self.path(s, 2)
        return q, d1 * sd[:, None], d2 * (sd * sd)[:, None] + d1 * sdd[:, None]

    def evaluate_jerk(self, tl: np.ndarray) -> np.ndarray:
        """qddd (len(tl), n) (rad/s^3) at local times ``tl`` (clipped to the piece)."""
        s, sd, sdd, sddd = self.law(tl)
        d1, d2, d3 = self.path(s, 1), self.path(s, 2), self.path(s, 3)
        return d3 * (sd**3)[:, None] + 3.0 * d2 * (sd * sdd)[:, None] + d1 * sddd[:, None]

    def check_times(self) -> np.ndarray:
        """Local times where the jerk may jump (s): the law's knots and the times the spline's
        breakpoints are passed, each just before and just after (1 ns)."""
        knots = np.concatenate([self.t, self.time_at(self.path.x)])
        return clip(np.concatenate([knots - 1e-9, knots + 1e-9]), 0.0, self.t[-1])


def _settled(tau: np.ndarray, nt: np.ndarray, prev: np.ndarray) -> bool:
    """Whether :meth:`TimedPiece.time_at`'s Newton rounds have settled into a cycle of two: every
    lane at a fixed point of the step (``nt == tau``) or back where it was a round ago (``nt ==
    prev``), bit for bit. The rounds after then alternate between ``nt`` and ``tau``."""
    bits = nt.view(np.int64)
    return bool(((bits == tau.view(np.int64)) | (bits == prev.view(np.int64))).all())


class JointTrajectory:
    """A joint trajectory made of rest-to-rest pieces (see the module docstring).

    Parameters
    ----------
    pieces : sequence of TimedPiece
        Consecutive pieces (their ``t0`` must chain).
    joint_names : sequence of str
    q_start : np.ndarray
        (n,) pose at t = 0 (and before), used when there are no pieces.
    waypoint_times : np.ndarray, optional
        (K,) times at which the trajectory passes the waypoints of the joint path it was made
        from.
    jerk_free_duration : float, optional
        Of a jerk-limited trajectory: the duration (s) of the jerk-free TOPP-RA plan of the same
        pieces, for comparison.
    """

    def __init__(
        self,
        pieces: Sequence[TimedPiece],
        joint_names: Sequence[str],
        q_start: np.ndarray,
        waypoint_times: np.ndarray | None = None,
        jerk_free_duration: float | None = None,
    ):
        self.pieces: tuple[TimedPiece, ...] = tuple(pieces)
        self.jerk_free_duration = None if jerk_free_duration is None else float(jerk_free_duration)
        self.waypoint_times = None if waypoint_times is None else np.asarray(waypoint_times, float)
        self.joint_names: tuple[str, ...] = tuple(joint_names)
        self.q_start = np.asarray(q_start, float).copy()
        self.q_end = self.pieces[-1].path(self.pieces[-1].s[-1]) if self.pieces else self.q_start.copy()
        self._t0 = np.array([p.t0 for p in self.pieces] + [self.duration_of(self.pieces)])
        self.duration: float = float(self._t0[-1])

    @staticmethod
    def duration_of(pieces: Sequence[TimedPiece]) -> float:
        return float(pieces[-1].t0 + pieces[-1].duration) if pieces else 0.0

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def piece_start_times(self) -> np.ndarray:
        """(P + 1,) start times of the pieces and the end time (s)."""
        return self._t0.copy()

    def _piece_index(self, t: np.ndarray) -> np.ndarray:
        return clip(np.searchsorted(self._t0, t, side="right") - 1, 0, max(len(self.pieces) - 1, 0))

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities, accelerations at times ``t`` (any shape -> (len, n) each)."""
        t = np.atleast_1d(np.asarray(t, float)).ravel()
        n = self.n_joints
        q = np.empty((len(t), n))
        qd = np.zeros((len(t), n))
        qdd = np.zeros((len(t), n))
        if not self.pieces:
            q[:] = self.q_start
            return q, qd, qdd
        before = t < 0.0
        after = t >= self.duration
        idx = self._piece_index(t)
        for k in np.unique(idx[~(before | after)]):
            m = (idx == k) & ~(before | after)
            p = self.pieces[k]
            q[m], qd[m], qdd[m] = p.evaluate(t[m] - p.t0)
        q[before] = self.q_start
        q[after] = self.q_end
        return q, qd, qdd

    def sample_jerk(self, t) -> np.ndarray:
        """Joint jerks (len(t), n) (rad/s^3) at times ``t`` (zero at rest before and after)."""
        t = np.atleast_1d(np.asarray(t, float)).ravel()
        out = np.zeros((len(t), self.n_joints))
        inside = (t >= 0.0) & (t < self.duration)
        idx = self._piece_index(t)
        for k in np.unique(idx[inside]) if self.pieces else ():
            m = (idx == k) & inside
            p = self.pieces[k]
            out[m] = p.evaluate_jerk(t[m] - p.t0)
        return out

    def check_times(self) -> np.ndarray:
        """Times (s) where the jerk may jump (every piece's :meth:`TimedPiece.check_times`)."""
        if not self.pieces:
            return np.zeros(0)
        return np.concatenate([p.t0 + p.check_times() for p in self.pieces])

    @property
    def jerk_limited(self) -> bool:
        """Whether every piece has a C2 (jerk-limited) time law."""
        return bool(self.pieces) and all(p.sddd is not None for p in self.pieces)

    def positions(self, t) -> np.ndarray:
        """Positions (len(t), n) at times ``t``."""
        return self.sample(t)[0]

    def pen_down(self, t) -> np.ndarray:
        """Whether the plan has the pen on the paper at times ``t`` (bool array)."""
        t = np.atleast_1d(np.asarray(t, float)).ravel()
        if not self.pieces:
            return np.zeros(len(t), bool)
        flags = np.array([p.pen_down for p in self.pieces])
        out = flags[self._piece_index(t)]
        out[(t < 0.0) | (t > self.duration)] = False
        return out


@dataclass(frozen=True, eq=False)
class JointSamples:
    """Joint samples read back from ``joints.csv`` (trajectory-like: ``sample``, ``pen_down``).

    Attributes
    ----------
    time : np.ndarray
        (N,) s.
    q, qd, qdd : np.ndarray
        (N, n) rad, rad/s, rad/s^2.
    pen : np.ndarray
        (N,) bool.
    joint_names : tuple[str, ...]
    """

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    pen: np.ndarray
    joint_names: tuple[str, ...]

    @property
    def duration(self) -> float:
        return float(self.time[-1]) if len(self.time) else 0.0

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Linear interpolation of the samples at times ``t``."""
        t = np.atleast_1d(np.asarray(t, float)).ravel()

        def interp(a: np.ndarray) -> np.ndarray:
            return np.column_stack([np.interp(t, self.time, a[:, j]) for j in range(a.shape[1])])

        return interp(self.q), interp(self.qd), interp(self.qdd)

    def pen_down(self, t) -> np.ndarray:
        """The pen flag of the last sample at or before each time."""
        t = np.atleast_1d(np.asarray(t, float)).ravel()
        i = np.clip(np.searchsorted(self.time, t, side="right") - 1, 0, len(self.time) - 1)
        out = self.pen[i].copy()
        out[(t < 0.0) | (t > self.duration)] = False
        return out


@dataclass(frozen=True)
class LimitCheck:
    """A dense check of a trajectory against the joint limits.

    Attributes
    ----------
    rate_hz : float
        Sampling rate of the check.
    max_velocity_ratio, max_acceleration_ratio : float
        Largest ``|qd| / v_max`` and ``|qdd| / a_max`` over all samples and joints.
    max_position_violation_rad : float
        Largest excursion beyond a position limit (0 if none).
    saturated_fraction : float
        Fraction of the moving time during which some joint uses at least ``threshold`` of a
        velocity or acceleration limit (or the tip speed its limit; or, when the jerk is
        enforced, its jerk limit).
    threshold : float
    velocity_ratio_by_joint, acceleration_ratio_by_joint : tuple[float, ...]
    max_tip_speed_ratio : float or None
        Largest tip speed / tip speed limit, when a tip speed limit and tip speeds are given.
    samples : int
    max_jerk_ratio : float or None
        Largest ``|qddd| / j_max``: of a jerk-limited trajectory at the check's samples and at
        the times where the jerk may jump (:meth:`JointTrajectory.check_times`); of a jerk-free
        one by finite differences of the sampled accelerations; None for trajectories that
        cannot give their jerk.
    jerk_ratio_by_joint : tuple[float, ...]
    jerk_enforced : bool
        Whether :meth:`within` holds the jerk to its limit too (a jerk-limited plan).
    """

    rate_hz: float
    max_velocity_ratio: float
    max_acceleration_ratio: float
    max_position_violation_rad: float
    saturated_fraction: float
    threshold: float
    velocity_ratio_by_joint: tuple[float, ...]
    acceleration_ratio_by_joint: tuple[float, ...]
    max_tip_speed_ratio: float | None
    samples: int
    max_jerk_ratio: float | None = None
    jerk_ratio_by_joint: tuple[float, ...] = ()
    jerk_enforced: bool = False

    def within(self, tol: float = 1.005) -> bool:
        """Whether both ratios are at most ``tol`` and no position limit is passed."""
        ok = self.max_velocity_ratio <= tol and self.max_acceleration_ratio <= tol
        ok = ok and self.max_position_violation_rad <= 1e-9
        if self.max_tip_speed_ratio is not None:
            ok = ok and self.max_tip_speed_ratio <= tol
        if self.jerk_enforced and self.max_jerk_ratio is not None:
            ok = ok and self.max_jerk_ratio <= tol
        return ok

    def to_dict(self) -> dict:
        return {
            "rate_hz": self.rate_hz,
            "max_velocity_ratio": self.max_velocity_ratio,
            "max_acceleration_ratio": self.max_acceleration_ratio,
            "max_position_violation_rad": self.max_position_violation_rad,
            "saturated_fraction": self.saturated_fraction,
            "saturation_threshold": self.threshold,
            "velocity_ratio_by_joint": list(self.velocity_ratio_by_joint),
            "acceleration_ratio_by_joint": list(self.acceleration_ratio_by_joint),
            "max_tip_speed_ratio": self.max_tip_speed_ratio,
            "samples": self.samples,
            "max_jerk_ratio": self.max_jerk_ratio,
            "jerk_ratio_by_joint": list(self.jerk_ratio_by_joint),
            "jerk_enforced": self.jerk_enforced,
        }


def check_rate_hz(rate_hz: float, *, max_hz: float = math.inf, name: str = "sample rate") -> float:
    """``rate_hz`` as a float if it is finite, above 0 and at most ``max_hz``: the one check of a
    sample rate (the trajectory sampler's, and the run's ``--rate``).

    ``name`` is what the message calls the rate (e.g. ``"--rate"``). Raises
    :class:`~planners.errors.SampleRateError` (exit 2) otherwise; the message names the valid range.
    """
    try:
        r = float(rate_hz)
    except (TypeError, ValueError):
        raise SampleRateError(f"{name} must be a positive number of Hz, got {rate_hz!r}") from None
    if not (math.isfinite(r) and r > 0):
        raise SampleRateError(f"{name} must be a positive number of Hz, got {rate_hz!r}")
    if r > max_hz:
        raise SampleRateError(
            f"{name} {r:g} Hz is above the highest sample rate, {max_hz:g} Hz "
            f"(valid: more than 0 and at most {max_hz:g} Hz)"
        )
    return r


def sample_times(duration: float, rate_hz: float) -> np.ndarray:
    """Times ``k / rate_hz`` from 0 until the first one at or after ``duration`` (s)."""
    rate_hz = check_rate_hz(rate_hz)
    n = int(math.ceil(duration * rate_hz - 1e-9)) + 1
    return np.arange(max(n, 1)) / rate_hz


def _jerk_check(
    traj, spec: RobotSpec, t: np.ndarray, qdd: np.ndarray, enforce: bool | None
) -> tuple[dict, np.ndarray | None]:
    """The jerk fields of :class:`LimitCheck` and, when the jerk is enforced, the largest jerk
    ratio at each of ``t`` (else None).

    A jerk-limited trajectory: its jerk at ``t`` and at its check times. Any other trajectory
    that can sample its jerk (TOPP-RA's constant-acceleration law, whose acceleration jumps at
    its grid points): the finite differences of its accelerations ``qdd`` at ``t``, the jerk a
    controller sampling it at that rate sees.
    """
    if not hasattr(traj, "sample_jerk"):
        return {}, None
    if traj.jerk_limited:
        tt = np.r_[t, traj.check_times()]
        rj = np.abs(traj.sample_jerk(tt)) / spec.j_max
    else:
        rj = np.abs(np.diff(qdd, axis=0) / np.diff(t)[:, None]) / spec.j_max if len(t) > 1 else np.zeros((0, spec.dof))
    by_joint = rj.max(axis=0) if len(rj) else np.zeros(spec.dof)
    enforced = bool(traj.jerk_limited if enforce is None else enforce)
    fields = {
        "max_jerk_ratio": float(by_joint.max()),
        "jerk_ratio_by_joint": tuple(float(x) for x in by_joint),
        "jerk_enforced": enforced,
    }
    return fields, (rj[: len(t)].max(axis=1) if enforced and traj.jerk_limited else None)


def check_limits(
    traj,
    spec: RobotSpec,
    *,
    rate_hz: float = 1000.0,
    threshold: float = 0.95,
    tip_speed: np.ndarray | None = None,
    tip_speed_limit: float | None = None,
    jerk: bool | None = None,
) -> LimitCheck:
    """Sample ``traj`` at ``rate_hz`` and compare with the robot's limits.

    Parameters
    ----------
    traj : JointTrajectory or any object with ``duration`` and ``sample(t)``
    spec : RobotSpec
        Its position, velocity and acceleration limits are used.
    rate_hz : float
    threshold : float
        A sample counts as saturated when some ratio reaches this.
    tip_speed : np.ndarray, optional
        (N,) tip speeds (m/s) at the check's sample times, with ``tip_speed_limit`` (m/s).
    jerk : bool, optional
        Whether :meth:`LimitCheck.within` holds the jerk to ``spec.j_max`` (default: when the
        trajectory is jerk-limited). The jerk is measured whenever ``traj`` can give it
        (``sample_jerk``), at the samples and at ``traj.check_times()``.

    Returns
    -------
    LimitCheck
    """
    t = sample_times(traj.duration, rate_hz)
    q, qd, qdd = traj.sample(t)
    rv = np.abs(qd) / spec.v_max
    ra = np.abs(qdd) / spec.a_max
    pos = np.maximum(np.max(q - spec.q_upper, initial=0.0), np.max(spec.q_lower - q, initial=0.0))
    r = np.maximum(rv.max(axis=1), ra.max(axis=1))
    jerk_fields, rj_t = _jerk_check(traj, spec, t, qdd, jerk)
    if rj_t is not None:  # a jerk-limited plan saturates its jerk limit too
        r = np.maximum(r, rj_t)
    tip_ratio = None
    if tip_speed is not None and tip_speed_limit is not None:
        tr = np.asarray(tip_speed) / tip_speed_limit
        tip_ratio = float(tr.max()) if len(tr) else 0.0
        r = np.maximum(r, tr)
    # Time at rest between pieces does not count as moving time (there is none by design,
    # but a held end pose or a zero-length trajectory must not divide by zero).
    moving = np.linalg.norm(qd, axis=1) > 0.0
    moving |= np.linalg.norm(qdd, axis=1) > 0.0
    sat = float(np.mean(r[moving] >= threshold)) if np.any(moving) else 0.0
    return LimitCheck(
        rate_hz=float(rate_hz),
        max_velocity_ratio=float(rv.max()) if rv.size else 0.0,
        max_acceleration_ratio=float(ra.max()) if ra.size else 0.0,
        max_position_violation_rad=float(pos),
        saturated_fraction=sat,
        threshold=float(threshold),
        velocity_ratio_by_joint=tuple(float(x) for x in rv.max(axis=0)),
        acceleration_ratio_by_joint=tuple(float(x) for x in ra.max(axis=0)),
        max_tip_speed_ratio=tip_ratio,
        samples=len(t),
        **jerk_fields,
    )


# --------------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------------


def _format_rows(columns: list[np.ndarray]) -> str:
    data = np.column_stack(columns)
    buf = io.StringIO()
    np.savetxt(buf, data, delimiter=",", fmt="%.15g")
    return buf.getvalue()


def write_joints_csv(traj, path: str | os.PathLike, rate_hz: float = 100.0) -> int:
    """Write ``joints.csv`` (CONTRACT.md) sampled at ``rate_hz``; returns the number of rows.

    ``traj``: a :class:`JointTrajectory` or any object with ``duration``, ``joint_names``,
    ``sample(t)`` and ``pen_down(t)``.
    """
    t = sample_times(traj.duration, rate_hz)
    q, qd, qdd = traj.sample(t)
    pen = np.asarray(traj.pen_down(t), bool).astype(float)
    names = list(traj.joint_names)
    header = ",".join(["time"] + names + [f"{j}_vel" for j in names] + [f"{j}_acc" for j in names] + ["pen_down"])
    body = _format_rows([t[:, None], q, qd, qdd, pen[:, None]])
    atomic_write_text(Path(path), header + "\n" + body)
    return len(t)


def _read_csv(path: str | os.PathLike) -> tuple[list[str], np.ndarray]:
    path = Path(path)
    if not path.is_file():
        raise TrajectoryFileError(f"no such file: {str(path)!r}")
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as exc:
        raise TrajectoryFileError(f"cannot read {str(path)!r}: {exc}") from None
    if not rows:
        raise TrajectoryFileError(f"{str(path)!r} is empty")
    header = [h.strip() for h in rows[0]]
    body = [r for r in rows[1:] if r]
    try:
        data = np.array(body, dtype=float).reshape(len(body), len(header))
    except ValueError:
        raise TrajectoryFileError(f"{str(path)!r}: every row must hold {len(header)} numbers") from None
    if not np.all(np.isfinite(data)):
        raise TrajectoryFileError(f"{str(path)!r} holds non-finite numbers")
    return header, data


def read_joints_csv(path: str | os.PathLike) -> JointSamples:
    """Read a ``joints.csv`` back (the loader of :func:`write_joints_csv`'s files)."""
    header, data = _read_csv(path)
    if len(header) < 5 or header[0] != "time" or header[-1] != "pen_down" or (len(header) - 2) % 3:
        raise TrajectoryFileError(
            f"{str(path)!r}: header must be time,<joints...>,<joints>_vel...,<joints>_acc...,pen_down"
        )
    n = (len(header) - 2) // 3
    names = header[1 : 1 + n]
    if header[1 + n : 1 + 2 * n] != [f"{j}_vel" for j in names] or header[1 + 2 * n : 1 + 3 * n] != [
        f"{j}_acc" for j in names
    ]:
        raise TrajectoryFileError(f"{str(path)!r}: velocity / acceleration columns do not match the joint names")
    if len(data) == 0:
        raise TrajectoryFileError(f"{str(path)!r} holds no samples")
    t = data[:, 0]
    if np.any(np.diff(t) <= 0):
        raise TrajectoryFileError(f"{str(path)!r}: times must increase")
    return JointSamples(
        time=t,
        q=data[:, 1 : 1 + n],
        qd=data[:, 1 + n : 1 + 2 * n],
        qdd=data[:, 1 + 2 * n : 1 + 3 * n],
        pen=data[:, -1] > 0.5,
        joint_names=tuple(names),
    )


def write_path_csv(path: str | os.PathLike, time: np.ndarray, points: np.ndarray, pen_down: np.ndarray) -> int:
    """Write ``path.csv``: ``time,x,y,z,pen_down`` (s, m world); returns the number of rows."""
    time = np.asarray(time, float).ravel()
    points = np.asarray(points, float).reshape(len(time), 3)
    pen = np.asarray(pen_down, bool).ravel().astype(float)
    body = _format_rows([time[:, None], points, pen[:, None]])
    atomic_write_text(Path(path), "time,x,y,z,pen_down\n" + body)
    return len(time)


def read_path_csv(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read ``path.csv`` back: (time (N,), points (N, 3), pen_down (N,) bool)."""
    header, data = _read_csv(path)
    if header != ["time", "x", "y", "z", "pen_down"]:
        raise TrajectoryFileError(f"{str(path)!r}: header must be time,x,y,z,pen_down")
    return data[:, 0], data[:, 1:4], data[:, 4] > 0.5
