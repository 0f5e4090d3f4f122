"""The pen lift (robots.pen_lift): the nib's timing model, the solenoid's force, the arm's press."""

from __future__ import annotations

import numpy as np
import pytest

from robots.pen_lift import lift_force, lift_timing, press_offset, retracted_compression
from robots.scene import ContactSettings, PenHolder


def test_retraction_balances_spring_preload_and_weight():
    h = PenHolder()
    x = retracted_compression(h)
    assert h.lift_force_n == pytest.approx(h.preload_n + h.stiffness_n_per_m * x + 9.81 * h.slider_mass_kg)
    assert x == pytest.approx(7.07e-3, abs=1e-5) and x < h.travel_m  # short of the back stop
    assert retracted_compression(PenHolder(lift_force_n=0.0)) == 0.0
    assert h.has_lift and not PenHolder(lift_force_n=0.0).has_lift


def test_lift_timing_of_the_default_holder():
    # Measured on the 10 us model (3 mm press, 0.05 N threshold): touch 6.68 ms after the
    # release starts (the nib falls 4.1 mm), release 1.28 ms after the pull starts (the
    # solenoid's force overtakes the spring's within its 2 ms switch), settled after 9.75 ms.
    t = lift_timing(PenHolder(), ContactSettings(), 0.003, 0.05)
    assert t.touch_s == pytest.approx(6.68e-3, abs=0.2e-3)
    assert t.release_s == pytest.approx(1.28e-3, abs=0.2e-3)
    assert t.release_s < PenHolder().lift_switch_s < t.settle_s < 0.02
    # A deeper press leaves the nib less to fall: it touches sooner.
    assert lift_timing(PenHolder(), ContactSettings(), 0.0045, 0.05).touch_s < t.touch_s


def test_lift_that_does_not_clear_the_paper_is_refused():
    with pytest.raises(ValueError, match="does not clear the paper"):
        lift_timing(PenHolder(lift_force_n=1.0), ContactSettings(), 0.003, 0.05)
    with pytest.raises(ValueError, match="must be non-negative"):
        PenHolder(lift_force_n=-1.0)


def test_solenoid_force_is_off_exactly_while_the_nib_is_let_go():
    h = PenHolder()
    t = np.arange(0.0, 0.2, 1e-4)
    f = lift_force(t, h, [0.04], [0.09])
    assert np.all(f[t <= 0.04] == h.lift_force_n) and np.all(f[t >= 0.09 + h.lift_switch_s] == h.lift_force_n)
    assert np.all(f[(t >= 0.04 + h.lift_switch_s) & (t <= 0.09)] == 0.0)
    mid = np.argmin(np.abs(t - (0.04 + 0.5 * h.lift_switch_s)))
    assert f[mid] == pytest.approx(0.5 * h.lift_force_n)  # a linear switch


def test_press_offset_is_full_around_each_stroke_and_never_doubles():
    dt = 1e-3
    t = np.arange(0.0, 1.0, dt)
    pen = np.zeros_like(t, bool)
    pen[300:400] = pen[430:500] = True  # two strokes 30 ms apart: their presses overlap
    o = press_offset(t, pen, 3e-3, 0.1, 0.02, 0.03)
    assert np.all(o[280:530] == pytest.approx(3e-3))  # full from 20 ms before to 30 ms after
    assert o.max() == pytest.approx(3e-3)  # the overlap takes the larger press, not the sum
    assert np.all(o[:180] == 0.0) and np.all(o[630:] == 0.0)
    assert np.all(np.diff(o[150:280]) >= -1e-15)  # a monotone quintic ramp in
