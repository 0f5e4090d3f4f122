"""The Drake diagram of the writing simulation, built once per robot and settings.

Split out of :mod:`robots.simulate` (its module docstring draws the diagram): the plant of
:func:`robots.scene.build_scene` with one actuator per joint (the drive's rotor inertia and
viscous friction), the controller's own plant (the exact or the nominal model), the
controller (:func:`robots.control.add_controller`), the drive (:func:`robots.control.add_drive`:
Coulomb friction and torque saturation) and the state and torque loggers; and
:func:`load_commands`, which fills the controller's sources for one run.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from pydrake.multibody.plant import DiscreteContactApproximation
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.systems.primitives import TrajectorySource, VectorLogSink
from pydrake.trajectories import PiecewisePolynomial

from robots.control import ControlPath, CoulombFriction, add_controller, add_drive, command_ticks, held, staircase
from robots.control_commands import discrete_references
from robots.control_params import DriveSpec, InterfaceSpec
from robots.registry import RobotSpec
from robots.scene import Scene, build_scene
from robots.sim_settings import SimSettings

__all__ = ["WritingDiagram", "build_writing_diagram", "load_commands"]


def _nominal_drive(drive: DriveSpec, rotor_inertia: bool) -> DriveSpec:
    """The drive as the real controller's nominal model knows it: no friction; the rotor inertia
    if ``rotor_inertia``."""
    n = len(drive.effort_limit)
    return replace(
        drive,
        viscous=(0.0,) * n,
        coulomb=(0.0,) * n,
        reflected_inertia=drive.reflected_inertia if rotor_inertia else (0.0,) * n,
    )


def _add_actuators(scene: Scene, drive: DriveSpec | None) -> None:
    """One actuator per joint (no effort limit: the drive's ``Saturation`` applies it), with the
    drive's reflected rotor inertia (gear ratio 1) and viscous friction (joint damping) when
    ``drive`` is given; then finalize."""
    plant = scene.plant
    for i, name in enumerate(scene.spec.joint_names):
        joint = plant.GetJointByName(name, scene.arm)
        actuator = plant.AddJointActuator(f"{name}_actuator", joint)
        if drive is not None:
            actuator.set_default_rotor_inertia(float(drive.reflected_inertia[i]))
            actuator.set_default_gear_ratio(1.0)
            joint.set_default_damping(float(drive.viscous[i]))
    plant.Finalize()


def _arm_velocity_map(scene: Scene) -> np.ndarray:
    """(nv, n) matrix placing the arm's n generalized forces in the whole plant's (nv,) vector."""
    plant, n = scene.plant, scene.spec.dof
    P = np.zeros((plant.num_velocities(), n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = 1.0
        column = np.zeros(plant.num_velocities())
        plant.SetVelocitiesInArray(scene.arm, e, column)
        P[:, i] = column
    return P


@dataclass
class WritingDiagram:
    """The built writing diagram and the handles a run needs.

    Attributes
    ----------
    diagram : Diagram
    scene : Scene
        The simulation plant (arm, pen holder, table, paper).
    ctrl_scene : Scene
        The controller's plant (no table, no contact).
    path : ControlPath
        The controller's command sources and torque port.
    state_logger, tau_logger : VectorLogSink
        The arm's state [q; v] and the commanded torques (before saturation), every step.
    lift_source : TrajectorySource or None
        The pen lift's solenoid force (N) into the holder's joint, when the holder has one.
    friction : CoulombFriction or None
        The drives' Coulomb friction whose torque the simulator fixes on the plant's applied
        generalized force input before every step; None when a system of the diagram feeds it
        (``reference``).
    """

    diagram: Diagram
    scene: Scene
    ctrl_scene: Scene
    path: ControlPath
    state_logger: VectorLogSink
    tau_logger: VectorLogSink
    lift_source: TrajectorySource | None = None
    friction: CoulombFriction | None = None


def _control_scene(spec: RobotSpec, settings: SimSettings, drive: DriveSpec) -> Scene:
    """The controller's model: no table, no contact; the plant's exact arm for the ideal
    controller, the nominal one (no friction, no pen mass; rotor inertia as set) otherwise."""
    ideal = settings.controller == "ideal"
    scene = build_scene(
        spec,
        with_table=False,
        with_contact=False,
        with_scene_graph=False,
        finalize=False,
        pen_mass_kg=None if ideal else 0.0,
    )
    _add_actuators(scene, drive if ideal else _nominal_drive(drive, settings.model_rotor_inertia))
    return scene


def build_writing_diagram(
    spec: RobotSpec, settings: SimSettings, drive: DriveSpec, interface: InterfaceSpec, *, reference: bool = False
) -> WritingDiagram:
    """Plant, controller, drive and loggers of one robot's writing simulation, built.

    ``reference``: the diagram as it was before it was made faster, with Drake's PID systems
    (``add_controller(pid_systems=True)``: an integrator's continuous state), all the scene's
    geometry (the arm's collision and visual shapes), the friction as a ``LeafSystem`` and the
    plant's sampled output ports (its contact results those of the step that led to the
    context's state); the same results bit for bit (tests/robots/test_simulate.py,
    ``bench/simulate.py --compare``).
    """
    n, dt = spec.dof, settings.time_step_s
    ideal = settings.controller == "ideal"
    builder = DiagramBuilder()
    scene = build_scene(
        spec,
        time_step=dt,
        builder=builder,
        contact=settings.contact,
        finalize=False,
        holder=settings.holder,
        contact_geometry_only=not reference,
    )
    # TAMSI, Drake's solver built on Hunt-Crossley point contact (the ContactSettings model):
    # the same figures as the default SAP "lagged" approximation within 0.1 % of tip rms and
    # contact on digit 3, and about 25 % less CPU per simulated second (bench/simulate.py).
    scene.plant.set_discrete_contact_approximation(DiscreteContactApproximation.kTamsi)
    # Live output ports: the contact results are those of the step the plant takes next from
    # the context's state (the simulator's monitor reads them there, and the step reuses the
    # solve), so the plant keeps no sampled copy of each step's results and reaction forces.
    scene.plant.SetUseSampledOutputPorts(reference)
    _add_actuators(scene, drive)
    ctrl_scene = _control_scene(spec, settings, drive)
    plant = scene.plant
    state_port = plant.get_state_output_port(scene.arm)
    path: ControlPath = add_controller(
        builder,
        controller=settings.controller,
        interface=interface,
        ctrl_plant=ctrl_scene.plant,
        state_port=state_port,
        time_step=dt,
        kp=settings.kp,
        kd=settings.kd,
        pid_systems=reference,
    )
    tau_port, friction = add_drive(
        builder,
        drive,
        path.torque_port,
        state_port,
        plant,
        scene.arm,
        compensate_friction=not ideal and interface.compensates_friction,
        generalized_map=_arm_velocity_map(scene),
        friction_system=reference,
    )
    state_logger = builder.AddSystem(VectorLogSink(2 * n, dt))
    builder.Connect(state_port, state_logger.get_input_port())
    tau_logger = builder.AddSystem(VectorLogSink(n, dt))
    builder.Connect(tau_port, tau_logger.get_input_port())
    lift_source = None
    if scene.holder is not None and scene.holder.has_lift:
        lift_source = builder.AddSystem(TrajectorySource(PiecewisePolynomial(np.zeros((1, 1)))))
        builder.Connect(lift_source.get_output_port(), plant.get_actuation_input_port(scene.holder_instance))
    diagram = builder.Build()
    diagram.set_name(f"{spec.name}_writing")
    return WritingDiagram(
        diagram, scene, ctrl_scene, path, state_logger, tau_logger, lift_source, None if reference else friction
    )


def load_commands(
    path: ControlPath,
    ctrl_scene: Scene,
    ctx: Context,
    times: np.ndarray,
    q_cmd: np.ndarray,
    v0: np.ndarray,
    a_last: np.ndarray,
    dt: float,
    tau_contact: np.ndarray | None = None,
) -> np.ndarray:
    """Fill the controller's sources for one run; returns the 1 ms velocity references (S, n).

    ``q_cmd`` (S, n) rad at ``times`` (S,) s, ``v0`` the first velocity (n,) rad/s, ``a_last``
    the last acceleration (n,) rad/s^2, ``dt`` the step (s); ``ctx`` a context of
    ``ctrl_scene.plant`` (the nominal model that computes the feed-forward).

    ``ideal`` / ``impedance``: [q; v] and the acceleration as first-order holds through the
    1 ms samples (:func:`discrete_references`; exact at the sample times where the controller
    reads them). ``position``: the positions streamed every command period and held, with
    their backward differences (:func:`robots.control.staircase`), and the feed-forward
    torque ``M0(q) a`` of the nominal model at each tick, held likewise. ``tau_contact`` (S, n)
    N m: the writing force's feed-forward torque, when the interface sends one (every step with
    the impedance, held per command period with the position interface's feed-forward).
    """
    S = len(times)
    v_ref, a_ref = discrete_references(q_cmd, v0, a_last, dt)
    if path.kind in ("ideal", "impedance"):
        tt = times if S >= 2 else np.array([0.0, dt])
        xs = np.hstack([q_cmd, v_ref]).T
        acc = a_ref.T
        if S < 2:
            xs, acc = np.repeat(xs, 2, axis=1), np.repeat(acc, 2, axis=1)
        path.state_source.UpdateTrajectory(PiecewisePolynomial.FirstOrderHold(tt, xs))
        assert path.accel_source is not None
        path.accel_source.UpdateTrajectory(PiecewisePolynomial.FirstOrderHold(tt, acc))
        if path.contact_source is not None:
            tau = np.zeros_like(q_cmd) if tau_contact is None else tau_contact
            path.contact_source.UpdateTrajectory(held(times, tau, dt))
        return v_ref
    idx, q_held, v_held = staircase(times, q_cmd, path.period_s, dt)
    path.state_source.UpdateTrajectory(held(times[idx], np.hstack([q_held, v_held]), dt))
    if path.feedforward_source is not None:
        plant = ctrl_scene.plant
        ff = np.empty_like(q_held)
        _, sent = command_ticks(S, path.period_s, dt)  # the samples the ticks send (staircase's)
        for j, k in enumerate(sent):
            plant.SetPositions(ctx, q_cmd[k])
            ff[j] = plant.CalcMassMatrix(ctx) @ a_ref[k]
        if tau_contact is not None:
            ff += tau_contact[sent]
        path.feedforward_source.UpdateTrajectory(held(times[idx], ff, dt))
    v_ref[0] = v_held[0]
    return v_ref
