"""The controllers of the writing simulation and the drives' friction, as Drake systems.

:func:`add_controller` adds one of three controllers to a diagram (see
:mod:`robots.control_params` for each arm's interface and its sources):

* ``ideal``: :class:`~pydrake.systems.controllers.InverseDynamicsController` on the plant's exact
  model with reference acceleration (the project's first controller, kept for comparison).
* ``impedance`` (Panda, libfranka): a joint PD (joint stiffness and damping, N m/rad,
  N m s/rad) + ``InverseDynamics`` of the nominal model (gravity, Coriolis and ``M0(q) a_d``),
  summed by an ``Adder``; every physics step (1 kHz, the interface's rate).
* ``position`` (iiwa FRI, UR5e servoj): inverse dynamics on the nominal model of a PD's
  acceleration (``InverseDynamicsController`` without reference acceleration), fed with a
  staircase of the streamed positions and their backward differences (what Drake's
  ``ZeroOrderHold`` + ``StateInterpolatorWithDiscreteDerivative`` give at the command rate,
  precomputed as one ``TrajectorySource`` so the diagram has no extra events), plus an optional
  feed-forward torque held over each command period.

The PD without integral action (every controller but a position interface with ``ki > 0``) is
built from ``MatrixGain`` and ``Adder`` (:func:`_add_pd`): the same arithmetic as Drake's
``PidController`` with ``ki = 0``, bit for bit, without the integrator's continuous state, whose
integration (Runge-Kutta 3 between the 1 ms steps) cost about a fifth of the simulation's CPU.
``pid_systems=True`` builds Drake's ``PidController`` / ``InverseDynamicsController`` instead
(the reference the tests compare with).

Every controller's torque goes through a ``Saturation`` at the drive's effort limit before the
plant. The drives' Coulomb friction (:class:`CoulombFriction`'s law) enters the plant's applied
generalized force: as a ``LeafSystem`` (``add_drive(friction_system=True)``), or computed by the
simulator's per-step monitor and fixed on the port (:mod:`robots.simulate`; the same NumPy
arithmetic, one Python call per step fewer).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.controllers import InverseDynamics, InverseDynamicsController, PidController
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem, OutputPort
from pydrake.systems.primitives import Adder, MatrixGain, Saturation, SparseMatrixGain, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from robots.control_params import DriveSpec, InterfaceSpec

__all__ = ["CoulombFriction", "ControlPath", "add_controller", "command_ticks", "staircase", "CONTROLLERS"]

CONTROLLERS = ("real", "ideal")


class CoulombFriction(LeafSystem):
    """Smooth Coulomb friction of the drives: input the arm state [q; v] (2n), output the joint
    torques (n) ``sign * DriveSpec.friction_torque(v)`` (N m), evaluated once per physics step
    (``sign = -1``: the torque that compensates it, as an arm's own friction compensation)."""

    def __init__(self, drive: DriveSpec, sign: float = 1.0, out_map: np.ndarray | None = None):
        super().__init__()
        self._sign = float(sign)
        n = len(drive.effort_limit)
        self._n = n
        c = np.asarray(drive.coulomb, float)
        w = np.asarray(drive.coulomb_width, float)
        self._o = np.asarray(drive.coulomb_offset, float)
        self._inv_w = 1.0 / w
        # tau = a tanh((v + o) / w) + b, with a = -sign c and b = sign c tanh(o / w).
        self._a = -self._sign * c
        self._b = self._sign * c * np.tanh(self._o / w)
        # out_map (m, n): the output is out_map @ tau, a placement of the n torques in n
        # consecutive rows (e.g. the arm's torques in a whole plant's generalized forces, with
        # other joints such as a pen holder's after them), applied as that slice; default tau.
        self._size, self._rows = n, slice(0, n)
        if out_map is not None:
            out_map = np.asarray(out_map, float)
            self._size, first = out_map.shape[0], int(np.argmax(out_map[:, 0]))
            self._rows = slice(first, first + n)
            if not np.array_equal(out_map, np.eye(self._size)[:, self._rows]):
                raise ValueError(
                    "CoulombFriction's out_map must place the joints' torques in consecutive rows, one each"
                )
        self._tau, self._out = np.zeros(n), np.zeros(self._size)
        self._state = self.DeclareVectorInputPort("state", 2 * n)
        self.DeclareVectorOutputPort("friction", self._size, self._calc)

    def torque(self, v: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The output (n, or out_map's rows) for the arm's joint velocities ``v`` (n,) rad/s,
        written into the rows of ``out`` that out_map places torques in (the others keep their
        values: zero in the array returned without ``out``).

        Computed in place (once per physics step, so no temporaries; the last operation writes
        into ``out``'s rows): without ``out`` the array returned is overwritten by the next call.
        """
        tau = self._tau
        out = self._out if out is None else out
        np.add(v, self._o, tau)
        np.multiply(tau, self._inv_w, tau)
        np.tanh(tau, tau)
        np.multiply(tau, self._a, tau)
        np.add(tau, self._b, out[self._rows])
        return out

    def _calc(self, context, output: BasicVector) -> None:
        output.SetFromVector(self.torque(self._state.Eval(context)[self._n :]))


def _dummy(rows: int) -> PiecewisePolynomial:
    return PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.zeros((rows, 2)))


@dataclass
class ControlPath:
    """The controller in a diagram and the sources a run fills in.

    Attributes
    ----------
    kind : str
        ``ideal``, ``impedance`` or ``position``.
    period_s : float
        Command period (s): the physics step for ``ideal`` / ``impedance``.
    state_source : TrajectorySource
        Desired [q; v] (2n).
    accel_source : TrajectorySource or None
        Desired acceleration (n), for ``ideal`` and ``impedance``.
    feedforward_source : TrajectorySource or None
        Feed-forward torque (n), for a ``position`` interface with ``torque_feedforward``.
    torque_port : OutputPort
        The controller's commanded torque (n), before saturation.
    contact_source : TrajectorySource or None
        The writing force's feed-forward torque (n), for an ``impedance`` interface with
        ``contact_feedforward`` (a ``position`` one sends it with ``feedforward_source``).
    """

    kind: str
    period_s: float
    state_source: TrajectorySource
    accel_source: TrajectorySource | None
    feedforward_source: TrajectorySource | None
    torque_port: OutputPort
    contact_source: TrajectorySource | None = None


def add_controller(
    builder: DiagramBuilder,
    *,
    controller: str,
    interface: InterfaceSpec,
    ctrl_plant: MultibodyPlant,
    state_port: OutputPort,
    time_step: float,
    kp: float,
    kd: float,
    pid_systems: bool = False,
) -> ControlPath:
    """Add the controller ``controller`` (``real``: the arm's interface; ``ideal``) to ``builder``.

    Parameters
    ----------
    builder : DiagramBuilder
    controller : str
        ``real`` or ``ideal``.
    interface : InterfaceSpec
        The arm's real interface (used when ``controller == "real"``).
    ctrl_plant : MultibodyPlant
        The controller's model (finalized): nominal for ``real``, exact for ``ideal``.
    state_port : OutputPort
        The plant's arm state [q; v].
    time_step : float
        Physics step (s).
    kp, kd : float
        The ideal controller's acceleration gains (1/s^2, 1/s).
    pid_systems : bool
        Build the PD from Drake's ``PidController`` (in ``InverseDynamicsController`` where it
        has one), with its integrator's continuous state, instead of :func:`_add_pd` (the same
        torques bit for bit; slower). A position interface with ``ki > 0`` always has it.

    Returns
    -------
    ControlPath
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be one of {CONTROLLERS}, got {controller!r}")
    n = ctrl_plant.num_velocities()
    state_src = builder.AddSystem(TrajectorySource(_dummy(2 * n)))
    if controller == "ideal":
        return _add_ideal(builder, ctrl_plant, state_port, state_src, time_step, kp, kd, pid_systems)
    if interface.kind == "impedance":
        return _add_impedance(builder, interface, ctrl_plant, state_port, state_src, time_step, pid_systems)
    return _add_position(builder, interface, ctrl_plant, state_port, state_src, pid_systems)


def _add_pd(
    builder: DiagramBuilder, kp: np.ndarray, kd: np.ndarray, state_port: OutputPort, desired_port: OutputPort
) -> OutputPort:
    """``kp (q_d - q) + kd (v_d - v)`` (n) from the state [q; v] and the desired [q_d; v_d] (2n).

    Drake's ``PidController`` with ``ki = 0`` computes ``kp e_q + kd e_v + 0 * integral`` from
    ``e = x_d - I x``; here ``e = x_d + (-I) x`` (an ``Adder`` after a ``MatrixGain``, negation
    exact) and ``[diag(kp) diag(kd)] e`` (a ``MatrixGain``: its zero terms add exactly nothing),
    the same numbers without a continuous state.
    """
    n = len(kp)
    negate = builder.AddSystem(MatrixGain(-np.eye(2 * n)))
    error = builder.AddSystem(Adder(2, 2 * n))
    gains = builder.AddSystem(MatrixGain(np.hstack([np.diag(kp), np.diag(kd)])))
    builder.Connect(state_port, negate.get_input_port())
    builder.Connect(desired_port, error.get_input_port(0))
    builder.Connect(negate.get_output_port(), error.get_input_port(1))
    builder.Connect(error.get_output_port(), gains.get_input_port())
    return gains.get_output_port()


def _add_inverse_dynamics(
    builder: DiagramBuilder, ctrl_plant: MultibodyPlant, state_port: OutputPort, accel_port: OutputPort
) -> OutputPort:
    """The actuation of ``InverseDynamicsController``'s tail: inverse dynamics of the nominal model
    at the state and the commanded acceleration, through the actuation matrix' pseudo-inverse
    (left out where it is the identity, one actuator per joint in order: the same numbers)."""
    model = builder.AddSystem(InverseDynamics(ctrl_plant, InverseDynamics.InverseDynamicsMode.kInverseDynamics))
    builder.Connect(state_port, model.get_input_port_estimated_state())
    builder.Connect(accel_port, model.get_input_port_desired_acceleration())
    b_inv = ctrl_plant.MakeActuationMatrixPseudoinverse()
    if np.array_equal(b_inv.toarray(), np.eye(*b_inv.shape)):
        return model.get_output_port_generalized_force()
    to_actuators = builder.AddSystem(SparseMatrixGain(b_inv))
    builder.Connect(model.get_output_port_generalized_force(), to_actuators.get_input_port())
    return to_actuators.get_output_port()


def _add_idc(
    builder: DiagramBuilder,
    ctrl_plant: MultibodyPlant,
    gains: tuple[np.ndarray, np.ndarray, np.ndarray],
    state_port: OutputPort,
    desired_port: OutputPort,
    accel_port: OutputPort | None,
    pid_systems: bool,
) -> OutputPort:
    """``InverseDynamicsController``'s control output: the model's inverse dynamics of the PID's
    acceleration, gains ``(kp, ki, kd)`` (n each; 1/s^2, 1/s^3, 1/s), plus the reference
    acceleration at ``accel_port`` where one is given.

    Drake's own (its integrator's continuous state) with ``pid_systems`` or where ``ki`` has a
    non-zero entry; otherwise :func:`_add_pd` (+ an ``Adder`` for the reference, as the
    controller's) into :func:`_add_inverse_dynamics`: the same numbers bit for bit.
    """
    kp, ki, kd = gains
    if pid_systems or np.any(ki):
        idc = builder.AddSystem(InverseDynamicsController(ctrl_plant, kp, ki, kd, accel_port is not None))
        builder.Connect(state_port, idc.get_input_port_estimated_state())
        builder.Connect(desired_port, idc.get_input_port_desired_state())
        if accel_port is not None:
            builder.Connect(accel_port, idc.get_input_port_desired_acceleration())
        return idc.get_output_port_control()
    accel = _add_pd(builder, kp, kd, state_port, desired_port)
    if accel_port is not None:  # (without one the controller's zero reference adds exactly nothing)
        total = builder.AddSystem(Adder(2, len(kp)))
        builder.Connect(accel, total.get_input_port(0))
        builder.Connect(accel_port, total.get_input_port(1))
        accel = total.get_output_port()
    return _add_inverse_dynamics(builder, ctrl_plant, state_port, accel)


def _add_ideal(
    builder: DiagramBuilder,
    ctrl_plant: MultibodyPlant,
    state_port: OutputPort,
    state_src: TrajectorySource,
    time_step: float,
    kp: float,
    kd: float,
    pid_systems: bool,
) -> ControlPath:
    """Inverse dynamics on the exact model with acceleration gains ``kp``, ``kd`` (1/s^2, 1/s)."""
    n = ctrl_plant.num_velocities()
    accel_src = builder.AddSystem(TrajectorySource(_dummy(n)))
    gains = (np.full(n, kp), np.zeros(n), np.full(n, kd))
    tau = _add_idc(
        builder, ctrl_plant, gains, state_port, state_src.get_output_port(), accel_src.get_output_port(), pid_systems
    )
    return ControlPath("ideal", time_step, state_src, accel_src, None, tau)


def _add_impedance(
    builder: DiagramBuilder,
    interface: InterfaceSpec,
    ctrl_plant: MultibodyPlant,
    state_port: OutputPort,
    state_src: TrajectorySource,
    time_step: float,
    pid_systems: bool,
) -> ControlPath:
    """libfranka-style joint impedance (stiffness, damping) plus the nominal model's inverse
    dynamics and, where the interface has it, the user torque for the writing force."""
    n = ctrl_plant.num_velocities()
    stiffness, damping = np.asarray(interface.stiffness, float), np.asarray(interface.damping, float)
    if pid_systems:
        pid = builder.AddSystem(PidController(stiffness, np.zeros(n), damping))
        builder.Connect(state_port, pid.get_input_port_estimated_state())
        builder.Connect(state_src.get_output_port(), pid.get_input_port_desired_state())
        pd = pid.get_output_port_control()
    else:
        pd = _add_pd(builder, stiffness, damping, state_port, state_src.get_output_port())
    accel_src = builder.AddSystem(TrajectorySource(_dummy(n)))
    total = builder.AddSystem(Adder(3 if interface.contact_feedforward else 2, n))
    builder.Connect(pd, total.get_input_port(0))
    builder.Connect(
        _add_inverse_dynamics(builder, ctrl_plant, state_port, accel_src.get_output_port()), total.get_input_port(1)
    )
    contact_src = None
    if interface.contact_feedforward:  # the user torque libfranka adds to the impedance law
        contact_src = builder.AddSystem(TrajectorySource(_dummy(n)))
        builder.Connect(contact_src.get_output_port(), total.get_input_port(2))
    return ControlPath(
        "impedance", time_step, state_src, accel_src, None, total.get_output_port(), contact_source=contact_src
    )


def _add_position(
    builder: DiagramBuilder,
    interface: InterfaceSpec,
    ctrl_plant: MultibodyPlant,
    state_port: OutputPort,
    state_src: TrajectorySource,
    pid_systems: bool,
) -> ControlPath:
    """Position commands at the interface's rate into a joint controller on the nominal model
    (:func:`_add_idc` with the interface's gains), plus a torque feed-forward where the interface
    has a torque channel."""
    n = ctrl_plant.num_velocities()
    if interface.kp is None or interface.kd is None:  # (InterfaceSpec checks it; for the type checker)
        raise ValueError("a position interface needs kp and kd")
    gains = (np.full(n, interface.kp), np.full(n, interface.ki), np.full(n, interface.kd))
    control = _add_idc(builder, ctrl_plant, gains, state_port, state_src.get_output_port(), None, pid_systems)
    period = 1.0 / interface.rate_hz
    if not interface.torque_feedforward:
        return ControlPath("position", period, state_src, None, None, control)
    ff_src = builder.AddSystem(TrajectorySource(_dummy(n)))
    total = builder.AddSystem(Adder(2, n))
    builder.Connect(control, total.get_input_port(0))
    builder.Connect(ff_src.get_output_port(), total.get_input_port(1))
    return ControlPath("position", period, state_src, None, ff_src, total.get_output_port())


def add_drive(
    builder: DiagramBuilder,
    drive: DriveSpec,
    torque_port: OutputPort,
    state_port: OutputPort,
    plant: MultibodyPlant,
    arm,
    *,
    compensate_friction: bool = False,
    generalized_map: np.ndarray | None = None,
    friction_system: bool = True,
) -> tuple[OutputPort, CoulombFriction]:
    """Saturation at the effort limits between ``torque_port`` and the plant's actuation, and the
    drives' Coulomb friction into the plant's applied generalized force.

    With ``compensate_friction`` the arm adds the torque that cancels the drives' Coulomb
    friction at the measured velocity to the command (before the saturation), as the Panda's
    own friction compensation does. ``generalized_map`` (nv, n) places the arm's friction
    torques in the plant's generalized forces when the plant has more joints than the arm (a pen
    holder).

    Returns the port of the torque the drives are commanded (before saturation) and the plant's
    :class:`CoulombFriction`: with ``friction_system`` a system of the diagram feeding the
    applied generalized force; without, that input is left free for the caller to fix before
    every step to :meth:`CoulombFriction.torque` of the arm's velocities (the same numbers).
    """
    lim = np.asarray(drive.effort_limit, float)
    if compensate_friction:
        comp = builder.AddSystem(CoulombFriction(drive, sign=-1.0))
        comp.set_name("friction_compensation")
        total = builder.AddSystem(Adder(2, len(lim)))
        builder.Connect(state_port, comp.get_input_port(0))
        builder.Connect(torque_port, total.get_input_port(0))
        builder.Connect(comp.get_output_port(0), total.get_input_port(1))
        torque_port = total.get_output_port()
    sat = builder.AddSystem(Saturation(-lim, lim))
    sat.set_name("drive_saturation")
    builder.Connect(torque_port, sat.get_input_port())
    builder.Connect(sat.get_output_port(), plant.get_actuation_input_port(arm))
    friction = CoulombFriction(drive, out_map=generalized_map)
    friction.set_name("coulomb_friction")
    if friction_system:
        builder.AddSystem(friction)
        builder.Connect(state_port, friction.get_input_port(0))
        builder.Connect(friction.get_output_port(0), plant.get_applied_generalized_force_input_port())
    return torque_port, friction


def command_ticks(n_samples: int, period_s: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The ticks of positions streamed every ``period_s`` (s) on ``n_samples`` physics steps of
    ``dt`` (s): their sample indices (J,), every ``m = round(period_s / dt)`` samples from 0,
    and the samples (J,) each one sends, half a period ahead (``+ m // 2``, at most the last);
    see :func:`staircase`."""
    m = max(1, int(round(period_s / dt)))
    idx = np.arange(0, n_samples, m)
    return idx, np.minimum(idx + m // 2, n_samples - 1)


def staircase(
    times: np.ndarray, q: np.ndarray, period_s: float, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions streamed every ``period_s`` and held: the command ticks and the held signals.

    Parameters
    ----------
    times : np.ndarray
        (S,) physics sample times ``k dt`` (s).
    q : np.ndarray
        (S, n) commanded positions at ``times`` (rad).
    period_s : float
        Command period (s), a whole number of steps ``m``.
    dt : float
        Physics step (s).

    Returns
    -------
    idx : np.ndarray
        (J,) sample indices of the command ticks (every ``m`` samples from 0).
    q_held, v_held : np.ndarray
        (J, n): the positions sent at each tick and the backward difference over the period
        (0 at the first tick), the velocity reference Drake's
        ``StateInterpolatorWithDiscreteDerivative`` would give.

    Notes
    -----
    The plan is known in advance, so each tick sends the plan half a period ahead
    (``q(t_j + m // 2 dt)``, the last sample at the end): a value held over ``[t_j, t_j + P)``
    then matches the plan in the middle of its hold, and the backward difference is the
    centred one, so the hold adds no mean delay.
    """
    m = max(1, int(round(period_s / dt)))
    idx, sent = command_ticks(len(times), period_s, dt)
    q_held = np.asarray(q, float)[sent]
    v_held = np.zeros_like(q_held)
    if len(idx) >= 2:
        v_held[1:] = np.diff(q_held, axis=0) / (m * dt)
    return idx, q_held, v_held


def held(times_tick: np.ndarray, values: np.ndarray, dt: float) -> PiecewisePolynomial:
    """A zero-order hold through ``values`` (J, r) starting at ``times_tick`` (J,): each value
    holds from half a physics step before its tick (so a sample at the tick reads it) to half a
    step before the next."""
    values = np.asarray(values, float)
    if len(times_tick) < 2:
        t = np.array([0.0, max(dt, 1e-3)])
        return PiecewisePolynomial.ZeroOrderHold(t, np.repeat(values.T, 2, axis=1)[:, :2])
    breaks = np.asarray(times_tick, float) - 0.5 * dt
    breaks[0] = 0.0
    # The last value holds to the end of the last period (one more break after it).
    breaks = np.r_[breaks, breaks[-1] + (breaks[-1] - breaks[-2])]
    vals = np.vstack([values, values[-1:]]).T
    return PiecewisePolynomial.ZeroOrderHold(breaks, vals)
