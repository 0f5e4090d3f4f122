"""The controllers of the writing simulation and the drives' friction, as Drake systems.

:func:`add_controller` adds one of three controllers to a diagram (see
:mod:`robots.control_params` for each arm's interface and its sources):

* ``ideal``: :class:`~pydrake.systems.controllers.InverseDynamicsController` on the plant's exact
  model with reference acceleration (the project's first controller, kept for comparison).
* ``impedance`` (Panda, libfranka): ``PidController`` (joint stiffness and damping, N m/rad,
  N m s/rad) + ``InverseDynamics`` of the nominal model (gravity, Coriolis and ``M0(q) a_d``),
  summed by an ``Adder``; every physics step (1 kHz, the interface's rate).
* ``position`` (iiwa FRI, UR5e servoj): ``InverseDynamicsController`` on the nominal model
  without reference acceleration, fed with a staircase of the streamed positions and their
  backward differences (what Drake's ``ZeroOrderHold`` + ``StateInterpolatorWithDiscreteDerivative``
  give at the command rate, precomputed as one ``TrajectorySource`` so the diagram has no extra
  events), plus an optional feed-forward torque held over each command period.

Every controller's torque goes through a ``Saturation`` at the drive's effort limit before the
plant; :class:`CoulombFriction` (one vectorised ``LeafSystem``) feeds the drives' Coulomb friction
into the plant's applied generalized force. Only built-in systems and one NumPy call per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.controllers import InverseDynamics, InverseDynamicsController, PidController
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem, OutputPort
from pydrake.systems.primitives import Adder, Saturation, TrajectorySource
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
        # out_map (m, n): the output is out_map @ tau (e.g. the arm's torques placed in a whole
        # plant's generalized forces, with other joints such as a pen holder's); default tau.
        self._map = None if out_map is None else np.asarray(out_map, float)
        self._state = self.DeclareVectorInputPort("state", 2 * n)
        self.DeclareVectorOutputPort("friction", n if self._map is None else self._map.shape[0], self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        v = self._state.Eval(context)[self._n :]
        tau = self._a * np.tanh((v + self._o) * self._inv_w) + self._b
        output.SetFromVector(tau if self._map is None else self._map @ tau)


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

    Returns
    -------
    ControlPath
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be one of {CONTROLLERS}, got {controller!r}")
    n = ctrl_plant.num_velocities()
    state_src = builder.AddSystem(TrajectorySource(_dummy(2 * n)))
    if controller == "ideal":
        return _add_ideal(builder, ctrl_plant, state_port, state_src, time_step, kp, kd)
    if interface.kind == "impedance":
        return _add_impedance(builder, interface, ctrl_plant, state_port, state_src, time_step)
    return _add_position(builder, interface, ctrl_plant, state_port, state_src)


def _add_ideal(
    builder: DiagramBuilder,
    ctrl_plant: MultibodyPlant,
    state_port: OutputPort,
    state_src: TrajectorySource,
    time_step: float,
    kp: float,
    kd: float,
) -> ControlPath:
    """Inverse dynamics on the exact model with acceleration gains ``kp``, ``kd`` (1/s^2, 1/s)."""
    n = ctrl_plant.num_velocities()
    idc = builder.AddSystem(InverseDynamicsController(ctrl_plant, np.full(n, kp), np.zeros(n), np.full(n, kd), True))
    accel_src = builder.AddSystem(TrajectorySource(_dummy(n)))
    builder.Connect(state_port, idc.get_input_port_estimated_state())
    builder.Connect(state_src.get_output_port(), idc.get_input_port_desired_state())
    builder.Connect(accel_src.get_output_port(), idc.get_input_port_desired_acceleration())
    return ControlPath("ideal", time_step, state_src, accel_src, None, idc.get_output_port_control())


def _add_impedance(
    builder: DiagramBuilder,
    interface: InterfaceSpec,
    ctrl_plant: MultibodyPlant,
    state_port: OutputPort,
    state_src: TrajectorySource,
    time_step: float,
) -> ControlPath:
    """libfranka-style joint impedance (stiffness, damping) plus the nominal model's inverse
    dynamics and, where the interface has it, the user torque for the writing force."""
    n = ctrl_plant.num_velocities()
    pd = builder.AddSystem(
        PidController(np.asarray(interface.stiffness, float), np.zeros(n), np.asarray(interface.damping, float))
    )
    model = builder.AddSystem(InverseDynamics(ctrl_plant, InverseDynamics.InverseDynamicsMode.kInverseDynamics))
    accel_src = builder.AddSystem(TrajectorySource(_dummy(n)))
    total = builder.AddSystem(Adder(3 if interface.contact_feedforward else 2, n))
    builder.Connect(state_port, pd.get_input_port_estimated_state())
    builder.Connect(state_src.get_output_port(), pd.get_input_port_desired_state())
    builder.Connect(state_port, model.get_input_port_estimated_state())
    builder.Connect(accel_src.get_output_port(), model.get_input_port_desired_acceleration())
    builder.Connect(pd.get_output_port_control(), total.get_input_port(0))
    builder.Connect(model.get_output_port_generalized_force(), total.get_input_port(1))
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
) -> ControlPath:
    """Position commands at the interface's rate into a joint controller on the nominal model
    (InverseDynamicsController with the interface's gains), plus a torque feed-forward where
    the interface has a torque channel."""
    n = ctrl_plant.num_velocities()
    if interface.kp is None or interface.kd is None:  # (InterfaceSpec checks it; for the type checker)
        raise ValueError("a position interface needs kp and kd")
    idc = builder.AddSystem(
        InverseDynamicsController(
            ctrl_plant, np.full(n, interface.kp), np.full(n, interface.ki), np.full(n, interface.kd), False
        )
    )
    builder.Connect(state_port, idc.get_input_port_estimated_state())
    builder.Connect(state_src.get_output_port(), idc.get_input_port_desired_state())
    period = 1.0 / interface.rate_hz
    if not interface.torque_feedforward:
        return ControlPath("position", period, state_src, None, None, idc.get_output_port_control())
    ff_src = builder.AddSystem(TrajectorySource(_dummy(n)))
    total = builder.AddSystem(Adder(2, n))
    builder.Connect(idc.get_output_port_control(), total.get_input_port(0))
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
) -> OutputPort:
    """Saturation at the effort limits between ``torque_port`` and the plant's actuation, and the
    drives' Coulomb friction into the plant's applied generalized force.

    With ``compensate_friction`` the arm adds the torque that cancels the drives' Coulomb
    friction at the measured velocity to the command (before the saturation), as the Panda's
    own friction compensation does. Returns the port of the torque the drives are commanded
    (before saturation). ``generalized_map`` (nv, n) places the arm's friction torques in the
    plant's generalized forces when the plant has more joints than the arm (a pen holder).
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
    friction = builder.AddSystem(CoulombFriction(drive, out_map=generalized_map))
    friction.set_name("coulomb_friction")
    builder.Connect(state_port, friction.get_input_port(0))
    builder.Connect(friction.get_output_port(0), plant.get_applied_generalized_force_input_port())
    return torque_port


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
