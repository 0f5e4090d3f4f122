"""From pixel strokes to a verified, time-optimal joint trajectory in one call.

:class:`Planner` holds the one-off setup of a robot (plant, IK programs); :meth:`Planner.plan`
places the strokes on the paper, solves the joint path, retimes it and checks it densely.
:func:`plan_strokes` is the one-call convenience (it builds a planner each time).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TypedDict, Unpack

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from planners.errors import InvalidPathError
from planners.ik import IKSettings, JointPath, JointPathSolver
from planners.pen_plan import PenPlan, PlacementSettings, digit_scale, place_strokes
from planners.retime import RetimeSettings, retime
from planners.trajectory import JointTrajectory, LimitCheck, check_limits, sample_times
from robots.registry import RobotSpec

__all__ = ["PlannerSettings", "Placement", "Plan", "Planner", "plan_strokes"]


@dataclass(frozen=True)
class PlannerSettings:
    """Settings of every stage (defaults: the robot's own settings where it has them).

    Attributes
    ----------
    placement, ik, retime : the stages' settings
    lift_m : float, optional
        Pen-up height (default: the robot's ``lift_m``).
    tip_speed_limit : float, optional
        Pen-tip speed limit (m/s); none by default.
    check_rate_hz : float
        Rate of the final dense limit check.
    saturation_threshold : float
        A limit counts as saturated from this fraction of it.
    """

    placement: PlacementSettings = field(default_factory=PlacementSettings)
    ik: IKSettings = field(default_factory=IKSettings)
    retime: RetimeSettings = field(default_factory=RetimeSettings)
    lift_m: float | None = None
    tip_speed_limit: float | None = None
    check_rate_hz: float = 1000.0
    saturation_threshold: float = 0.95


class Placement(TypedDict, total=False):
    """Where and how large strokes go on the paper (keywords of :meth:`Planner.place`).

    ``m_per_px`` (m per pixel) if given, else the scale that makes the ink ``height_m`` (m)
    tall (default: the robot's digit height) in an ``image_size_px`` frame (default 40);
    ``centre_px`` (x, y) is placed at the centre of the writing area (default: the strokes'
    bounding-box centre).
    """

    height_m: float | None
    m_per_px: float | None
    centre_px: tuple[float, float] | None
    image_size_px: float


@dataclass(frozen=True, eq=False)
class Plan:
    """A planned writing motion.

    Attributes
    ----------
    robot : str
    pen_plan : PenPlan
    joint_path : JointPath
    trajectory : JointTrajectory
    limits : LimitCheck
        The dense (``check_rate_hz``) check of ``trajectory``.
    timings : dict[str, float]
        Wall time (s) of the stages: ``place`` (strokes to waypoints), ``ik`` (placement
        included) and ``retime`` (TOPP-RA, the jerk limit and the dense check).
    tip_speed_limit : float or None
    """

    robot: str
    pen_plan: PenPlan
    joint_path: JointPath
    trajectory: JointTrajectory
    limits: LimitCheck
    timings: dict[str, float]
    tip_speed_limit: float | None = None

    def trajectory_report(self, rate_hz: float = 100.0) -> dict:
        """The ``trajectory`` entry of ``report.json`` (``samples``: rows of joints.csv at ``rate_hz``;
        ``jerk_limited``, ``max_jerk_ratio`` (see :class:`LimitCheck`), ``jerk_free_duration_s``)."""
        return {
            "duration_s": self.trajectory.duration,
            "samples": int(len(sample_times(self.trajectory.duration, rate_hz))),
            "max_velocity_ratio": self.limits.max_velocity_ratio,
            "max_acceleration_ratio": self.limits.max_acceleration_ratio,
            "saturated_fraction": self.limits.saturated_fraction,
            "saturation_threshold": self.limits.threshold,
            "check_rate_hz": self.limits.rate_hz,
            "pieces": len(self.trajectory.pieces),
            "max_tip_speed_ratio": self.limits.max_tip_speed_ratio,
            "jerk_limited": self.trajectory.jerk_limited,
            "max_jerk_ratio": self.limits.max_jerk_ratio,
            "jerk_free_duration_s": self.jerk_free_duration,
        }

    @property
    def jerk_free_duration(self) -> float:
        """Duration (s) of TOPP-RA's jerk-free plan of the same path (this plan's own duration
        when it is jerk-free)."""
        free = self.trajectory.jerk_free_duration
        return self.trajectory.duration if free is None else free

    def planning_report(self) -> dict:
        """Details of the plan for ``report.json`` (a ``planning`` entry)."""
        jp = self.joint_path
        return {
            "waypoints": int(self.pen_plan.n_waypoints),
            "strokes": int(self.pen_plan.n_strokes),
            "breaks": int(len(self.pen_plan.breaks)),
            "mm_per_px": self.pen_plan.m_per_px * 1000.0,
            "ik_max_error_mm": jp.max_error_m * 1000.0,
            "ik_mean_error_mm": jp.mean_error_m * 1000.0,
            "pen_axis_max_error_deg": math.degrees(jp.max_axis_error_rad),
            "ik_fallbacks": int(jp.n_fallback),
            "max_joint_step_rad": jp.max_joint_step_rad,
            "tip_speed_limit_m_s": self.tip_speed_limit,
        }


class Planner:
    """The reusable planner of one robot (the one-off setup happens here, once).

    Parameters
    ----------
    spec : RobotSpec
    settings : PlannerSettings, optional
    """

    def __init__(self, spec: RobotSpec, settings: PlannerSettings | None = None):
        self.spec = spec
        self.settings = settings or PlannerSettings()
        self.solver = JointPathSolver(spec, self.settings.ik)
        plant = self.solver.plant
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._tip = self.solver.scene.pen_tip_frame
        self._world = plant.world_frame()

    # ----------------------------------------------------------------------------------------

    def place(self, strokes_px: Sequence[np.ndarray], **placement: Unpack[Placement]) -> PenPlan:
        """Strokes (pixels, one frame) to a pen plan starting at the home pose's tip.

        The scale is ``m_per_px`` if given, else the one that makes the ink ``height_m``
        (default: the robot's digit height) tall.
        """
        spec = self.spec
        m_per_px = placement.get("m_per_px")
        if m_per_px is None:
            height_m = placement.get("height_m")
            h = spec.digit_height_m if height_m is None else height_m
            m_per_px = digit_scale(strokes_px, h, placement.get("image_size_px", 40.0))
        lift = spec.lift_m if self.settings.lift_m is None else self.settings.lift_m
        return place_strokes(
            strokes_px,
            area=spec.writing_area,
            m_per_px=m_per_px,
            centre_px=placement.get("centre_px"),
            start=spec.home_tip,
            lift_m=lift,
            settings=self.settings.placement,
        )

    def plan(
        self,
        strokes_px: Sequence[np.ndarray],
        *,
        tip_speed_limit: float | None = None,
        jerk_limit: bool | None = None,
        **placement: Unpack[Placement],
    ) -> Plan:
        """Plan writing ``strokes_px`` (a list of (M_i, 2) pixel arrays in one frame; ``placement``
        as in :meth:`place`).

        Raises
        ------
        InvalidPathError, OutsideAreaError
            Bad strokes, scale, or writing that does not fit the paper (exit code 2).
        UnreachableError, LimitsError
            A waypoint out of reach, or limits that cannot be met (exit code 3).
        """
        t0 = time.perf_counter()
        pen_plan = self.place(strokes_px, **placement)
        t_place = time.perf_counter() - t0
        return self.plan_pen_plan(pen_plan, tip_speed_limit=tip_speed_limit, jerk_limit=jerk_limit, _t_place=t_place)

    def plan_pen_plan(
        self,
        pen_plan: PenPlan,
        *,
        q_start: np.ndarray | None = None,
        tip_speed_limit: float | None = None,
        jerk_limit: bool | None = None,
        _t_place: float = 0.0,
    ) -> Plan:
        """IK, retiming and the dense check of a ready pen plan (``jerk_limit``: override the
        settings' ``retime.jerk_limit``; False gives TOPP-RA's jerk-free plan)."""
        v_tip = self.settings.tip_speed_limit if tip_speed_limit is None else tip_speed_limit
        if v_tip is not None and not (math.isfinite(v_tip) and v_tip > 0):
            raise InvalidPathError(f"tip speed limit must be a positive number of m/s, got {v_tip!r}")
        t0 = time.perf_counter()
        joint_path = self.solver.solve(pen_plan, q_start=q_start)
        t1 = time.perf_counter()
        rs = self.settings.retime
        if jerk_limit is not None and jerk_limit != rs.jerk_limit:
            rs = dataclasses.replace(rs, jerk_limit=jerk_limit)
        traj = retime(
            joint_path,
            self.spec,
            tip_speed_limit=v_tip,
            tip_gain=self.solver.tip_gain if v_tip is not None else None,
            settings=rs,
        )
        rate = self.settings.check_rate_hz
        tip_speed = None
        if v_tip is not None:
            q, qd, _ = traj.sample(sample_times(traj.duration, rate))
            tip_speed = self.solver.tip_gain(q, qd)
        limits = check_limits(
            traj,
            self.spec,
            rate_hz=rate,
            threshold=self.settings.saturation_threshold,
            tip_speed=tip_speed,
            tip_speed_limit=v_tip,
        )
        t2 = time.perf_counter()
        timings = {"place": _t_place, "ik": _t_place + (t1 - t0), "retime": t2 - t1}
        return Plan(self.spec.name, pen_plan, joint_path, traj, limits, timings, v_tip)

    # ----------------------------------------------------------------------------------------
    # Forward kinematics of trajectories (Drake)
    # ----------------------------------------------------------------------------------------

    def tip_positions(self, q: np.ndarray) -> np.ndarray:
        """Pen-tip positions (N, 3) (m, world) of joint positions ``q`` (N, n)."""
        return self.solver.tip_positions(q)

    def tip_velocities(self, traj, t: np.ndarray) -> np.ndarray:
        """Pen-tip velocities (N, 3) (m/s) of ``traj`` at times ``t`` (N,) (Jacobian times qd)."""
        q, qd, _ = traj.sample(t)
        out = np.empty((len(q), 3))
        for i in range(len(q)):
            self._plant.SetPositions(self._ctx, q[i])
            J = self._plant.CalcJacobianTranslationalVelocity(
                self._ctx, JacobianWrtVariable.kQDot, self._tip, np.zeros(3), self._world, self._world
            )
            out[i] = J @ qd[i]
        return out

    def tip_path(self, traj, rate_hz: float = 100.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The planned pen-tip path for ``path.csv``: times (N,), positions (N, 3), pen flags (N,)."""
        t = sample_times(traj.duration, rate_hz)
        return t, self.tip_positions(traj.sample(t)[0]), np.asarray(traj.pen_down(t), bool)


def plan_strokes(
    spec: RobotSpec,
    strokes_px: Sequence[np.ndarray],
    *,
    height_m: float | None = None,
    m_per_px: float | None = None,
    tip_speed_limit: float | None = None,
    settings: PlannerSettings | None = None,
) -> Plan:
    """One-call planning: builds a :class:`Planner` for ``spec`` and plans ``strokes_px``.

    The setup time is reported as ``timings["setup"]``; use a :class:`Planner` to plan many.
    """
    t0 = time.perf_counter()
    planner = Planner(spec, settings)
    setup = time.perf_counter() - t0
    plan = planner.plan(strokes_px, height_m=height_m, m_per_px=m_per_px, tip_speed_limit=tip_speed_limit)
    plan.timings["setup"] = setup
    return plan
