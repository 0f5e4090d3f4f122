"""The pen-down press: the commanded joint positions that push the pen into the paper.

Split out of :mod:`robots.simulate`. :class:`PenPress` works on the controller's plant (the
rigid pen, no table): the pen tip's forward kinematics, the joint direction that moves tip and
flange along the paper's inward normal, and :meth:`PenPress.commands`, the plan with the
hover/swoop press (:func:`robots.control_commands.swoop_offset`) or the older ramp from rest
(:func:`robots.control_commands.press_profile`) added at every pen-down run. See
:mod:`robots.simulate` for the design and :class:`robots.sim_settings.SimSettings` for the
figures.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import Context
from scipy.interpolate import CubicSpline

from robots.control_commands import press_profile, press_timing, swoop_offset, swoop_support
from robots.measure import runs
from robots.pen_lift import LiftTiming, lift_force, lift_timing, press_offset, pressing_force
from robots.registry import RobotSpec
from robots.scene import Scene
from robots.sim_settings import SimSettings

__all__ = ["PenPress"]


# Press timing (see Simulator.commands): commanded penetration at the first and last pen-down
# samples, and the most allowed at the pen-up samples around them, in units of the ink
# threshold's penetration ``ink_force_n / stiffness``.
# On release the tip separates from the paper, Hunt-Crossley dissipation lowers the force below
# k x, and the arm lags its command upward: the pen-up samples after a stroke may be commanded
# up to the threshold's penetration itself (0.6 of it before a stroke, where the approach speed
# adds force).
_TOUCH_TARGET = 2.0
_TOUCH_QUIET = 0.6
_RELEASE_TARGET = 3.0
_RELEASE_QUIET = 1.0
# Pen lift (robots.pen_lift): where the contact force is to pass the ink threshold, in steps
# before the first pen-down sample and after the last one; the arm's press is complete this long
# before the release and starts back this long after the nib is retracted (s).
_TOUCH_LOG = 1.5
_RELEASE_LOG = -0.5
_LIFT_MARGIN_S = 0.005


class PenPress:
    """The press commands of one robot, on the controller's plant.

    Parameters
    ----------
    spec : RobotSpec
    settings : SimSettings
    ctrl_scene : Scene
        The controller's plant (rigid pen; finalized).
    ctx : Context
        A context of ``ctrl_scene.plant`` (its positions are overwritten by every call).
    """

    def __init__(self, spec: RobotSpec, settings: SimSettings, ctrl_scene: Scene, ctx: Context) -> None:
        self.spec = spec
        self.settings = settings
        self._scene = ctrl_scene
        self._ctx = ctx
        self._normal = np.asarray(spec.writing_area.normal, float)
        # Tip and pen top (flange) in the tip frame (z along the pen, away from the flange).
        self._p_T = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, -spec.pen.length_m]])
        h = settings.holder
        self.lift: LiftTiming | None = None
        if h is not None and h.has_lift:
            self.lift = lift_timing(h, settings.contact, settings.pen_down_depth_m, settings.ink_force_n)

    def _lift_events(self, pen: np.ndarray, times: np.ndarray) -> tuple[list[float], list[float]]:
        """When the solenoid starts to let the nib go and to pull it back (s), per pen-down run:
        so that the contact force passes the ink threshold midway between the two samples before
        the first pen-down one (the force logged at a step is that of the state a step before)
        and falls below it half a step after the last one."""
        assert self.lift is not None
        dt = self.settings.time_step_s
        pieces = runs(pen)
        release = [float(times[a]) - _TOUCH_LOG * dt - self.lift.touch_s for a, _ in pieces]
        pull = [float(times[b - 1]) + _RELEASE_LOG * dt - self.lift.release_s for _, b in pieces]
        return release, pull

    def lift_forces(self, pen: np.ndarray, times: np.ndarray) -> np.ndarray | None:
        """The pen lift's solenoid force (S,) N at ``times`` (None without a pen lift)."""
        if self.lift is None:
            return None
        assert self.settings.holder is not None
        release, pull = self._lift_events(pen, times)
        return lift_force(times, self.settings.holder, release, pull)

    def contact_torques(self, q: np.ndarray, pen: np.ndarray) -> np.ndarray:
        """The writing force's feed-forward torque (S, n) N m: ``-J_tip(q)^T n F`` at the pen-down
        samples (``F``: :func:`robots.pen_lift.pressing_force` of the settings' holder and depth;
        ``n``: the paper normal), 0 elsewhere. ``q`` (S, n) rad: the commanded positions."""
        s = self.settings
        out = np.zeros_like(q)
        if s.holder is None:
            return out
        force = pressing_force(s.holder, s.contact, s.pen_down_depth_m)
        plant, ctx = self._scene.plant, self._ctx
        world, tip = plant.world_frame(), self._scene.pen_tip_frame
        for a, b in runs(pen):
            for k in range(a, b):
                plant.SetPositions(ctx, q[k])
                J = plant.CalcJacobianTranslationalVelocity(
                    ctx, JacobianWrtVariable.kQDot, tip, np.zeros(3), world, world
                )
                out[k] = -force * (J.T @ self._normal)
        return out

    def _lift_commands(self, q: np.ndarray, pen: np.ndarray, times: np.ndarray) -> np.ndarray:
        """The arm pressed ``pen_down_depth_m`` into the paper from before the nib's release to
        after it is retracted again (:func:`robots.pen_lift.press_offset`), along
        :meth:`press_direction`."""
        assert self.lift is not None
        s = self.settings
        release, pull = self._lift_events(pen, times)
        pieces = runs(pen)
        q_cmd = q.copy()
        lead = max(float(times[a]) - t for (a, _), t in zip(pieces, release)) + _LIFT_MARGIN_S
        lag = max(t - float(times[b - 1]) for (_, b), t in zip(pieces, pull)) + self.lift.settle_s + _LIFT_MARGIN_S
        o = press_offset(times, pen, s.pen_down_depth_m, s.lift_press_ramp_s, lead, lag)
        for lo, hi in runs(o > 0.0):
            lo, hi = max(0, lo - 1), min(len(times), hi + 1)
            q_cmd[lo:hi] += o[lo:hi, None] * self.press_directions(q, times, lo, hi)
        return q_cmd

    def tip_positions(self, q: np.ndarray) -> np.ndarray:
        """Pen-tip positions (S, 3) (m, world) of joint positions ``q`` (S, n) by Drake FK."""
        q = np.atleast_2d(np.asarray(q, float))
        plant, ctx = self._scene.plant, self._ctx
        frame, world = self._scene.pen_tip_frame, plant.world_frame()
        zero = np.zeros((3, 1))
        out = np.empty((len(q), 3))
        for i, qi in enumerate(q):
            plant.SetPositions(ctx, qi)
            out[i] = plant.CalcPointsPositions(ctx, frame, zero, world)[:, 0]
        return out

    def press_direction(self, q: np.ndarray) -> np.ndarray:
        """Joint direction (n,) that moves tip and flange by -n (1 m each), at joints q (n,)."""
        plant, ctx = self._scene.plant, self._ctx
        plant.SetPositions(ctx, q)
        J = plant.CalcJacobianTranslationalVelocity(
            ctx,
            JacobianWrtVariable.kQDot,
            self._scene.pen_tip_frame,
            self._p_T,
            plant.world_frame(),
            plant.world_frame(),
        )
        e = np.concatenate([-self._normal, -self._normal])
        return J.T @ np.linalg.solve(J @ J.T + 1e-10 * np.eye(6), e)

    def commands(self, q: np.ndarray, pen: np.ndarray, times: np.ndarray) -> np.ndarray:
        """The commanded positions: the plan pressed ``pen_down_depth_m`` into the paper.

        With ``hover_m`` > 0 (default) each pen-down run gets :func:`swoop_offset`: the command
        rises ``hover_m`` above the plan, then comes down through the paper at speed, reaching
        twice the ink threshold's penetration (``ink_force_n / stiffness``) at the first
        pen-down sample and leaving it from three times it at the last one, so the touch and the
        release fall on the plan's pen events even when the arm is a fraction of a millimetre off
        along the normal. With ``hover_m`` = 0 the older ramp from rest, :meth:`_ramp_commands`.
        The offset moves tip and flange along ``-n`` (:meth:`press_direction`).

        Parameters
        ----------
        q : np.ndarray
            (S, n) planned positions (rad) at ``times``.
        pen : np.ndarray
            (S,) bool, the plan's pen flag at ``times``.
        times : np.ndarray
            (S,) uniform sample times (s).

        Returns
        -------
        np.ndarray
            (S, n) commanded positions (rad).
        """
        s = self.settings
        if self.lift is not None:
            return self._lift_commands(q, pen, times) if len(runs(pen)) else q.copy()
        if s.pen_down_depth_m <= 0.0 or s.hover_m <= 0.0:
            return self._ramp_commands(q, pen, times)
        q_cmd = q.copy()
        x_th = s.ink_force_n / s.contact.point_stiffness
        dt, S = s.time_step_s, len(times)
        h = s.holder
        # A nib rising faster than 1 / dissipation lets go at once (Hunt-Crossley): when the holder
        # reaches its stop, at the paper penetration of the preload and the slider's weight.
        x_off = x_th + (0.0 if h is None else (h.preload_n + 9.81 * h.slider_mass_kg) / s.contact.point_stiffness)
        pieces = runs(pen)
        spans = [swoop_support(times[a], times[b - 1], s.press_ramp_s, s.hover_ramp_s) for a, b in pieces]
        # Strokes whose hover phases would overlap stay at the hover between them.
        joined = [spans[k][1] > spans[k + 1][0] for k in range(len(spans) - 1)] + [False]
        ends = [sp[1] for sp in spans]  # where the chain of joined strokes from k ends
        for k in range(len(spans) - 2, -1, -1):
            if joined[k]:
                ends[k] = ends[k + 1]
        for k, (a, b) in enumerate(pieces):
            rise, back = not (k > 0 and joined[k - 1]), not joined[k]
            t0, t1 = spans[k][0], ends[k]
            lo, hi = max(0, int(math.floor(t0 / dt))), min(S, int(math.ceil(t1 / dt)) + 1)
            # The force logged at a step is that of the state one step before, so the commanded
            # tip passes the ink threshold's penetration x_th midway between the two samples
            # before the first pen-down one; on the way up it passes x_off half a step after the
            # last pen-down sample (measured with the ideal controller: the nib lets go about a
            # step before the holder's static estimate).
            o = swoop_offset(
                times[lo:hi],
                times[a] - 1.5 * dt,
                times[b - 1] + 0.5 * dt,
                s.pen_down_depth_m,
                s.hover_m,
                s.press_ramp_s,
                s.hover_ramp_s,
                x_th,
                x_off,
                rise=rise,
                back=back,
            )
            q_cmd[lo:hi] += o[:, None] * self.press_directions(q, times, lo, hi)
        return q_cmd

    def press_directions(self, q: np.ndarray, times: np.ndarray, lo: int, hi: int) -> np.ndarray:
        """:meth:`press_direction` at samples ``lo:hi`` (every 5th, cubic spline between)."""
        idx = np.unique(np.r_[np.arange(lo, hi, 5), hi - 1])
        U = np.array([self.press_direction(q[k]) for k in idx])
        return CubicSpline(times[idx], U, axis=0)(times[lo:hi]) if len(idx) >= 2 else np.repeat(U, hi - lo, axis=0)

    def _ramp_commands(self, q: np.ndarray, pen: np.ndarray, times: np.ndarray) -> np.ndarray:
        """The press as a ramp from rest (``hover_m`` = 0; the rigid pen's method).

        For each pen-down run of samples the press ramp :func:`press_profile` starts a lead
        ``d_in`` before the first pen-down sample and ends a lag ``d_out`` after the last one,
        chosen (:func:`press_timing`) so that the commanded penetration is already twice the ink
        threshold's (``ink_force_n / stiffness``) at the first pen-down sample and three times
        it at the last one (as far as the ramp's slope allows), but at most 0.6 times it at the
        pen-up samples before a stroke and 1.0 times it after one (on release, dissipation and
        the arm's upward lag lower the force). The planned tip's own height above the paper at
        those pen-up samples (it is still landing, or already rising) is taken into account.
        """
        s = self.settings
        q_cmd = q.copy()
        depth = s.pen_down_depth_m
        if depth <= 0.0:
            return q_cmd
        dt = s.time_step_s
        S = len(times)
        x_th = s.ink_force_n / s.contact.point_stiffness
        n_look = int(math.ceil(s.press_ramp_s / dt)) + 1
        area = self.spec.writing_area
        for a, b in runs(pen):
            before = np.arange(a - 1, max(a - 1 - n_look, -1), -1)  # a-1, a-2, ... (nearest first)
            after = np.arange(b, min(b + n_look, S))
            h_before = (self.tip_positions(q[before]) - area.centre) @ area.normal if len(before) else np.zeros(0)
            h_after = (self.tip_positions(q[after]) - area.centre) @ area.normal if len(after) else np.zeros(0)
            d_in = press_timing(h_before, depth, s.press_ramp_s, _TOUCH_TARGET * x_th, _TOUCH_QUIET * x_th, dt)
            d_out = press_timing(h_after, depth, s.press_ramp_s, _RELEASE_TARGET * x_th, _RELEASE_QUIET * x_th, dt)
            t_start, t_end = times[a] - d_in, times[b - 1] + d_out
            lo = max(0, a - int(math.ceil(d_in / dt - 1e-9)))
            hi = min(S, b + int(math.ceil(d_out / dt - 1e-9)))
            r = press_profile(times[lo:hi], t_start, t_end, s.press_ramp_s)[0]
            q_cmd[lo:hi] += depth * r[:, None] * self.press_directions(q, times, lo, hi)
        return q_cmd
