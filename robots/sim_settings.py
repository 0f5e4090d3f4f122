"""Settings of the writing simulation (:class:`SimSettings`), split out of :mod:`robots.simulate`
(which re-exports it)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from robots.control import CONTROLLERS
from robots.scene import ContactSettings, PenHolder

__all__ = ["SimSettings"]


@dataclass(frozen=True)
class SimSettings:
    """Settings of the writing simulation (SI units).

    Attributes
    ----------
    time_step_s : float
        Step of the discrete plant and of the controller (s).
    contact : ContactSettings
        Tip-paper contact (scene defaults): combined point stiffness 5e3 N/m (a soft felt
        tip), Hunt-Crossley dissipation 20 s/m, friction 0.3 / 0.25.
    kp : float
        Position gain (1/s^2) of the inverse-dynamics controller. The controller multiplies
        the gains by the mass matrix, so the same value suits every joint and every robot:
        each joint's error obeys ``e'' + kd e' + kp e = M^-1 tau_contact``. 1e5 (natural
        frequency 316 rad/s, 50 Hz) because the writing force's friction (about 0.5 N at the
        tip) acts through the light wrists, whose stiffness is ``kp`` times their small
        inertia: measured on a 40 mm "3", the in-plane tip error while drawing is 0.12 /
        0.16 mm rms (panda / ur5e) at kp = 1e4 and 0.05 / 0.07 mm at 1e5. The sampled loop
        is still well inside its stability region at 1 kHz: with ``kp dt^2 = 0.1`` and
        ``kd dt = 0.63`` the poles of the one-step error map are real, at z = 0.82 and 0.45
        (it goes unstable near ``kd dt = 2``).
    kd : float
        Velocity gain (1/s): ``2 sqrt(kp)``, critically damped error dynamics (the fastest
        return without overshoot, so no overshoot into the paper when the pen presses).
    pen_down_depth_m : float
        How far below the paper surface the pen tip (the rigid tip frame, i.e. the nib on the
        holder's stop) is commanded while the plan has the pen down (m). 3 mm with the default
        holder and its pen lift: the nib presses with ``(preload + k d + m_slider g) / (1 + k /
        k_paper)`` = 1.22 N, and an arm whose tip stands 1.7 mm above its command along the
        normal (the iiwa's kp = 100 loop against its joint friction, measured) still presses
        with about 0.7 N. (2 mm, the depth before the pen lift, left the iiwa 0.3 mm of press.)
        With a rigid pen, ``holder=None``, 0.4 mm pressed with about 1.9 N, and the compliant
        arms' normal errors lost the contact.
    holder : PenHolder or None
        The plant's spring-loaded pen holder (:class:`robots.scene.PenHolder`: 300 N/m, 0.3 N
        preload, a 2.5 N pen-lift solenoid, :mod:`robots.pen_lift`); None for a rigid pen. The
        controllers' models do not know it. With the pen lift the contact begins and ends on the
        nib's own dynamics; without it (``lift_force_n = 0``) the arm presses through the
        hover/swoop below, which misses the 0.5 % pen-up contact aim (measured on the test "4",
        3 mm press: 3.1-5.1 % pen-up with the real interfaces, 3.3-4.0 % ideal).
    lift_press_ramp_s : float
        With the pen lift: duration of the arm's quintic press to ``pen_down_depth_m`` before
        the nib's release and of its return after the nib is retracted (s). 100 ms: peak
        acceleration ``5.77 d / ramp^2`` = 1.7 m/s^2 along the normal (60 ms, the swoop's,
        brought the Panda's shoulder to 0.92 of its torque limit on the test "4").
    press_ramp_s : float
        Without the pen lift: duration of the smooth press-in at a pen-down event and of the release at a pen-up
        event (s). Long enough that the release is slower than ``1 / dissipation`` (beyond
        which Hunt-Crossley contact lets go at once), short enough for the ramp to pass the
        ink threshold within one step of the event (see :meth:`Simulator.commands`). 60 ms for
        the 1 mm hover + 2 mm press: the quintic's peak acceleration ``5.77 (hover + depth) /
        ramp^2`` is then 4.8 m/s^2, and it crosses the paper at about 0.09 m/s. (20 ms, right
        for the rigid pen's 0.4 mm from rest, gave 43 m/s^2 with a 3 mm press and saturated the
        iiwa's shoulder; a 2 mm hover saturated the Panda's.)
    hover_m : float
        How far above the plan the command rises before it comes down through the paper, and
        after it has left it (m; :func:`robots.control_commands.swoop_offset`). 0: the press is
        a ramp from rest that crosses the paper slowly (the rigid pen's method).
    hover_ramp_s : float
        Duration of the rise to the hover and of the return from it (s).
    ink_force_n : float
        The tip inks, and counts as in contact, while the normal force exceeds this (N).
    settle_s : float
        Extra simulated time after the trajectory ends (the arm holds its last pose).
    max_joint_error_rad : float
        A joint tracking error beyond this means the run has diverged (SimulationError).
    max_joint_speed_rad_s : float
        A joint speed beyond this means the run has diverged (SimulationError).
    controller : str
        ``"real"`` (default): the arm's real interface on its nominal model
        (:mod:`robots.control_params`); ``"ideal"``: inverse dynamics with the plant's exact
        model at ``kp``, ``kd`` on 1 ms references. The plant is the same for both (rotor
        inertia, friction, pen mass, torque limits).
    model_rotor_inertia : bool
        Whether the real controller's nominal model carries the drives' reflected rotor inertia
        (True, default: the maker's dynamic model has it, e.g. Drake's iiwa description and
        Franka's published FR3 figures; the model still leaves out friction and the pen).
        False leaves it out too: then the iiwa's kp = 100 controller, which scales its gains by
        a mass matrix a third of the true one, misses the plan by centimetres (docs/results.md).
    max_saturated_fraction : float
        A run whose commanded torque exceeds a drive's limit at more than this fraction of its
        samples cannot be carried out (SimulationError, exit 3).
    """

    time_step_s: float = 1.0e-3
    contact: ContactSettings = field(default_factory=ContactSettings)
    kp: float = 1.0e5
    kd: float = 2.0 * math.sqrt(1.0e5)
    pen_down_depth_m: float = 3.0e-3
    holder: PenHolder | None = field(default_factory=PenHolder)
    lift_press_ramp_s: float = 0.1
    press_ramp_s: float = 0.06
    hover_m: float = 1.0e-3
    hover_ramp_s: float = 0.05
    ink_force_n: float = 0.05
    settle_s: float = 0.1
    max_joint_error_rad: float = 0.2
    max_joint_speed_rad_s: float = 20.0
    controller: str = "real"
    model_rotor_inertia: bool = True
    max_saturated_fraction: float = 0.01

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(f"SimSettings.controller must be one of {CONTROLLERS}, got {self.controller!r}")
        positive = {
            "time_step_s": self.time_step_s,
            "kp": self.kp,
            "kd": self.kd,
            "press_ramp_s": self.press_ramp_s,
            "lift_press_ramp_s": self.lift_press_ramp_s,
            "hover_ramp_s": self.hover_ramp_s,
            "ink_force_n": self.ink_force_n,
            "max_joint_error_rad": self.max_joint_error_rad,
            "max_joint_speed_rad_s": self.max_joint_speed_rad_s,
        }
        for name, value in positive.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"SimSettings.{name} must be a positive number, got {value!r}")
        for name in ("pen_down_depth_m", "hover_m", "settle_s", "max_saturated_fraction"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"SimSettings.{name} must be a non-negative number, got {value!r}")

    def to_dict(self) -> dict:
        c = self.contact
        return {
            "time_step_s": self.time_step_s,
            "kp": self.kp,
            "kd": self.kd,
            "pen_down_depth_m": self.pen_down_depth_m,
            "press_ramp_s": self.press_ramp_s,
            "lift_press_ramp_s": self.lift_press_ramp_s,
            "hover_m": self.hover_m,
            "hover_ramp_s": self.hover_ramp_s,
            "ink_force_n": self.ink_force_n,
            "settle_s": self.settle_s,
            "contact_stiffness_n_per_m": c.point_stiffness,
            "contact_dissipation_s_per_m": c.hunt_crossley_dissipation,
            "friction": list(c.friction),
            "controller": self.controller,
            "model_rotor_inertia": self.model_rotor_inertia,
            "max_saturated_fraction": self.max_saturated_fraction,
            "pen_holder": None if self.holder is None else self.holder.to_dict(),
        }
