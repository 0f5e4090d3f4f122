"""Simulated writing: the arm tracks a joint trajectory and the pen touches the paper.

The Drake diagram (built once per robot and settings by :class:`Simulator`, reused by every run)::

    TrajectorySource(s) ──▶ controller ──tau_cmd──▶ Saturation ──▶ MultibodyPlant (discrete, 1 ms)
       (the commands)        (robots.control)        (effort      arm + pen + table + paper,
                    ┌──────────▶ (its model)          limits)      point contact tip/paper
                    │        (the monitor) CoulombFriction ◀─ state ─┤ (applied generalized force)
                    └──────────────────────────────── state ◀──────┘

* Plant: discrete :class:`~pydrake.multibody.plant.MultibodyPlant` from
  :func:`robots.scene.build_scene` (arm welded on the table, pen on the flange, paper on the
  table; the only unfiltered collision pair is the pen-tip sphere against the paper; compliant
  point contact, Coulomb friction). One joint actuator per arm joint carrying the drive's
  reflected rotor inertia, joint damping for the viscous friction, the drives' smooth Coulomb
  friction from :class:`robots.control.CoulombFriction`'s law (computed by the simulator's
  per-step monitor at the arm's velocities and fixed on the plant's input before each step),
  the torques saturated at the drives' limits (:mod:`robots.control_params` for every figure and
  its source). Only the tip and the paper have geometry (``contact_geometry_only``).
* Controller (:func:`robots.control.add_controller`), ``SimSettings.controller``:
  ``"real"`` (default) is the arm's real interface on a nominal model (the same links and
  rotor inertia, no friction, a massless pen): the Panda's libfranka joint impedance at 1 kHz,
  the iiwa's FRI positions every 5 ms into ``InverseDynamicsController`` (kp 100), the UR5e's
  servoj positions at 500 Hz into a model-based PD. ``"ideal"`` is
  :class:`~pydrake.systems.controllers.InverseDynamicsController` on the plant's exact model with
  reference acceleration,
  ``tau = M(q) (qdd_cmd + kp (q_cmd - q) + kd (qd_cmd - qd)) + C(q, qd) qd - tau_g(q)``, so each
  joint's error obeys ``e'' + kd e' + kp e = (contact and Coulomb friction disturbance)``. See
  :class:`SimSettings` for its gains.
* Torques: the controller's commanded torque is logged every step; a run in which it exceeds a
  drive's limit at more than ``max_saturated_fraction`` of the samples raises SimulationError.
* Pen holder, pen lift and pen-down depth. The plant's nib sits on a spring-loaded holder
  (:class:`robots.scene.PenHolder`, 300 N/m, 0.3 N preload, a prismatic joint the controllers'
  models do not know) with a pen-lift solenoid (:mod:`robots.pen_lift`, 2.5 N), as a pen
  plotter lifts its pen: while the plan has the pen up the solenoid holds the nib 7 mm
  retracted; the arm is commanded ``pen_down_depth_m`` (3 mm) *into* the paper before each
  stroke, ``q_cmd = q_plan + o(t) * u(q_plan)`` (:func:`robots.pen_lift.press_offset`, a quintic
  over ``lift_press_ramp_s``), where ``u = J^+ (-n, -n)`` moves both the tip and the pen's top
  (the flange) along ``-n`` (``J``: stacked 6 x n translational Jacobian of the two points,
  Drake's ``CalcJacobianTranslationalVelocity``; ``n``: paper normal), so the pen stays
  perpendicular; then the solenoid lets the nib go, timed (:func:`robots.pen_lift.lift_timing`)
  so that the contact force passes the ink threshold at the planned pen-down sample, and pulls
  it back so that the force falls below it after the planned pen-up sample; the arm returns
  after the nib is retracted. So the touch and the release ride on the 8 g nib's milliseconds,
  not on the arm's lag along the normal (1-2 mm on the iiwa), and a millimetre of normal error
  changes the writing force by 0.3 N instead of lifting the pen. Contact, not a flag, decides
  where ink lands. (Without the pen lift, ``lift_force_n = 0``, the older hover/swoop press:
  :func:`robots.control_commands.swoop_offset`.) The offset is applied in joint space on the
  1 ms grid; ``joints.csv`` / ``path.csv`` keep the on-paper plan. Joint tracking errors are
  measured against the commanded (pressed) trajectory, tip errors against the planned on-paper
  path, in the plane of the paper.
* References: the 1 kHz controllers are given the commanded positions and their finite
  differences at the control rate (:func:`discrete_references`), which the discrete plant
  follows exactly in free motion under the ideal controller; the streaming interfaces get the
  positions held over their command period (:func:`robots.control.staircase`).
* Ink: the tip's track (Drake forward kinematics of the simulated joints) while the normal
  contact force (from the plant's contact results, copied by the monitor at every step with a
  contact and read after the run) exceeds ``ink_force_n``.

Everything is deterministic: the physics never reads the wall clock, and the same trajectory
and settings give bit-identical results.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from pydrake.systems.analysis import Simulator as DrakeSimulator
from pydrake.systems.framework import EventStatus

from robots.control import held
from robots.control_commands import discrete_references, press_profile, press_timing
from robots.control_params import DriveSpec, InterfaceSpec, drive_for, interface_for
from robots.errors import SimulationError
from robots.measure import (
    DTW_SPACING_M,
    TrackingReport,
    dtw_mean_distance,
    measure,
    paper_coordinates,
    resample_polyline,
    runs,
)
from robots.pen_lift import retracted_compression
from robots.pen_press import PenPress
from robots.registry import RobotSpec
from robots.sim_diagram import build_writing_diagram, load_commands
from robots.sim_result import PER_SAMPLE, SimResult
from robots.sim_settings import SimSettings

__all__ = [
    "SimSettings",
    "SimResult",
    "PER_SAMPLE",
    "TrackingReport",
    "Simulator",
    "simulate",
    "measure",
    "paper_coordinates",
    "resample_polyline",
    "dtw_mean_distance",
    "runs",
    "discrete_references",
    "press_profile",
    "press_timing",
    "get_simulator",
    "DTW_SPACING_M",
]


class TrajectoryLike(Protocol):
    """What :func:`simulate` needs from a trajectory (``planners.trajectory.JointTrajectory``)."""

    duration: float
    joint_names: Sequence[str]

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def pen_down(self, t: np.ndarray) -> np.ndarray: ...


_CHECK_EVERY = 20  # steps between divergence checks during a run (all samples are checked after it)
_SUCCEEDED, _DID_NOTHING = EventStatus.Succeeded(), EventStatus.DidNothing()  # the monitor's answers, made once


@dataclass(slots=True)
class _RunLog:
    """What the monitor keeps of one run: the next sample index, the last one, the commands
    (S, n) rad, a copy of the plant's contact results at every sample with a contact (sample
    index, ``ContactResults``; read after the run, :meth:`Simulator._normal_forces`) and why
    the run stopped early ('' when it did not)."""

    last: int
    q_cmd: np.ndarray
    next: int = 0
    contacts: list = field(default_factory=list)
    failure: str = ""


@dataclass(frozen=True)
class _Samples:
    """A trajectory sampled on the run's 1 ms grid (S samples; rad, rad/s, rad/s^2, s)."""

    names: tuple[str, ...]
    duration: float
    times: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    pen: np.ndarray


class Simulator:
    """The writing simulation of one robot: the diagram is built once, runs reuse it.

    Parameters
    ----------
    spec : RobotSpec
    settings : SimSettings, optional
    reference : bool
        Build the diagram as before it was made faster (see
        :func:`robots.sim_diagram.build_writing_diagram`): the same results bit for bit, slower.
        A test oracle, kept for tests/robots/test_simulate.py and ``bench/simulate.py --compare``
        only; the pipeline never builds it.

    Attributes
    ----------
    setup_time_s : float
        Wall time spent building the diagram (one-off).
    """

    def __init__(self, spec: RobotSpec, settings: SimSettings | None = None, *, reference: bool = False):
        t_start = time.perf_counter()
        self.spec = spec
        self.settings = settings = settings or SimSettings()
        n = spec.dof
        self._n = n
        self.drive: DriveSpec = drive_for(spec.name)
        self.interface: InterfaceSpec = interface_for(spec.name)
        if len(self.drive.effort_limit) != n:
            raise ValueError(f"{spec.name}: the drive figures have {len(self.drive.effort_limit)} joints, not {n}")
        built = build_writing_diagram(spec, settings, self.drive, self.interface, reference=reference)
        self.scene, self._ctrl_scene, self._path = built.scene, built.ctrl_scene, built.path
        self._logger, self._tau_logger = built.state_logger, built.tau_logger
        self._lift_source = built.lift_source
        self._effort = np.asarray(self.drive.effort_limit, float)
        self._diagram = built.diagram
        self._simulator = DrakeSimulator(self._diagram)
        self._root = self._simulator.get_mutable_context()
        self._pctx = self.scene.plant.GetMyMutableContextFromRoot(self._root)
        self._cctx = self._ctrl_scene.plant.CreateDefaultContext()
        self._press = PenPress(spec, settings, self._ctrl_scene, self._cctx)
        self._contact_port = self.scene.plant.get_contact_results_output_port()
        # Live contact results at step k are the step k -> k + 1's (logged as sample k + 1's
        # force); sampled ones the step k - 1 -> k's (none at k = 0).
        self._ahead = 0 if self.scene.plant.has_sampled_output_ports() else 1
        self._friction = built.friction
        if self._friction is not None:  # fixed by the monitor before every step
            plant = self.scene.plant
            self._friction_port = plant.get_applied_generalized_force_input_port()
            self._friction_in = self._friction_port.FixValue(self._pctx, np.zeros(plant.num_velocities()))
            # Views of the fixed value and of the arm's velocities in the plant's state (Drake
            # keeps both in place): the monitor reads and writes them without copies.
            self._touch_friction = self._friction_in.GetMutableData  # marks the value as changed
            self._friction_out = self._touch_friction().get_mutable_value().get_mutable_value()
            nq, nv = plant.num_positions(), plant.num_velocities()
            arm_v = nq + plant.GetVelocitiesFromArray(self.scene.arm, np.arange(nv, dtype=float)).astype(int)
            if not np.array_equal(arm_v, arm_v[0] + np.arange(n)):
                raise ValueError(f"{spec.name}: the arm's velocities are not consecutive in the plant's state")
            self._arm_velocities = self._pctx.get_discrete_state(0).get_value()[arm_v[0] : arm_v[0] + n]
        self._rate = 1.0 / settings.time_step_s
        # Without continuous state every simulator step is one of the plant's (all the diagram's
        # events recur every time step); the reference diagram's integrator may step in between.
        self._on_grid = self._root.num_continuous_states() == 0
        self._simulator.set_monitor(self._monitor)
        self._log: _RunLog | None = None
        self.setup_time_s = time.perf_counter() - t_start

    def tip_positions(self, q: np.ndarray) -> np.ndarray:
        """Pen-tip positions (S, 3) (m, world) of joint positions ``q`` (S, n) by Drake FK
        (:meth:`robots.pen_press.PenPress.tip_positions`)."""
        return self._press.tip_positions(q)

    def commands(self, q: np.ndarray, pen: np.ndarray, times: np.ndarray) -> np.ndarray:
        """The commanded positions (S, n) rad: the plan ``q`` (S, n) pressed into the paper where
        ``pen`` (S,) is down, at ``times`` (S,) s (:meth:`robots.pen_press.PenPress.commands`)."""
        return self._press.commands(q, pen, times)

    def _check_saturation(self, tau_cmd: np.ndarray) -> None:
        """SimulationError when the commanded torques exceed the drives' limits too often."""
        if not len(tau_cmd):
            return
        over = np.abs(tau_cmd) > self._effort
        frac = float(np.mean(np.any(over, axis=1)))
        if frac > self.settings.max_saturated_fraction:
            j = int(np.argmax(np.max(np.abs(tau_cmd) / self._effort, axis=0)))
            raise SimulationError(
                f"the {self.spec.name}'s drives saturate during {100 * frac:.1f} % of the run (more than "
                f"{100 * self.settings.max_saturated_fraction:g} %; {self.spec.joint_names[j]} needs up to "
                f"{np.max(np.abs(tau_cmd[:, j])):.3g} N m of {self._effort[j]:g}): the plan cannot be carried out"
            )

    def describe(self) -> dict:
        """The report's ``simulation.controller`` and ``simulation.plant`` entries."""
        s = self.settings
        if s.controller == "ideal":
            ctrl = {
                "name": "ideal: exact inverse dynamics (the plant's own model)",
                "kind": "ideal",
                "rate_hz": 1.0 / s.time_step_s,
                "kp_per_s2": s.kp,
                "kd_per_s": s.kd,
                "model": "exact (rotor inertia, viscous friction and pen included)",
            }
            left_out = "Coulomb friction"
        else:
            ctrl = self.interface.to_dict()
            left_out = (
                ("" if s.model_rotor_inertia else "rotor inertia, ")
                + "viscous friction, "
                + ("" if self.interface.compensates_friction else "Coulomb friction, ")
                + "the pen's mass"
                + ("" if s.holder is None else ", the spring-loaded pen holder")
                + (" and its pen lift" if s.holder is not None and s.holder.has_lift else "")
            )
        return {
            "controller": {"controller": s.controller, **ctrl},
            "plant": {
                "time_step_s": s.time_step_s,
                "pen_mass_kg": self.spec.pen.mass_kg,
                "pen_holder": None if s.holder is None else s.holder.to_dict(),
                "controller_model_leaves_out": left_out,
                **self.drive.to_dict(),
            },
        }

    def _monitor(self, root):
        """Per step: the drives' Coulomb friction at the arm's velocities, fixed on the plant's
        input for the next step (unless a system of the diagram computes it); a copy of the
        contact results where there is a contact (their forces are read after the run); every
        ``_CHECK_EVERY`` steps: divergence checks. (Called about a thousand times per simulated
        second: kept to the fewest Python-to-Drake calls, 3 on a step without contact.)"""
        if self._friction is not None:
            self._touch_friction()
            self._friction.torque(self._arm_velocities, self._friction_out)
        log = self._log
        if log is None:
            return _DID_NOTHING
        k = log.next  # on the grid every simulator step is a plant step: the sample index counts them
        if not self._on_grid:
            t = root.get_time()
            k = int(round(t * self._rate))
            if k != log.next or abs(t - k * self.settings.time_step_s) > 1e-9:
                return _DID_NOTHING  # the integrator's extra steps between updates
        if k > log.last:
            raise SimulationError(f"the simulation of {self.spec.name} took more steps than samples (internal error)")
        log.next = k + 1
        j = k + self._ahead  # the sample whose contact force the plant's port gives now
        if j <= log.last:
            contact = self._contact_port.Eval(self._pctx)
            if contact.num_point_pair_contacts():
                log.contacts.append((j, contact.__copy__()))  # (Drake overwrites its own next step)
        if k % _CHECK_EVERY == 0 or k == log.last:
            return self._checked(root, log, k)
        return _SUCCEEDED

    def _checked(self, root, log: _RunLog, k: int) -> EventStatus:
        """The monitor's check at sample ``k``: SimulationError when it lost its step or a view,
        termination when the state diverged, else success."""
        t = k * self.settings.time_step_s if self._on_grid else root.get_time()
        x = self.scene.plant.GetPositionsAndVelocities(self._pctx, self.scene.arm)
        if self._lost(root, x, t):
            raise SimulationError(f"the monitor of {self.spec.name} lost its step or state (internal error)")
        failure = self._check(x, log.q_cmd[k], t)
        if failure:
            log.failure = failure
            return EventStatus.ReachedTermination(self._diagram, failure)
        return _SUCCEEDED

    @staticmethod
    def _normal_forces(contacts: list, S: int) -> np.ndarray:
        """The normal contact force (S,) N of every sample: the sum over the point contacts of
        ``|f . n|`` in the monitor's copies of the contact results, 0 where it kept none."""
        force = np.zeros(S)
        for j, contact in contacts:
            f = 0.0
            for i in range(contact.num_point_pair_contacts()):
                info = contact.point_pair_contact_info(i)
                f += abs(float(info.contact_force() @ info.point_pair().nhat_BA_W))
            force[j] = f
        return force

    def _lost(self, root, x: np.ndarray, t: float) -> bool:
        """Whether the monitor lost its step (the context's time is not sample ``t``'s) or a view
        (the velocities it reads are not the plant's state ``x``'s, or the friction it writes is
        not what the plant's input holds): checked every ``_CHECK_EVERY`` steps."""
        if self._on_grid and abs(root.get_time() - t) > 1e-9:
            return True
        return self._friction is not None and not (
            np.array_equal(x[self._n :], self._arm_velocities)
            and np.array_equal(self._friction_port.Eval(self._pctx), self._friction_out)
        )

    def _check(self, x: np.ndarray, q_cmd: np.ndarray, t: float, force: float = 0.0) -> str:
        """Why the state ``x`` at time ``t`` (with the contact force ``force`` N, where it is
        known: after the run) means divergence ('' when it does not)."""
        n = self._n
        err = float(np.max(np.abs(x[:n] - q_cmd)))
        speed = float(np.max(np.abs(x[n:])))
        if not (math.isfinite(err) and math.isfinite(speed) and math.isfinite(force)):
            return f"the state became non-finite at t = {t:.3f} s"
        if err > self.settings.max_joint_error_rad:
            return f"the joint tracking error reached {err:.3g} rad at t = {t:.3f} s"
        if speed > self.settings.max_joint_speed_rad_s:
            return f"a joint speed reached {speed:.3g} rad/s at t = {t:.3f} s"
        return ""

    def run(
        self,
        trajectory: TrajectoryLike,
        *,
        planned_tip_path: np.ndarray | Callable[[np.ndarray], np.ndarray] | None = None,
        record: bool = False,
    ) -> SimResult:
        """Simulate the arm tracking ``trajectory`` from its first pose at rest.

        Parameters
        ----------
        trajectory : TrajectoryLike
            ``duration``, ``joint_names``, ``sample(t) -> (q, qd, qdd)``, ``pen_down(t)``.
        planned_tip_path : np.ndarray or callable, optional
            The planned pen-tip positions: a (S, 3) array at the run's sample times, or a
            function of times (S,) -> (S, 3). Default: Drake forward kinematics of the planned
            joints.
        record : bool
            Also keep joint velocities and controller torques at every step.

        Returns
        -------
        SimResult

        Raises
        ------
        SimulationError
            The trajectory does not fit this robot, or the run diverged (non-finite state,
            runaway tracking error or speed), or Drake failed to advance.
        """
        t_prep = time.perf_counter()
        plan = self._sample(trajectory)
        times = plan.times
        q_cmd = self._load(plan)
        prep = time.perf_counter() - t_prep
        wall, cpu, contacts = self._advance(times[-1])
        t_post = time.perf_counter()
        force = self._normal_forces(contacts, len(times))
        x, tau_cmd = self._logged(times, q_cmd, force)
        self._check_saturation(tau_cmd[times <= plan.duration + 1e-9])
        q = x[:, : self._n]
        tip = self.tip_positions(q)
        planned_tip = self._planned_tip(planned_tip_path, plan)
        contact = force > self.settings.ink_force_n
        strokes = runs(contact)
        ink = [tip[a:b].copy() for a, b in strokes]
        ink_t = [times[a:b].copy() for a, b in strokes]
        post = time.perf_counter() - t_post
        sim_time = float(times[-1])
        return SimResult(
            robot=self.spec.name,
            joint_names=plan.names,
            times=times,
            q=q,
            q_cmd=q_cmd,
            q_plan=plan.q,
            tip=tip,
            planned_tip=planned_tip,
            contact_force=force,
            in_contact=contact,
            pen_down=plan.pen,
            ink=ink,
            ink_times=ink_t,
            duration=plan.duration,
            wall_time_s=wall,
            real_time_rate=sim_time / wall if wall > 0 else float("inf"),
            cpu_time_s=cpu,
            post_time_s=prep + post,
            settings=self.settings,
            v=x[:, self._n :].copy() if record else None,
            tau=np.clip(tau_cmd, -self._effort, self._effort) if record else None,
            tau_cmd=tau_cmd,
            effort_limit=self._effort.copy(),
        )

    def _load(self, plan: _Samples) -> np.ndarray:
        """The commands (S, n) for ``plan``: loaded into the controller's sources (with the
        writing-force torques and the pen lift where they exist), the plant reset to the first
        command at rest."""
        times = plan.times
        q_cmd = self.commands(plan.q, plan.pen, times)
        tau_contact = None
        if self.settings.controller != "ideal" and self.interface.contact_feedforward:
            tau_contact = self._press.contact_torques(q_cmd, plan.pen)
        dt = self.settings.time_step_s
        v_ref = load_commands(
            self._path, self._ctrl_scene, self._cctx, times, q_cmd, plan.qd[0], plan.qdd[-1], dt, tau_contact
        )
        lift = self._press.lift_forces(plan.pen, times)
        if self._lift_source is not None and lift is not None:
            self._lift_source.UpdateTrajectory(held(times, lift[:, None], dt))
        self._reset(q_cmd, v_ref)
        return q_cmd

    def _sample(self, trajectory: TrajectoryLike) -> _Samples:
        """The trajectory on the run's grid (its duration plus ``settle_s``), checked."""
        s = self.settings
        names = tuple(trajectory.joint_names)
        if names != tuple(self.spec.joint_names):
            raise SimulationError(
                f"the trajectory's joints {list(names)} are not those of {self.spec.name} "
                f"({', '.join(self.spec.joint_names)})"
            )
        duration = float(trajectory.duration)
        if not (math.isfinite(duration) and duration >= 0.0):
            raise SimulationError(f"the trajectory's duration must be a finite number of seconds, got {duration!r}")
        dt = s.time_step_s
        S = int(math.ceil((duration + s.settle_s) / dt - 1e-9)) + 1
        times = np.arange(S) * dt
        q_plan, qd, qdd = (np.asarray(a, float) for a in trajectory.sample(times))
        pen = np.asarray(trajectory.pen_down(times), bool).reshape(S)
        if q_plan.shape != (S, self._n) or not (
            np.all(np.isfinite(q_plan)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))
        ):
            raise SimulationError(f"the trajectory must give finite ({S}, {self._n}) samples")
        return _Samples(names, duration, times, q_plan, qd, qdd, pen)

    def _reset(self, q_cmd: np.ndarray, v_ref: np.ndarray) -> None:
        """The diagram at t = 0: the arm at the first command, the holder at rest, empty logs."""
        S = len(q_cmd)
        root = self._root
        root.SetTime(0.0)
        self.scene.plant.SetPositionsAndVelocities(self._pctx, self.scene.arm, np.concatenate([q_cmd[0], v_ref[0]]))
        if root.num_continuous_states():  # a controller's integral action starts from zero
            root.SetContinuousState(np.zeros(root.num_continuous_states()))
        if self.scene.holder_instance is not None:  # the holder at rest: on its stop, or retracted by the lift
            x0 = (
                0.0
                if self._lift_source is None or self.scene.holder is None
                else retracted_compression(self.scene.holder)
            )
            self.scene.plant.SetPositionsAndVelocities(self._pctx, self.scene.holder_instance, np.array([x0, 0.0]))
        for logger in (self._logger, self._tau_logger):
            sink = logger.GetMutableLog(logger.GetMyMutableContextFromRoot(root))
            sink.Clear()
            sink.Reserve(S + 1)
        self._log = _RunLog(last=S - 1, q_cmd=q_cmd)

    def _advance(self, t_end: float) -> tuple[float, float, list]:
        """Run the physics to ``t_end`` (s); returns its wall and CPU time (s) and the monitor's
        copies of the contact results (:class:`_RunLog`)."""
        S = self._log.last + 1 if self._log is not None else 0
        wall0 = time.perf_counter()
        cpu0 = time.process_time()
        try:
            self._simulator.Initialize()
            self._simulator.AdvanceTo(t_end)
        except RuntimeError as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise SimulationError(f"the simulation of {self.spec.name} failed: {first}") from None
        finally:
            wall = time.perf_counter() - wall0
            cpu = time.process_time() - cpu0
            log, self._log = self._log, None
        assert log is not None
        if log.failure:
            raise SimulationError(f"the simulation of {self.spec.name} diverged: {log.failure}")
        if log.next != S:
            raise SimulationError(f"the simulation of {self.spec.name} stopped after {log.next} of {S} steps")
        return wall, cpu, log.contacts

    def _logged(self, times: np.ndarray, q_cmd: np.ndarray, force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The logged states (S, 2n) and commanded torques (S, n), every sample checked."""
        s, n, S = self.settings, self._n, len(times)
        root = self._root
        log_sink = self._logger.GetMutableLog(self._logger.GetMyMutableContextFromRoot(root))
        tau_sink = self._tau_logger.GetMutableLog(self._tau_logger.GetMyMutableContextFromRoot(root))
        x = log_sink.data().T.copy()
        if x.shape != (S, 2 * n) or np.any(np.abs(log_sink.sample_times() - times) > 1e-9):
            raise SimulationError(f"the simulation of {self.spec.name} logged {len(x)} of {S} samples")
        bad = [
            self._check(x[k], q_cmd[k], times[k], force[k])
            for k in np.flatnonzero(
                ~np.all(np.isfinite(x), axis=1)
                | ~np.isfinite(force)
                | (np.abs(x[:, :n] - q_cmd).max(axis=1) > s.max_joint_error_rad)
                | (np.abs(x[:, n:]).max(axis=1) > s.max_joint_speed_rad_s)
            )[:1]
        ]
        if bad:
            raise SimulationError(f"the simulation of {self.spec.name} diverged: {bad[0]}")
        tau_cmd = tau_sink.data().T.copy()
        if tau_cmd.shape != (S, n):
            raise SimulationError(f"the simulation of {self.spec.name} logged {len(tau_cmd)} of {S} torque samples")
        return x, tau_cmd

    def _planned_tip(
        self, planned_tip_path: np.ndarray | Callable[[np.ndarray], np.ndarray] | None, plan: _Samples
    ) -> np.ndarray:
        """The planned tip positions (S, 3) m (see :meth:`run`)."""
        S = len(plan.times)
        if planned_tip_path is None:
            return self.tip_positions(plan.q)
        if callable(planned_tip_path):
            return np.asarray(planned_tip_path(plan.times), float).reshape(S, 3)
        planned_tip = np.asarray(planned_tip_path, float)
        if planned_tip.shape != (S, 3):
            raise SimulationError(f"planned_tip_path must have shape ({S}, 3), got {planned_tip.shape}")
        return planned_tip


_CACHE: dict[tuple[int, SimSettings], tuple[RobotSpec, Simulator]] = {}
_CACHE_SIZE = 4


def get_simulator(spec: RobotSpec, settings: SimSettings | None = None) -> Simulator:
    """A :class:`Simulator` for ``spec`` and ``settings``, built once and then reused."""
    settings = settings or SimSettings()
    key = (id(spec), settings)
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is spec:
        return hit[1]
    sim = Simulator(spec, settings)
    if len(_CACHE) >= _CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = (spec, sim)
    return sim


def simulate(
    spec: RobotSpec,
    trajectory: TrajectoryLike,
    *,
    settings: SimSettings | None = None,
    planned_tip_path: np.ndarray | Callable[[np.ndarray], np.ndarray] | None = None,
    record: bool = False,
) -> SimResult:
    """Simulate ``spec`` writing ``trajectory`` (see :meth:`Simulator.run`).

    The diagram is built on the first call for a robot and settings and reused afterwards
    (:func:`get_simulator`); build a :class:`Simulator` yourself to time the one-off setup.
    """
    return get_simulator(spec, settings).run(trajectory, planned_tip_path=planned_tip_path, record=record)
