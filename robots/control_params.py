"""Figures of each arm's drives and of its real control interface (no Drake here: plain data).

The simulation (:mod:`robots.simulate`, :mod:`robots.control`) uses them in two places:

* **The plant** (what the simulated arm *is*): each joint carries its drive's reflected rotor
  inertia (Drake ``JointActuator`` rotor inertia, gear ratio 1, so the value is the inertia seen
  at the joint), viscous friction (Drake joint damping, implicit in the discrete plant), a
  smooth Coulomb friction torque ``-c (tanh((v + o) / w) - tanh(o / w))`` and a torque limit
  at which the drive saturates. The pen's mass is on the flange.
* **The controller's nominal model** (what the controller *knows*): the same links, without
  rotor inertia, friction or the pen's mass, as a controller on a real arm knows its arm only
  from the maker's nominal model.

Sources (every figure, joint 1 first):

* **KUKA LBR iiwa 14.** Reflected inertia = Drake's own iiwa 14 description
  (``drake_models/iiwa_description``: ``drake:rotor_inertia`` 1.321e-4 kg m^2 with
  ``drake:gear_ratio`` 160 on joints 1-4, 1.321e-4 with 100 on joint 5, 4.54e-5 with 160 on
  joints 6-7): rotor inertia x ratio^2 = 3.382, 3.382, 3.382, 3.382, 1.321, 1.162, 1.162
  kg m^2. Viscous friction 0.5 N m s/rad: the ``<dynamics damping="0.5"/>`` of Drake's iiwa 14
  URDFs. Coulomb friction: KUKA publishes none; *assumed* 1 % of each joint's torque limit
  (3.2 ... 0.4 N m), smoothed over ``w`` = 0.02 rad/s. Torque limits 320, 320, 176, 176, 110,
  40, 40 N m (KUKA's brochure, as in Drake's iiwa README).
* **Franka Emika Panda.** Reflected inertia = the figures Franka gives for its FR3 joints, as
  recorded in Drake's ``franka_description`` README: 0.606, 0.606, 0.462, 0.462, 0.206, 0.206,
  0.206 kg m^2. Friction = the identified model of Gaz et al., "Dynamic identification of the
  Franka Emika Panda robot with retrieval of feasible parameters using penalty-based
  optimization", IEEE RA-L 2019 (``tau_f = phi1 / (1 + exp(-phi2 (v + phi3))) - const``),
  which is exactly the tanh form above with ``c = phi1 / 2``, ``w = 2 / phi2``, ``o = phi3``
  (it holds the viscous part too, so no separate damping). Torque limits 87 (joints 1-4) and
  12 N m (5-7), Franka's datasheet.
* **Universal Robots UR5e.** UR publishes no rotor inertia; 0.1 kg m^2 on every joint is the
  armature of MuJoCo Menagerie's UR5e model. Friction: UR publishes none; *assumed* no viscous
  term and Coulomb 1 % of the torque limit (1.5 N m, 0.28 N m) over ``w`` = 0.02 rad/s. Torque
  limits 150 (base, shoulder, elbow) and 28 N m (wrists): UR's "max joint torques" article.

Interfaces:

* **Panda: libfranka joint-impedance torque control at 1 kHz.** Stiffness 600, 600, 600, 600,
  250, 150, 50 N m/rad and damping 50, 50, 50, 50, 30, 25, 15 N m s/rad (libfranka's
  ``joint_impedance_control`` example). libfranka's torque command is "without gravity and
  friction": the arm adds its own gravity compensation (modelled with the nominal model) and its
  own friction compensation, whose model Franka does not publish. It is not modelled: the
  plant's identified friction (Gaz et al.) acts uncompensated, so the Panda's figures bound the
  effect of friction from above. (``compensates_friction=True`` gives the arm the plant's own
  friction model at the measured velocity, the optimistic bound: measured on the test "4",
  0.35 mm rms instead of 0.42 mm, but without friction's damping the compliant arm bounces on
  landing, 4 ink strokes for 2.) Added on the user side,
  as the interface allows (``franka::Model::coriolis`` and ``mass``): the Coriolis term and a
  feed-forward of the planned acceleration through the nominal mass matrix, so
  ``tau = K (q_d - q) + D (v_d - v) + M0(q) a_d + C0(q, v) v`` (+ the arm's ``g0(q)``).
* **iiwa: FRI position commands every 5 ms** into Drake's simulated-iiwa joint controller:
  ``InverseDynamicsController`` on the nominal model with acceleration gains kp = 100 1/s^2,
  kd = 2 sqrt(kp) = 20 1/s, ki = 0. The positions are held over each 5 ms period (zero-order
  hold) and their backward difference over the period is the velocity reference (Drake's
  ``StateInterpolatorWithDiscreteDerivative``), as in Drake's iiwa driver. Drake's
  ``kPositionAndTorque`` mode (FRI's joint-impedance mode with a superposed torque) adds a
  feed-forward torque sent with each command: the nominal inverse dynamics of the planned
  acceleration, ``M0(q_d) a_d``, held over the period like the position. KUKA's joint
  controllers have integral action, and ``InterfaceSpec.ki`` gives the controller one
  (1/s^3), but it stays 0: measured on the s-MNIST "3" (40 mm, with the pen holder),
  ki = 300 / 1000 raised the tip rms from 1.45 mm to 2.12 / 2.80 mm (the integrator winds up
  against the Coulomb friction's stick-slip in the slow kp = 100 loop).
* **UR5e: servoj position streaming at 500 Hz** (2 ms, zero-order hold, backward-difference
  velocity, no torque or acceleration channel) into a model-based joint PD on the nominal model.
  UR does not publish servoj's inner law; ur_rtde documents its ``gain`` (100-2000, "proportional
  gain for following target position") and ``lookahead_time`` (0.03-0.2 s, "smoothens the
  trajectory"). We read ``gain`` as the bandwidth of a velocity loop, 1/s, and make the
  acceleration-level PD critically damped with ``kd = gain`` and ``kp = gain^2 / 4``; gain 600
  (kp = 9e4 1/s^2, kd = 600 1/s: ``kd dt`` = 0.6 at the 1 ms physics step, well inside the
  sampled loop's stability region, which ends near ``kd dt`` = 2). The lookahead is taken at its
  minimum, 0.03 s, and not modelled beyond the 2 ms hold: its smoothing would add lag (a
  low-pass of the target), which a plan streamed in advance would have to pre-compensate.

``--controller ideal`` keeps the previous controller for comparison: inverse dynamics with the
plant's exact model (rotor inertia, viscous friction and pen included; Coulomb friction is the
only unknown), kp = 1e5 1/s^2, on 1 ms references (:class:`robots.simulate.SimSettings`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["DriveSpec", "InterfaceSpec", "DRIVES", "INTERFACES", "drive_for", "interface_for"]


@dataclass(frozen=True)
class DriveSpec:
    """The joint drives of one arm (n joints each; SI units).

    Attributes
    ----------
    reflected_inertia : tuple[float, ...]
        Rotor inertia seen at each joint (rotor inertia x gear ratio^2), kg m^2.
    viscous : tuple[float, ...]
        Viscous friction, N m s/rad.
    coulomb : tuple[float, ...]
        Amplitude ``c`` of the smooth Coulomb friction, N m.
    coulomb_width : tuple[float, ...]
        Velocity scale ``w`` of the tanh, rad/s.
    coulomb_offset : tuple[float, ...]
        Velocity offset ``o`` of the identified model (rad/s; 0 for a symmetric one).
    effort_limit : tuple[float, ...]
        Torque limit at which the drive saturates, N m.
    sources : str
        Where the figures come from.
    """

    reflected_inertia: tuple[float, ...]
    viscous: tuple[float, ...]
    coulomb: tuple[float, ...]
    coulomb_width: tuple[float, ...]
    coulomb_offset: tuple[float, ...]
    effort_limit: tuple[float, ...]
    sources: str

    def __post_init__(self) -> None:
        n = len(self.effort_limit)
        for name in ("reflected_inertia", "viscous", "coulomb", "coulomb_width", "coulomb_offset"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"DriveSpec.{name} must have {n} entries")
        if min(self.effort_limit) <= 0 or min(self.coulomb_width) <= 0:
            raise ValueError("DriveSpec: effort limits and Coulomb widths must be positive")
        if min(self.reflected_inertia) < 0 or min(self.viscous) < 0 or min(self.coulomb) < 0:
            raise ValueError("DriveSpec: inertia and friction figures must be non-negative")

    def friction_torque(self, v: np.ndarray) -> np.ndarray:
        """Coulomb friction torque (N m) acting on the joints at velocities ``v`` (..., n) rad/s.

        ``-c (tanh((v + o) / w) - tanh(o / w))``: opposes the motion, 0 at rest. The viscous
        part is the plant's joint damping, not included here.
        """
        c, w, o = (np.asarray(a, float) for a in (self.coulomb, self.coulomb_width, self.coulomb_offset))
        return -c * (np.tanh((np.asarray(v, float) + o) / w) - np.tanh(o / w))

    def to_dict(self) -> dict:
        """The report's ``simulation.plant`` figures."""
        return {
            "rotor_inertia_kg_m2": list(self.reflected_inertia),
            "viscous_friction_n_m_s_per_rad": list(self.viscous),
            "coulomb_friction_n_m": list(self.coulomb),
            "coulomb_width_rad_s": list(self.coulomb_width),
            "effort_limit_n_m": list(self.effort_limit),
            "sources": self.sources,
        }


@dataclass(frozen=True)
class InterfaceSpec:
    """The real control interface of one arm, as simulated.

    Attributes
    ----------
    name : str
        The interface (``libfranka joint impedance``, ``FRI position``, ``servoj``).
    kind : str
        ``"impedance"``: joint-space stiffness and damping in N m/rad, N m s/rad plus model
        terms, every physics step; ``"position"``: positions streamed at ``rate_hz`` (held)
        into a model-based PD with acceleration gains ``kp``, ``kd``.
    rate_hz : float
        Command rate (Hz).
    stiffness, damping : tuple[float, ...] or None
        Joint impedance (``kind == "impedance"``), N m/rad and N m s/rad.
    kp, kd : float or None
        Acceleration gains (``kind == "position"``), 1/s^2 and 1/s.
    ki : float
        Integral gain on the joint position error (``kind == "position"``), 1/s^3; 0 for none.
    torque_feedforward : bool
        Whether the nominal inverse dynamics of the planned acceleration is sent along.
    compensates_friction : bool
        Whether the arm compensates its drives' Coulomb friction itself (the Panda: libfranka's
        torque command is "without gravity and friction").
    contact_feedforward : bool
        Whether the writing force's reaction is fed forward as a torque, ``-J_tip(q)^T n F``
        (``F`` the pen holder's nominal writing force, ``n`` the paper normal) while the plan has
        the pen down: the torque channel of the interface (libfranka's user torque, FRI's torque
        overlay in position + torque mode) carries it, as a writing robot that knows the force
        it writes with does. A pure position interface (servoj) has no such channel.
    extra : tuple[tuple[str, float], ...]
        Further documented settings (e.g. servoj's gain and lookahead).
    """

    name: str
    kind: str
    rate_hz: float
    stiffness: tuple[float, ...] | None = None
    damping: tuple[float, ...] | None = None
    kp: float | None = None
    kd: float | None = None
    ki: float = 0.0
    torque_feedforward: bool = False
    compensates_friction: bool = False
    contact_feedforward: bool = False
    extra: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in ("impedance", "position"):
            raise ValueError(f"InterfaceSpec.kind must be 'impedance' or 'position', got {self.kind!r}")
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError("InterfaceSpec.rate_hz must be positive")
        if self.kind == "impedance" and (self.stiffness is None or self.damping is None):
            raise ValueError("an impedance interface needs stiffness and damping")
        if self.kind == "position" and (self.kp is None or self.kd is None):
            raise ValueError("a position interface needs kp and kd")

    def to_dict(self) -> dict:
        """The report's ``simulation.controller`` entry."""
        out: dict = {"name": self.name, "kind": self.kind, "rate_hz": self.rate_hz}
        if self.kind == "impedance":
            out["stiffness_n_m_per_rad"] = list(self.stiffness or ())
            out["damping_n_m_s_per_rad"] = list(self.damping or ())
            out["model_terms"] = "gravity (the arm's), Coriolis and M0(q) a_d from the nominal model"
        else:
            out["kp_per_s2"] = self.kp
            out["kd_per_s"] = self.kd
            out["ki_per_s3"] = self.ki
            out["model"] = "inverse dynamics on the nominal model"
        out["torque_feedforward"] = self.torque_feedforward
        out["compensates_friction"] = self.compensates_friction
        out["contact_feedforward"] = self.contact_feedforward
        out.update({k: v for k, v in self.extra})
        return out


def _pct(limits: tuple[float, ...], frac: float) -> tuple[float, ...]:
    return tuple(round(frac * t, 6) for t in limits)


_IIWA_LIMITS = (320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0)
_PANDA_LIMITS = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
_UR5E_LIMITS = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
_PHI1 = (0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489)
_PHI2 = (5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336)
_PHI3 = (0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526)


def _assumed_coulomb(
    reflected_inertia: tuple[float, ...], viscous: tuple[float, ...], limits: tuple[float, ...], sources: str
) -> DriveSpec:
    """A drive whose maker publishes no friction: symmetric Coulomb friction assumed 1 % of each
    joint's torque limit, smoothed over w = 0.02 rad/s."""
    n = len(limits)
    return DriveSpec(
        reflected_inertia=reflected_inertia,
        viscous=viscous,
        coulomb=_pct(limits, 0.01),
        coulomb_width=(0.02,) * n,
        coulomb_offset=(0.0,) * n,
        effort_limit=limits,
        sources=sources,
    )


DRIVES: dict[str, DriveSpec] = {
    "iiwa": _assumed_coulomb(
        tuple(
            round(r * g * g, 6) for r, g in zip((1.321e-4,) * 5 + (4.54e-5,) * 2, (160, 160, 160, 160, 100, 160, 160))
        ),
        (0.5,) * 7,
        _IIWA_LIMITS,
        "rotor inertia and gear ratios of Drake's iiwa 14 description; viscous 0.5 N m s/rad of "
        "Drake's iiwa 14 URDFs; Coulomb assumed 1 % of the torque limit (KUKA publishes none); KUKA's torque limits",
    ),
    "panda": DriveSpec(
        reflected_inertia=(0.605721456, 0.605721456, 0.462474144, 0.462474144, 0.205544064, 0.205544064, 0.205544064),
        viscous=(0.0,) * 7,
        coulomb=tuple(p / 2.0 for p in _PHI1),
        coulomb_width=tuple(2.0 / p for p in _PHI2),
        coulomb_offset=_PHI3,
        effort_limit=_PANDA_LIMITS,
        sources="Franka's FR3 reflected inertias (Drake's franka_description README); friction identified by "
        "Gaz et al., IEEE RA-L 2019; Franka's torque limits",
    ),
    "ur5e": _assumed_coulomb(
        (0.1,) * 6,
        (0.0,) * 6,
        _UR5E_LIMITS,
        "armature 0.1 kg m^2 of MuJoCo Menagerie's UR5e (UR publishes no rotor inertia); Coulomb assumed "
        "1 % of the torque limit, no viscous term (UR publishes no friction); UR's max joint torques",
    ),
}

_UR_GAIN = 600.0

INTERFACES: dict[str, InterfaceSpec] = {
    "iiwa": InterfaceSpec(
        name="FRI position commands (5 ms) into InverseDynamicsController, position + torque",
        kind="position",
        rate_hz=200.0,
        kp=100.0,
        kd=2.0 * math.sqrt(100.0),
        torque_feedforward=True,
        contact_feedforward=True,
    ),
    "panda": InterfaceSpec(
        name="libfranka joint-impedance torque control (1 kHz)",
        kind="impedance",
        rate_hz=1000.0,
        stiffness=(600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0),
        damping=(50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0),
        torque_feedforward=True,
        compensates_friction=False,
        contact_feedforward=True,
    ),
    "ur5e": InterfaceSpec(
        name="servoj position streaming (500 Hz) into a model-based joint PD",
        kind="position",
        rate_hz=500.0,
        kp=_UR_GAIN**2 / 4.0,
        kd=_UR_GAIN,
        torque_feedforward=False,
        extra=(("servoj_gain", _UR_GAIN), ("servoj_lookahead_s", 0.03)),
    ),
}


def drive_for(robot: str) -> DriveSpec:
    """The :class:`DriveSpec` of robot ``robot`` (KeyError for an unknown name)."""
    return DRIVES[robot]


def interface_for(robot: str) -> InterfaceSpec:
    """The :class:`InterfaceSpec` of robot ``robot`` (KeyError for an unknown name)."""
    return INTERFACES[robot]
