"""The pen lift: a solenoid in the spring-loaded holder that retracts the nib while the pen is up.

A pen plotter does not touch the paper with its carriage: the carriage moves in the plane and a
pen-lift (a solenoid or a servo) drops the pen onto the paper and lifts it off. On an arm the
same mechanism takes the arm's tracking error along the paper normal out of the touch and the
release: the arm presses the holder ``depth`` into the paper with the nib retracted, and the
contact begins and ends when the solenoid lets the nib go and pulls it back, on the nib's own
(8 g, milliseconds) dynamics instead of on the arm's lag along the normal.

Model (:class:`robots.scene.PenHolder` ``lift_force_n > 0``): a force along the holder's joint
that compresses the spring (pulls the nib towards the flange), ``lift_force_n`` while the pen is
up, 0 while it is down, switched linearly over ``lift_switch_s`` (a solenoid's response time).
Retracted, the nib rests at the compression ``(F - preload - m g) / k``.

:func:`lift_timing` finds, on a one-dimensional model of the nib (the arm held exactly at its
command, the holder's spring, preload and damping, the nib's weight, Hunt-Crossley contact with
the paper, integrated at 10 us), how long after the solenoid starts to let go the contact force
passes the ink threshold, and how long after it starts to pull it falls below it again; the
simulator starts each switch that much before the planned pen event. Units: s, m, N.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robots.control_commands import press_profile
from robots.measure import runs
from robots.scene import ContactSettings, PenHolder

__all__ = ["LiftTiming", "lift_timing", "lift_force", "press_offset", "pressing_force", "retracted_compression"]

_G = 9.81


def retracted_compression(holder: PenHolder) -> float:
    """Compression (m) at which the solenoid's pull balances the spring and the nib's weight."""
    return max(0.0, (holder.lift_force_n - holder.preload_n - holder.slider_mass_kg * _G) / holder.stiffness_n_per_m)


def pressing_force(holder: PenHolder, contact: ContactSettings, depth_m: float) -> float:
    """The nib's steady writing force (N) with the arm exactly ``depth_m`` into the paper: the
    spring (with its preload) and the nib's weight against the paper, in series,
    ``(preload + k d + m g) / (1 + k / k_paper)``."""
    k = holder.stiffness_n_per_m
    return (holder.preload_n + k * depth_m + holder.slider_mass_kg * _G) / (1.0 + k / contact.point_stiffness)


@dataclass(frozen=True)
class LiftTiming:
    """How the nib answers the solenoid (s), from :func:`lift_timing`.

    Attributes
    ----------
    touch_s : float
        From the start of the release to the contact force passing the ink threshold.
    release_s : float
        From the start of the pull to the contact force falling below the threshold.
    settle_s : float
        From the start of the pull until the nib is back within 5 % of its retraction.
    """

    touch_s: float
    release_s: float
    settle_s: float


def _nib_force(z: float, w: float, depth: float, holder: PenHolder, contact: ContactSettings, lift: float):
    """Net upward force on the nib (N) and the paper's contact force (N) at nib height ``z`` (m
    above the paper) and speed ``w`` (m/s), the arm's rigid tip ``depth`` below the paper."""
    x = z + depth  # compression
    spring = holder.preload_n + holder.stiffness_n_per_m * x if x > 0.0 else 0.0
    fc = 0.0
    if z < 0.0:
        fc = max(0.0, contact.point_stiffness * (-z) * (1.0 + contact.hunt_crossley_dissipation * (-w)))
    net = -spring - holder.damping_n_s_per_m * w - holder.slider_mass_kg * _G + lift + fc
    return net, fc


def lift_timing(
    holder: PenHolder, contact: ContactSettings, depth_m: float, ink_force_n: float, step_s: float = 1.0e-5
) -> LiftTiming:
    """The nib's touch, release and settling times after a switch of the solenoid (see the module).

    Raises
    ------
    ValueError
        The retracted nib would not clear the paper, or the released one would not reach it
        within 50 ms.
    """
    F, sw, m = holder.lift_force_n, holder.lift_switch_s, holder.slider_mass_kg
    x_r = retracted_compression(holder)
    if x_r <= depth_m:
        raise ValueError(f"the retracted nib ({x_r * 1e3:.2f} mm) does not clear the paper at {depth_m * 1e3:.2f} mm")
    n_max = int(round(0.05 / step_s))

    def run(z: float, w: float, force_at, done) -> tuple[float, float, float]:
        for i in range(n_max):
            t = i * step_s
            net, fc = _nib_force(z, w, depth_m, holder, contact, force_at(t))
            if done(t, z, fc):
                return t, z, w
            w += step_s * net / m
            z += step_s * w
        raise ValueError("the pen lift's nib did not settle within 50 ms")

    def ramp(t: float, up: bool) -> float:
        s = min(max(t / sw, 0.0), 1.0) if sw > 0 else 1.0
        return F * (s if up else 1.0 - s)

    t_touch, _, _ = run(x_r - depth_m, 0.0, lambda t: ramp(t, False), lambda t, z, fc: fc > ink_force_n)
    # the pressed equilibrium (solenoid off) before the pull
    z_p = -(holder.preload_n + holder.stiffness_n_per_m * depth_m + m * _G) / (
        contact.point_stiffness + holder.stiffness_n_per_m
    )
    t_release, z1, w1 = run(z_p, 0.0, lambda t: ramp(t, True), lambda t, z, fc: fc < ink_force_n)
    t_settle, _, _ = run(
        z1,
        w1,
        lambda t: ramp(t + t_release, True),
        lambda t, z, fc: t + t_release > sw and abs(z + depth_m - x_r) < 0.05 * x_r,
    )
    return LiftTiming(touch_s=t_touch, release_s=t_release, settle_s=t_release + t_settle)


def lift_force(times: np.ndarray, holder: PenHolder, release_at: list[float], pull_at: list[float]) -> np.ndarray:
    """The solenoid's force (S,) N at ``times``: ``lift_force_n`` while the pen is up, switched off
    linearly over ``lift_switch_s`` from each ``release_at`` and on again from each ``pull_at``."""
    F, sw = holder.lift_force_n, max(holder.lift_switch_s, 1e-12)
    off = np.zeros(len(times))
    for t0, t1 in zip(release_at, pull_at):
        down = np.clip((times - t0) / sw, 0.0, 1.0)
        up = np.clip((times - t1) / sw, 0.0, 1.0)
        off = np.maximum(off, down - up)
    return F * (1.0 - off)


def press_offset(
    times: np.ndarray, pen: np.ndarray, depth: float, ramp_s: float, lead_s: float, lag_s: float
) -> np.ndarray:
    """The arm's commanded press (S,) m into the paper: for each pen-down run a quintic ramp to
    ``depth`` that is done ``lead_s`` before its first sample and starts back ``lag_s`` after its
    last one (the nib retracted meanwhile); overlapping runs take the larger press."""
    out = np.zeros(len(times))
    for a, b in runs(pen):
        r = press_profile(times, times[a] - lead_s - ramp_s, times[b - 1] + lag_s + ramp_s, ramp_s)[0]
        out = np.maximum(out, depth * r)
    return out
