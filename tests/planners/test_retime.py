"""Retiming: limits on a dense check, time-optimality, waypoints passed, degenerate pieces, tip speed.

TOPP-RA's own properties (bang-bang, time-optimal) are tested on the jerk-free plan (``FREE``);
the jerk-limited default is tested here where both share a property, and in test_jerk.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import toppra.algorithm

from planners.errors import InvalidPathError, LimitsError
from planners.retime import RetimeSettings, retime, retime_piece
from planners.trajectory import JointTrajectory, check_limits, sample_times
from robots.registry import get_robot

FREE = RetimeSettings(jerk_limit=False)


@pytest.mark.parametrize("seed", [11, 12])
def test_limits_hold_on_a_dense_check_and_the_plan_is_time_optimal(planner, make_random_plan, seed):
    spec = planner.spec
    jp = planner.solver.solve(make_random_plan(planner, np.random.default_rng(seed)))
    traj = retime(jp, spec, settings=FREE)
    for rate in (1000.0, 5000.0):
        lc = check_limits(traj, spec, rate_hz=rate)
        assert lc.max_velocity_ratio <= 1.005 and lc.max_acceleration_ratio <= 1.005, (rate, lc)
        assert lc.max_position_violation_rad == 0.0
    # Some joint is at a limit nearly all the time (bang-bang), and one limit is reached exactly.
    lc = check_limits(traj, spec)
    assert lc.saturated_fraction > 0.85
    assert max(lc.max_velocity_ratio, lc.max_acceleration_ratio) > 0.999
    # A 4 x denser TOPP-RA grid gains less than 2 %.
    dense = retime(jp, spec, settings=RetimeSettings(grid_per_interval=4 * FREE.grid_per_interval, jerk_limit=False))
    assert dense.duration <= traj.duration * 1.0001
    assert traj.duration <= 1.02 * dense.duration


@pytest.mark.parametrize("jerk_limit", [True, False])
def test_trajectory_passes_the_waypoints_and_rests_between_pieces(planner_for, make_random_plan, jerk_limit):
    planner = planner_for("panda")
    spec = planner.spec
    jp = planner.solver.solve(make_random_plan(planner, np.random.default_rng(5)))
    traj = retime(jp, spec, settings=RetimeSettings(jerk_limit=jerk_limit))
    tw = traj.waypoint_times
    assert tw.shape == (len(jp.q),) and np.all(np.diff(tw) >= 0) and tw[0] == 0.0
    assert tw[-1] == pytest.approx(traj.duration)
    q, _, _ = traj.sample(tw)
    np.testing.assert_allclose(q, jp.q, atol=1e-9)
    # Pieces start and end at rest; positions are continuous across them.
    t0 = traj.piece_start_times
    eps = 1e-9
    _, qd, _ = traj.sample(t0[1:-1])
    np.testing.assert_allclose(qd, 0.0, atol=1e-6)
    qa, _, _ = traj.sample(t0[1:-1] - eps)
    qb, _, _ = traj.sample(t0[1:-1] + eps)
    np.testing.assert_allclose(qa, qb, atol=1e-8)
    # Held at the ends.
    q_before, qd_before, _ = traj.sample([-1.0])
    q_after, qd_after, qdd_after = traj.sample([traj.duration + 1.0])
    np.testing.assert_allclose(q_before[0], jp.q[0])
    np.testing.assert_allclose(q_after[0], jp.q[-1], atol=1e-12)
    assert not qd_before.any() and not qd_after.any() and not qdd_after.any()
    # Pen flags follow the plan: down exactly while passing pen-down waypoints.
    mid = 0.5 * (tw[:-1] + tw[1:])
    seg_down = jp.pen_down[:-1] & jp.pen_down[1:]
    np.testing.assert_array_equal(traj.pen_down(mid), seg_down)


def test_straight_two_waypoint_move_is_the_exact_time_optimal_profile(make_joint_path):
    spec = get_robot("iiwa")
    q0 = spec.q_home
    for delta in (1e-3, 0.05, 1.0):  # triangle, triangle, trapezoid
        q1 = q0 + delta * np.array([1.0, -0.5, 0.2, 0.0, 0.3, 0.0, 0.1])
        traj = retime(make_joint_path(spec, [q0, q1], points=[[0, 0, 0], [0.01, 0, 0]]), spec, settings=FREE)
        d = np.abs(q1 - q0)
        v = np.min(spec.v_max[d > 0] / d[d > 0])  # fraction of the move per second
        a = np.min(spec.a_max[d > 0] / d[d > 0])
        expected = 2 * math.sqrt(1 / a) if 1 * a <= v * v else v / a + 1 / v
        assert traj.duration == pytest.approx(expected, rel=1e-9)
        lc = check_limits(traj, spec, rate_hz=10000)
        assert max(lc.max_velocity_ratio, lc.max_acceleration_ratio) == pytest.approx(1.0, abs=1e-3)


def test_retime_piece_is_the_two_waypoint_retime(make_joint_path):
    """The public one-piece retimer gives the piece that ``retime`` builds for the same move:
    the same duration (the exact time-optimal profile) and the same samples, at rest at both ends."""
    spec = get_robot("iiwa")
    q0 = spec.q_home
    q1 = q0 + 0.05 * np.array([1.0, -0.5, 0.2, 0.0, 0.3, 0.0, 0.1])
    traj = retime(make_joint_path(spec, [q0, q1], points=[[0, 0, 0], [0.01, 0, 0]]), spec, settings=FREE)
    piece = retime_piece(np.array([q0, q1]), np.array([0.0, 0.01]), spec.v_max, spec.a_max, settings=FREE)
    assert piece.duration == pytest.approx(traj.duration, rel=1e-12)
    one = JointTrajectory([piece], traj.joint_names, q0)
    t = np.linspace(0.0, traj.duration, 7)
    for a, b in zip(one.sample(t), traj.sample(t)):
        np.testing.assert_allclose(a, b, atol=1e-12)
    np.testing.assert_allclose(one.sample([0.0, piece.duration])[1], 0.0, atol=1e-9)


def test_zero_length_and_tiny_moves(make_joint_path, tiny_moves):
    spec, path = tiny_moves  # repeated waypoints, a piece that does not move at all, a 1 um step
    q, q0, p0 = path.q, spec.q_home, path.points[0]
    traj = retime(path, spec, settings=FREE)
    assert len(traj.pieces) == 1
    assert 0.0 < traj.duration < 0.01
    lc = check_limits(traj, spec, rate_hz=100000)
    assert lc.max_velocity_ratio <= 1.0 + 1e-9 and lc.max_acceleration_ratio <= 1.0 + 1e-9
    np.testing.assert_allclose(traj.sample([traj.duration])[0][0], q[-1])
    # Nothing moves: an empty trajectory that holds the pose.
    still = retime(make_joint_path(spec, [q0, q0, q0], [p0, p0, p0]), spec)
    assert still.duration == 0.0 and not still.pieces
    qs, qds, _ = still.sample(np.linspace(0, 1, 5))
    np.testing.assert_allclose(qs, np.tile(q0, (5, 1)))
    assert not qds.any() and not still.pen_down([0.0]).any()
    assert check_limits(still, spec).saturated_fraction == 0.0


def test_tip_speed_limit_is_met_and_reached(planner_for, make_random_plan):
    planner = planner_for("iiwa")
    v = 0.03
    plan = planner.plan_pen_plan(make_random_plan(planner, np.random.default_rng(3)), tip_speed_limit=v)
    assert plan.limits.max_tip_speed_ratio <= 1.005
    assert plan.limits.max_tip_speed_ratio > 0.999
    assert plan.limits.within()
    free = planner.plan_pen_plan(plan.pen_plan)
    assert plan.trajectory.duration > free.trajectory.duration
    # Measured independently: finite differences of Drake FK at 2 kHz.
    t = sample_times(plan.trajectory.duration, 2000)
    p = planner.tip_positions(plan.trajectory.sample(t)[0])
    assert (np.linalg.norm(np.diff(p, axis=0), axis=1) * 2000).max() <= 1.005 * v


def test_toppra_failure_is_a_limits_error(monkeypatch, planner_for):
    planner = planner_for("iiwa")
    spec = planner.spec
    c = np.asarray(spec.writing_area.centre)
    pts = c + np.column_stack([np.linspace(0, 0.01, 10), np.zeros(10), np.full(10, 0.01)])
    from planners.pen_plan import PenPlan

    jp = planner.solver.solve(PenPlan.from_points(pts))
    monkeypatch.setattr(toppra.algorithm.TOPPRA, "compute_parameterization", lambda self, a, b: (None, None, None))
    with pytest.raises(LimitsError) as err:
        retime(jp, spec, settings=RetimeSettings(solver="toppra"))
    assert err.value.exit_code == 3


@pytest.mark.parametrize("v", [0.0, -1.0, float("nan")])
def test_bad_tip_speed_limit(make_joint_path, v):
    spec = get_robot("iiwa")
    with pytest.raises(InvalidPathError):
        retime(make_joint_path(spec, [spec.q_home, spec.q_home + 0.1]), spec, tip_speed_limit=v)


def test_bad_breaks(make_joint_path):
    spec = get_robot("iiwa")
    with pytest.raises(InvalidPathError):
        retime(make_joint_path(spec, [spec.q_home, spec.q_home + 0.1]), spec, breaks=np.array([0, 5]))


def test_package_loggers_stay_silent_and_toppra_keeps_its_level(caplog, planner_for, make_random_plan):
    """Each package has a logger with a NullHandler (library convention) and importing the
    retimer leaves toppra's log level alone; the retimer's debug lines reach a configured app."""
    import logging

    import toppra

    import common
    import handwriting
    import planners
    import robots

    for pkg in (common, handwriting, planners, robots):
        handlers = logging.getLogger(pkg.__name__).handlers
        assert any(isinstance(h, logging.NullHandler) for h in handlers), pkg.__name__
    assert logging.getLogger(toppra.__name__).level == logging.NOTSET
    with caplog.at_level(logging.DEBUG, logger="planners.retime"):
        planner = planner_for("panda")
        jp = planner.solver.solve(make_random_plan(planner, np.random.default_rng(5)))
        traj = retime(jp, planner.spec)
    lines = [r.getMessage() for r in caplog.records if r.name == "planners.retime"]
    assert len(lines) == 1 and f"{traj.duration:.4f} s" in lines[0] and "jerk-free" in lines[0]
