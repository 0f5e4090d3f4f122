"""Jerk-limited retiming: the filter's algebra, property tests on random and degenerate paths,
the exact jerk-limited hop (Ruckig) for comparison, bad settings."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import quad

from planners.errors import LimitsError
from planners.jerk import JerkSettings, filter_law, straight_law, time_scaled
from planners.retime import RetimeSettings, retime
from planners.trajectory import TimedPiece, check_limits
from robots.registry import get_robot

FREE = RetimeSettings(jerk_limit=False)


def _random_law(rng):
    """A random rest-to-rest constant-acceleration law (t, s, sd, sdd)."""
    n = 12
    sd = np.r_[0.0, rng.uniform(0.05, 0.3, n - 2), 0.0]
    s = np.r_[0.0, np.cumsum(rng.uniform(1e-3, 5e-3, n - 1))]
    t = np.r_[0.0, np.cumsum(2.0 * np.diff(s) / (sd[:-1] + sd[1:]))]
    sdd = np.diff(sd) / np.diff(t)
    return t, s, sd, sdd


def _law_at(t, s, sd, sdd, x):
    """The constant-acceleration law held at rest outside [0, T], at x (scalar)."""
    if x <= 0:
        return s[0]
    if x >= t[-1]:
        return s[-1]
    i = np.searchsorted(t, x, side="right") - 1
    tau = x - t[i]
    return s[i] + sd[i] * tau + 0.5 * sdd[i] * tau * tau


def test_filter_is_the_exact_moving_average_and_c2():
    rng = np.random.default_rng(0)
    t, s, sd, sdd = _random_law(rng)
    w = 0.004
    law = filter_law(t, s, sd, sdd, w)
    piece = TimedPiece(0.0, law.t, law.s, law.sd, law.sdd, None, False, law.sddd)  # path unused by law()
    assert law.duration == pytest.approx(t[-1] + w)
    # Against the definition f(u) = (1/w) int_{u-w}^{u} s: numerical quadrature at random times.
    for u in rng.uniform(0.0, law.duration, 15):
        want = quad(lambda x: _law_at(t, s, sd, sdd, x), u - w, u, points=list(t[(t > u - w) & (t < u)]))[0] / w
        assert piece.law(np.array([u]))[0][0] == pytest.approx(want, abs=1e-12)
    # Rest with zero acceleration at both ends, the whole path covered, s monotone.
    ls, lsd, lsdd, _ = piece.law(np.array([0.0, law.duration]))
    np.testing.assert_allclose(ls, [s[0], s[-1]], atol=1e-15)
    np.testing.assert_allclose(lsd, 0.0, atol=1e-12)
    np.testing.assert_allclose(lsdd, 0.0, atol=1e-9)
    dense = piece.law(np.linspace(0.0, law.duration, 20001))
    assert np.all(np.diff(dense[0]) >= -1e-15) and np.all(dense[1] >= 0.0)
    # C2: speed and acceleration continuous at every knot (1 ns either side).
    eps = 1e-9
    a = piece.law(law.t[1:-1] - eps)
    b = piece.law(law.t[1:-1] + eps)
    np.testing.assert_allclose(a[1], b[1], rtol=0, atol=3 * eps * np.abs(law.sdd).max())
    np.testing.assert_allclose(a[2], b[2], rtol=0, atol=3 * eps * np.abs(law.sddd).max())
    # The path jerk is bounded by the largest jump of sdd within a window, over w.
    jumps = np.abs(np.diff(np.r_[0.0, sdd, 0.0]))
    assert np.max(np.abs(law.sddd)) <= 2.0 * np.max(np.abs(np.r_[sdd])) / w + 1e-9
    assert np.max(np.abs(law.sddd)) >= np.max(jumps) / w * 0.5

    # Exactly: on every interval the path jerk is (sdd(u) - sdd(u - w)) / w, sdd 0 outside [0, T).
    def acc_at(x):
        inside = (x >= 0.0) & (x < t[-1])
        return np.where(inside, sdd[np.clip(np.searchsorted(t, x, side="right") - 1, 0, len(sdd) - 1)], 0.0)

    mid = 0.5 * (law.t[:-1] + law.t[1:])
    np.testing.assert_allclose(
        law.sddd, (acc_at(mid) - acc_at(mid - w)) / w, rtol=1e-9, atol=1e-9 * np.abs(sdd).max() / w
    )
    # Time stretch: speeds / k, accelerations / k^2, jerks / k^3.
    k = 1.3
    st = time_scaled(law, k)
    np.testing.assert_allclose(
        [st.sd.max(), np.abs(st.sdd).max(), np.abs(st.sddd).max()],
        [law.sd.max() / k, np.abs(law.sdd).max() / k**2, np.abs(law.sddd).max() / k**3],
    )


def _check_jerk_limited(traj, spec, rate=1000.0):
    """Every limit within 1.005x at ``rate`` and at every knot / breakpoint time; each piece starts
    and ends at rest with zero acceleration."""
    lc = check_limits(traj, spec, rate_hz=rate)
    assert lc.jerk_enforced and lc.within(1.005), lc
    tt = traj.check_times()
    _, qd, qdd = traj.sample(tt)
    assert np.max(np.abs(qd) / spec.v_max) <= 1.005 and np.max(np.abs(qdd) / spec.a_max) <= 1.005
    assert np.max(np.abs(traj.sample_jerk(tt)) / spec.j_max) <= 1.005
    for p in traj.pieces:
        _, qd, qdd = p.evaluate(np.array([0.0, p.duration]))
        np.testing.assert_allclose(qd, 0.0, atol=1e-9)
        np.testing.assert_allclose(qdd, 0.0, atol=1e-6)
    return lc


@pytest.mark.parametrize("seed", [21])
def test_random_paths_every_limit_jerk_included(planner, make_random_plan, seed):
    spec = planner.spec
    jp = planner.solver.solve(make_random_plan(planner, np.random.default_rng(seed)))
    traj = retime(jp, spec)
    free = retime(jp, spec, settings=FREE)
    assert traj.jerk_limited and not free.jerk_limited
    _check_jerk_limited(traj, spec, rate=3000.0)
    # The same geometric path: the waypoints are passed, and densely the joint positions lie on
    # the jerk-free plan's spline (the same q(s) per piece, only the time law differs).
    q, _, _ = traj.sample(traj.waypoint_times)
    np.testing.assert_allclose(q, jp.q, atol=1e-9)
    for p, f in zip(traj.pieces, free.pieces):
        s = p.law(np.linspace(0.0, p.duration, 400))[0]
        np.testing.assert_allclose(p.path(s), f.path(s), atol=1e-12)
    # Duration: the jerk-free TOPP-RA plan of the same pieces, and the price of the jerk limit
    # (seed 21: 1.015-1.021x on the three arms, seeds 1-5 at most 1.036x, with the strokes'
    # smoothing spline; 1.016-1.022x and 1.043x on PCHIP strokes; the jerk-free plan's jerk by
    # finite differences passes the limit many times over).
    assert traj.jerk_free_duration == pytest.approx(free.duration, rel=5e-3)  # unrefined grid (refine_free)
    assert free.duration < traj.duration <= 1.05 * free.duration
    assert check_limits(free, spec).max_jerk_ratio > 1.5


def test_pen_tip_passes_the_planned_points(planner_for, make_random_plan):
    """The pen tip (Drake FK) at the times the jerk-limited plan passes the waypoints: on the
    planned points within 1e-6 m, as the jerk-free plan."""
    planner = planner_for("panda")
    plan = planner.plan_pen_plan(make_random_plan(planner, np.random.default_rng(4)))
    assert plan.trajectory.jerk_limited
    tip = planner.tip_positions(plan.trajectory.sample(plan.trajectory.waypoint_times)[0])
    assert np.linalg.norm(tip - plan.pen_plan.points, axis=1).max() < 1e-6


def test_straight_hop_is_a_double_s_close_to_ruckig(make_joint_path):
    """A two-waypoint move: the filtered trapezoid against Ruckig's exact time-optimal jerk-limited
    rest-to-rest profile of the same scalar path (state to state, no waypoints, offline)."""
    import ruckig  # the test extra pins it

    spec = get_robot("iiwa")
    q0 = spec.q_home
    for delta in (3e-4, 1e-2, 0.5):
        dq = delta * np.array([1.0, -0.5, 0.2, 0.0, 0.3, 0.0, 0.1])
        traj = retime(make_joint_path(spec, [q0, q0 + dq], points=[[0, 0, 0], [0.01, 0, 0]]), spec)
        _check_jerk_limited(traj, spec, rate=20000.0)
        d = np.abs(dq)
        m = d > 0
        inp = ruckig.InputParameter(1)
        inp.current_position, inp.target_position = [0.0], [1.0]  # the fraction of the move
        inp.max_velocity = [float(np.min(spec.v_max[m] / d[m]))]
        inp.max_acceleration = [float(np.min(spec.a_max[m] / d[m]))]
        inp.max_jerk = [float(np.min(spec.j_max[m] / d[m]))]
        out = ruckig.Trajectory(1)
        assert ruckig.Ruckig(1).calculate(inp, out) == ruckig.Result.Working
        assert out.duration <= traj.duration * (1 + 1e-9) <= 1.35 * out.duration


def test_degenerate_pieces(make_joint_path, tiny_moves):
    spec, path = tiny_moves  # repeated waypoints, a piece that does not move, a 1 um step
    traj = retime(path, spec)
    assert len(traj.pieces) == 1 and 0.0 < traj.duration < 0.02
    _check_jerk_limited(traj, spec, rate=100000.0)
    np.testing.assert_allclose(traj.sample([traj.duration])[0][0], path.q[-1])
    q0 = spec.q_home
    p0 = np.array([0.55, 0.0, 0.001])
    # One joint alone.
    one = q0 + np.outer(np.linspace(0, 1, 7) ** 2, np.r_[0.3, np.zeros(5)])
    traj = retime(make_joint_path(spec, one, np.outer(np.linspace(0, 1, 7) ** 2, [0.05, 0, 0]) + p0), spec)
    _check_jerk_limited(traj, spec, rate=5000.0)
    assert np.all(traj.sample(np.linspace(0, traj.duration, 50))[1][:, 1:] == 0.0)
    still = retime(make_joint_path(spec, [q0, q0, q0], [p0, p0, p0]), spec)
    assert still.duration == 0.0 and not still.pieces and not still.jerk_limited


def test_straight_law_picks_the_shortest_filtered_trapezoid():
    grid, sd, w = straight_law(1.0, 2.0, 10.0, 0.001)
    t = np.r_[0.0, np.cumsum(2.0 * np.diff(grid) / (sd[:-1] + sd[1:]))]
    total = t[-1] + w
    # Any other acceleration gives a filtered profile at least as long.
    for lam in (1.0, 0.7, 0.4):
        a = 10.0 * lam
        if a * 1.0 > 4.0:
            T = 1.0 / 2.0 + 2.0 / a
            cruise = 1.0 / 2.0 - 2.0 / a
        else:
            T, cruise = 2.0 * math.sqrt(1.0 / a), 0.0
        ww = a * 0.001 if cruise >= a * 0.001 else 2 * a * 0.001
        assert total <= T + ww + 1e-9


@pytest.mark.parametrize(
    "length, v, a, gain",
    [(1.0, 2.0, 10.0, 0.001), (0.01, 1.0, 5.0, 0.01), (0.3, 0.5, 20.0, 0.002), (1e-4, 2.0, 10.0, 0.05)],
)
def test_straight_law_is_within_1e4_of_the_best_acceleration(length, v, a, gain):
    """Against a fine sweep of the acceleration (20,001 values of lam a, lam in [1e-3, 1]): the
    chosen filtered trapezoid is at most 1e-4 longer (measured 0 to 5e-5)."""

    def filtered(acc):
        if acc * length > v * v:
            t_total, cruise = length / v + v / acc, length / v - v / acc
        else:
            t_total, cruise = 2.0 * math.sqrt(length / acc), 0.0
        return t_total + (acc * gain if cruise >= acc * gain else 2.0 * acc * gain)

    grid, sd, w = straight_law(length, v, a, gain)
    total = float(np.sum(2.0 * np.diff(grid) / (sd[:-1] + sd[1:]))) + w
    best = min(filtered(a * lam) for lam in np.geomspace(1e-3, 1.0, 20001))
    assert best <= total * (1 + 1e-6) and total <= best * (1 + 1e-4)


@pytest.mark.parametrize("j", [1e-3, 1e-2])
def test_jerk_limits_that_cannot_be_met_are_a_limits_error(make_joint_path, j):
    spec = get_robot("iiwa")
    slow = dataclasses.replace(spec, j_max=np.full(spec.dof, j))
    q = spec.q_home + np.outer(np.linspace(0, 1, 9), np.r_[0.3, 0.2, np.zeros(5)])
    with pytest.raises(LimitsError) as err:
        retime(make_joint_path(slow, q, np.outer(np.linspace(0, 1, 9), [0.05, 0, 0])), slow)
    assert err.value.exit_code == 3 and "jerk" in str(err.value)


def test_bad_jerk_settings():
    with pytest.raises(ValueError):
        JerkSettings(speed_factor=0.0)
    with pytest.raises(ValueError):
        filter_law(np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.array([0.0, 0.0]), np.array([0.0]), 0.0)
