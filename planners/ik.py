"""Joint paths from pen plans: a damped-least-squares tracker checked by Drake, with Drake's
InverseKinematics (SNOPT) as the fallback.

Task at every waypoint ``p`` (world frame): the pen tip at ``p`` and the flange (the pen's top,
``L`` = pen length above the tip) at ``p + L n`` with ``n`` the paper normal. Two point
constraints make the pen perpendicular to the paper and leave it free to turn about its own
axis (5 constraints; the iiwa and the Panda keep 2 redundant degrees of freedom, the UR5e 1).

* Tracker: from the previous waypoint's solution (extrapolated linearly), Newton steps
  ``dq = J^T (J J^T + lambda^2 I)^-1 e`` on the stacked 6 x n translational Jacobian of both
  points (Drake's ``CalcJacobianTranslationalVelocity``), clipped to the joint limits, until
  Drake's forward kinematics puts both points within ``tol_m``. The minimal-norm steps keep
  the arm on one solution branch.
* Fallback, where the tracker does not converge, leaves the limits or jumps: one reused
  ``InverseKinematics`` program (joint limits, both points within a ``snopt_tol_m`` box, a
  quadratic cost toward the previous solution, warm-started from it), solved by SNOPT and then
  polished by the tracker's Newton steps (the box plus the cost alone would stop on the box's
  corner, an error of sqrt(3) * tol).
* Every waypoint's final error is Drake's forward kinematics of the returned joints; one that
  cannot be reached within ``max_error_m`` raises :class:`~planners.errors.UnreachableError`
  naming its index and position.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from planners._np import solve1
from planners.errors import InvalidPathError, UnreachableError
from planners.pen_plan import PenPlan
from robots.registry import RobotSpec
from robots.scene import Scene, build_scene

__all__ = ["IKSettings", "JointPath", "JointPathSolver"]

# The Newton step's 6 x 6 solve is planners._np.solve1, np.linalg.solve's own gufunc (the same
# floats; J J^T + lambda^2 I is positive definite, never singular); _max_reduce is the ufunc
# reduction behind ndarray.max, without its Python wrapper.
_max_reduce = np.maximum.reduce


@dataclass(frozen=True)
class IKSettings:
    """Settings of :class:`JointPathSolver` (lengths in m, angles in rad).

    Attributes
    ----------
    tol_m : float
        Tracker convergence: both points within this distance (per coordinate).
    max_error_m : float
        A waypoint whose tip error exceeds this is unreachable (the project's bound: 0.05 mm).
    max_iter : int
        Newton iterations per waypoint before falling back to SNOPT.
    damping : float
        Damping ``lambda`` of the least-squares step (m).
    snopt_tol_m : float
        Half-width of the SNOPT position boxes.
    cost_weight : float
        Weight of the cost toward the previous solution (per rad^2).
    max_step_rad, step_rad_per_m : float
        A joint step larger than ``max_step_rad + step_rad_per_m * d`` between consecutive
        waypoints ``d`` m apart counts as a branch jump.
    method : str
        ``"tracker"`` (default): the Newton tracker, SNOPT where it fails; ``"snopt"``: Drake's
        InverseKinematics at every waypoint (then the tracker's Newton steps polish it).
    """

    tol_m: float = 1e-8
    max_error_m: float = 5e-5
    max_iter: int = 12
    damping: float = 1e-4
    snopt_tol_m: float = 1e-6
    cost_weight: float = 1.0
    max_step_rad: float = 0.35
    step_rad_per_m: float = 10.0
    method: Literal["tracker", "snopt"] = "tracker"

    def __post_init__(self) -> None:
        if self.method not in ("tracker", "snopt"):
            raise InvalidPathError(f"unknown IK method {self.method!r} (choose from tracker, snopt)")
        if not self.damping > 0.0:  # the damped step's system is then never singular (planners._np.solve1)
            raise InvalidPathError(f"IK damping must be > 0 m, got {self.damping!r}")


@dataclass(frozen=True, eq=False)
class JointPath:
    """Joint positions for every waypoint of a pen plan, with their measured accuracy.

    Attributes
    ----------
    q : np.ndarray
        (K, n) joint positions (rad).
    points : np.ndarray
        (K, 3) target pen-tip positions (m, world).
    pen_down : np.ndarray
        (K,) bool, from the plan.
    breaks : np.ndarray
        (B,) int, the plan's break indices.
    normal : np.ndarray
        (3,) paper normal.
    tip_error_m : np.ndarray
        (K,) distance between the target and the pen tip by Drake's forward kinematics (m).
    axis_error_rad : np.ndarray
        (K,) angle between the pen axis and the paper normal (rad).
    n_fallback : int
        Waypoints solved by the SNOPT fallback.
    joint_names : tuple[str, ...]
    """

    q: np.ndarray
    points: np.ndarray
    pen_down: np.ndarray
    breaks: np.ndarray
    normal: np.ndarray
    tip_error_m: np.ndarray
    axis_error_rad: np.ndarray
    n_fallback: int
    joint_names: tuple[str, ...]

    @property
    def max_error_m(self) -> float:
        return float(self.tip_error_m.max())

    @property
    def mean_error_m(self) -> float:
        return float(self.tip_error_m.mean())

    @property
    def max_axis_error_rad(self) -> float:
        return float(self.axis_error_rad.max())

    @property
    def max_joint_step_rad(self) -> float:
        """Largest change of any joint between consecutive waypoints (rad)."""
        if len(self.q) < 2:
            return 0.0
        return float(np.abs(np.diff(self.q, axis=0)).max())


class _Fallback:
    """The fallback program of a :class:`JointPathSolver`: one ``InverseKinematics`` (joint
    limits, the tip and the pen's top in boxes, a quadratic cost toward a reference) and SNOPT,
    reused with the bounds and cost updated per waypoint. Built when a first waypoint needs it,
    so that plans the tracker solves alone do not import ``pydrake.multibody.inverse_kinematics``
    (and ``pydrake.planning`` with it: ~35 ms of a command's start)."""

    def __init__(self, scene: Scene, cost_weight: float):
        from pydrake.multibody.inverse_kinematics import InverseKinematics
        from pydrake.solvers import SnoptSolver

        plant = scene.plant
        world = plant.world_frame()
        n = plant.num_positions()
        self.ik = InverseKinematics(plant, with_joint_limits=True)
        self.qvar = self.ik.q()
        zero = np.zeros(3)
        self.c_tip = self.ik.AddPositionConstraint(scene.pen_tip_frame, zero, world, zero, zero)
        self.c_top = self.ik.AddPositionConstraint(scene.pen_body.body_frame(), zero, world, zero, zero)
        self.cost = self.ik.prog().AddQuadraticErrorCost(cost_weight * np.eye(n), np.zeros(n), self.qvar)
        self.snopt = SnoptSolver()


class JointPathSolver:
    """Solves pen plans into joint paths for one robot (build once, solve many).

    Parameters
    ----------
    spec : RobotSpec
    settings : IKSettings, optional
    """

    def __init__(self, spec: RobotSpec, settings: IKSettings | None = None):
        self.spec = spec
        self.settings = settings or IKSettings()
        self.scene: Scene = build_scene(spec, with_table=False, with_contact=False)
        plant = self.scene.plant
        self.plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._world = plant.world_frame()
        self._tip = self.scene.pen_tip_frame
        self._L = spec.pen.length_m
        # The tip and the pen's top (the flange) expressed in the tip frame (z along the pen).
        self._p_T = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, -self._L]])
        self._lo = spec.q_lower.copy()
        self._hi = spec.q_upper.copy()
        self._n = plant.num_positions()
        self._lam2 = self.settings.damping**2 * np.eye(6)
        self._fallback: _Fallback | None = None  # built by the first waypoint that needs it

    # ----------------------------------------------------------------------------------------
    # Forward kinematics
    # ----------------------------------------------------------------------------------------

    def _fk2(self, q: np.ndarray) -> np.ndarray:
        """Tip and top positions (6,) for joints q (n,)."""
        self.plant.SetPositions(self._ctx, q)
        return self.plant.CalcPointsPositions(self._ctx, self._tip, self._p_T, self._world).T.reshape(6)

    def tip_positions(self, q: np.ndarray) -> np.ndarray:
        """Pen-tip positions (N, 3) (m, world) of joint positions ``q`` (N, n) by Drake FK."""
        q = np.atleast_2d(np.asarray(q, float))
        out = np.empty((len(q), 3))
        for i, qi in enumerate(q):
            self.plant.SetPositions(self._ctx, qi)
            out[i] = self.plant.CalcPointsPositions(self._ctx, self._tip, np.zeros((3, 1)), self._world)[:, 0]
        return out

    def tip_gain(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """|J_tip(q_i) dq_i| (N,) for joint positions ``q`` (N, n) and joint rates ``dq`` (N, n).

        With ``dq = dq/ds`` it is the tip speed per unit path speed; with ``dq = qd`` the tip
        speed (m/s). Drake's translational Jacobian of the pen tip.
        """
        q = np.atleast_2d(np.asarray(q, float))
        dq = np.atleast_2d(np.asarray(dq, float))
        out = np.empty(len(q))
        zero = np.zeros(3)
        for i in range(len(q)):
            self.plant.SetPositions(self._ctx, q[i])
            J = self.plant.CalcJacobianTranslationalVelocity(
                self._ctx, JacobianWrtVariable.kQDot, self._tip, zero, self._world, self._world
            )
            out[i] = np.linalg.norm(J @ dq[i])
        return out

    def pen_axes(self, q: np.ndarray) -> np.ndarray:
        """Unit vectors (N, 3) from the pen tip toward the flange, for joints ``q`` (N, n)."""
        q = np.atleast_2d(np.asarray(q, float))
        out = np.empty((len(q), 3))
        for i, qi in enumerate(q):
            p = self._fk2(qi)
            d = p[3:] - p[:3]
            out[i] = d / np.linalg.norm(d)
        return out

    # ----------------------------------------------------------------------------------------
    # One waypoint
    # ----------------------------------------------------------------------------------------

    def _targets(self, p: np.ndarray, normal: np.ndarray) -> np.ndarray:
        return np.concatenate([p, p + self._L * normal])

    def _newton(self, q: np.ndarray, target: np.ndarray, max_iter: int) -> tuple[np.ndarray, np.ndarray, bool]:
        """Damped Newton steps toward ``target`` (6,); returns (q, residual (6,), converged)."""
        tol = self.settings.tol_m
        lam2 = self._lam2
        plant, ctx, tip, p_T, world = self.plant, self._ctx, self._tip, self._p_T, self._world
        for _ in range(max_iter + 1):
            e = target - self._fk2(q)  # sets q in the context
            if _max_reduce(np.abs(e)) < tol:  # every |e_i| < tol (False for nan, like e.min(), e.max())
                return q, e, True
            if _ == max_iter:
                break
            J = plant.CalcJacobianTranslationalVelocity(ctx, JacobianWrtVariable.kQDot, tip, p_T, world, world)
            q = np.minimum(np.maximum(q + J.T @ solve1(J @ J.T + lam2, e, signature="dd->d"), self._lo), self._hi)
        return q, e, False

    def _snopt_solve(self, target: np.ndarray, q_ref: np.ndarray) -> tuple[np.ndarray, bool]:
        if self._fallback is None:
            self._fallback = _Fallback(self.scene, self.settings.cost_weight)
        fb = self._fallback
        tol = self.settings.snopt_tol_m
        fb.c_tip.evaluator().set_bounds(target[:3] - tol, target[:3] + tol)
        fb.c_top.evaluator().set_bounds(target[3:] - tol, target[3:] + tol)
        w = self.settings.cost_weight
        fb.cost.evaluator().UpdateCoefficients(2 * w * np.eye(self._n), -2 * w * q_ref, w * float(q_ref @ q_ref))
        result = fb.snopt.Solve(fb.ik.prog(), q_ref, None)
        return result.GetSolution(fb.qvar), bool(result.is_success())

    def solve_point(self, p: np.ndarray, q_seed: np.ndarray, normal=(0.0, 0.0, 1.0)) -> tuple[np.ndarray, float, bool]:
        """Joints for one tip position ``p`` (3,) near ``q_seed`` (n,).

        Returns (q (n,), tip error by Drake FK (m), used the SNOPT fallback).
        Raises :class:`UnreachableError` if not within ``max_error_m``.
        """
        n = np.asarray(normal, float)
        q, e, fb = self._solve_one(
            np.asarray(p, float), np.asarray(q_seed, float), np.asarray(q_seed, float), n / np.linalg.norm(n), 0
        )
        return q, float(np.linalg.norm(e[:3])), fb

    def _solve_one(
        self,
        p: np.ndarray,
        guess: np.ndarray,
        q_prev: np.ndarray,
        normal: np.ndarray,
        index: int,
        max_step: float | None = None,
        target: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, bool]:
        """Joints for one waypoint; returns (q, residual (6,) of tip and top by Drake FK, fallback used).
        ``target``: the tip and top targets (6,) of ``p`` if already at hand (:meth:`_targets`)."""
        s = self.settings
        max_step = s.max_step_rad if max_step is None else max_step
        target = self._targets(p, normal) if target is None else target
        if s.method == "tracker":
            q, e, ok = self._newton(guess, target, s.max_iter)
            if ok and _max_reduce(np.abs(q - q_prev)) <= max_step:
                return q, e, False
        q_sn, success = self._snopt_solve(target, q_prev)
        q, e, ok = self._newton(np.clip(q_sn, self._lo, self._hi), target, s.max_iter)
        err = float(np.linalg.norm(e[:3]))
        top_err = float(np.linalg.norm(e[3:]))
        if not (err <= s.max_error_m and top_err <= s.max_error_m):
            raise UnreachableError(
                f"waypoint {index} at ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m is out of reach of {self.spec.name} "
                f"with the pen perpendicular to the paper (closest: {err * 1000:.2f} mm off)",
                index=index,
                position=(float(p[0]), float(p[1]), float(p[2])),
            )
        step = float(np.abs(q - q_prev).max())
        if step > max_step:
            raise UnreachableError(
                f"waypoint {index} at ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m needs a joint jump of {step:.2f} rad "
                f"from the previous waypoint ({self.spec.name} passes a singularity or a joint limit)",
                index=index,
                position=(float(p[0]), float(p[1]), float(p[2])),
            )
        return q, e, True

    # ----------------------------------------------------------------------------------------
    # A whole plan
    # ----------------------------------------------------------------------------------------

    def solve(self, plan: PenPlan, *, q_start: np.ndarray | None = None) -> JointPath:
        """Joint positions for every waypoint of ``plan``.

        Parameters
        ----------
        plan : PenPlan
        q_start : np.ndarray, optional
            (n,) joints to start from (seed and reference of the first waypoint); default the
            robot's home pose.

        Raises
        ------
        UnreachableError
            A waypoint cannot be reached (its index and position are in the error).
        InvalidPathError
            ``q_start`` has the wrong shape or is outside the joint limits.
        """
        q0 = self.spec.q_home if q_start is None else np.asarray(q_start, float)
        if q0.shape != (self._n,) or not np.all(np.isfinite(q0)):
            raise InvalidPathError(f"q_start must be {self._n} finite joint angles, got shape {q0.shape}")
        if np.any(q0 < self._lo - 1e-9) or np.any(q0 > self._hi + 1e-9):
            raise InvalidPathError("q_start is outside the joint limits")
        normal = np.asarray(plan.normal, float)
        K = plan.n_waypoints
        Q = np.empty((K, self._n))
        resid = np.empty((K, 6))
        n_fb = 0
        q_prev = q0.copy()
        q_prev2 = q0.copy()
        breaks = set(int(b) for b in plan.breaks)
        s = self.settings
        prev_points = np.vstack([self.tip_positions(q0), plan.points[:-1]])
        max_steps = (s.max_step_rad + s.step_rad_per_m * np.linalg.norm(plan.points - prev_points, axis=1)).tolist()
        lo, hi = self._lo, self._hi
        targets = np.concatenate([plan.points, plan.points + self._L * normal], axis=1)  # rows: _targets
        for k in range(K):
            # Linear extrapolation along a piece; restart from the last solution at breaks.
            guess = q_prev + (q_prev - q_prev2) if (k >= 2 and (k - 1) not in breaks) else q_prev
            guess = np.minimum(np.maximum(guess, lo), hi)
            q, e, fb = self._solve_one(plan.points[k], guess, q_prev, normal, k, max_steps[k], targets[k])
            Q[k] = q
            resid[k] = e
            n_fb += fb
            q_prev2, q_prev = q_prev, q
        # Reached positions by Drake FK (target minus residual): tip error and pen-axis angle.
        tip = targets[:, :3] - resid[:, :3]
        top = targets[:, 3:] - resid[:, 3:]
        axis = (top - tip) / np.linalg.norm(top - tip, axis=1, keepdims=True)
        err = np.linalg.norm(resid[:, :3], axis=1)
        axis_err = np.arctan2(np.linalg.norm(np.cross(axis, normal), axis=1), axis @ normal)
        return JointPath(
            q=Q,
            points=plan.points.copy(),
            pen_down=plan.pen_down.copy(),
            breaks=plan.breaks.copy(),
            normal=normal.copy(),
            tip_error_m=err,
            axis_error_rad=axis_err,
            n_fallback=n_fb,
            joint_names=tuple(self.spec.joint_names),
        )
