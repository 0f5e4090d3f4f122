"""TOPP-RA's path speeds: the structured reachability solver against the toppra library."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from planners.errors import LimitsError
from planners.jerk import jerk_speed_cap
from planners.path_speeds import constant_bound, path_speeds, time_law
from planners.retime import RetimeSettings, retime


def _pieces(planner, make_random_plan, seed):
    """(path, grid) of every curved piece of a random plan's joint path (3 grid intervals per
    waypoint interval, as the retimer)."""
    jp = planner.solver.solve(make_random_plan(planner, np.random.default_rng(seed)))
    b = np.unique(np.r_[0, jp.breaks, len(jp.q) - 1])
    for a, e in zip(b[:-1], b[1:]):
        s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(jp.points[a : e + 1], axis=0), axis=1))]
        keep = np.r_[True, np.diff(s) > 1e-10]
        if keep.sum() < 3:
            continue
        s, q = s[keep], jp.q[a : e + 1][keep]
        grid = np.r_[(s[:-1, None] + np.diff(s)[:, None] * np.array([0.0, 1 / 3, 2 / 3])[None, :]).ravel(), s[-1]]
        yield CubicSpline(s, q, bc_type="not-a-knot"), grid


def _ratios(path, grid, sd, v_max, a_max):
    """Largest velocity and acceleration ratios at the grid points (acceleration on both ends of
    every interval, toppra's interpolation discretisation)."""
    x = sd * sd
    u = np.diff(x) / (2.0 * np.diff(grid))
    d1, d2 = path(grid, 1), path(grid, 2)
    acc = np.r_[d1[:-1] * u[:, None] + d2[:-1] * x[:-1, None], d1[1:] * u[:, None] + d2[1:] * x[1:, None]]
    return float((np.abs(d1) * sd[:, None] / v_max).max()), float((np.abs(acc) / a_max).max())


@pytest.mark.parametrize("seed", [31])
def test_reachability_solver_is_toppra(planner, make_random_plan, seed):
    """The same profile as toppra's seidel solver (durations to 2e-5, measured at most 6e-6 on the
    s-MNIST digits), with and without the jerk speed cap; every limit at most 1 at the grid."""
    spec = planner.spec
    n = 0
    for path, grid in _pieces(planner, make_random_plan, seed):
        for bound in (None, constant_bound(jerk_speed_cap(path, grid, spec.j_max, 0.9))):
            ours = path_speeds(path, grid, spec.v_max, spec.a_max, len(path.x), bound)
            ref = path_speeds(path, grid, spec.v_max, spec.a_max, len(path.x), bound, "toppra")
            assert time_law(grid, ours)[0][-1] == pytest.approx(time_law(grid, ref)[0][-1], rel=2e-5)
            np.testing.assert_allclose(ours, ref, atol=1e-3 * ref.max())
            rv, ra = _ratios(path, grid, ours, spec.v_max, spec.a_max)
            assert rv <= 1.0 + 1e-9 and ra <= 1.0 + 1e-9
            if bound is not None:
                assert np.all(ours <= bound(grid) * (1 + 1e-12))
            n += 1
    assert n >= 2


def test_both_solvers_give_the_same_plan(planner_for, make_random_plan):
    planner = planner_for("panda")
    jp = planner.solver.solve(make_random_plan(planner, np.random.default_rng(32)))
    a = retime(jp, planner.spec)
    b = retime(jp, planner.spec, settings=RetimeSettings(solver="toppra"))
    assert a.duration == pytest.approx(b.duration, rel=1e-4)
    assert a.jerk_free_duration == pytest.approx(b.jerk_free_duration, rel=1e-4)


def test_a_bound_that_stops_the_path_is_a_limits_error():
    path = CubicSpline([0.0, 0.5, 1.0], np.array([[0.0, 0.0], [0.3, 0.1], [0.5, 0.4]]))
    grid = np.linspace(0.0, 1.0, 11)
    stop = np.where((np.arange(11) == 5) | (np.arange(11) == 6), 0.0, 10.0)  # no speed over [0.5, 0.6]
    sd = path_speeds(path, grid, np.ones(2), np.ones(2), 3, constant_bound(stop))
    assert sd[5] == sd[6] == 0.0 and sd[4] > 0.0
    with pytest.raises(LimitsError):
        time_law(grid, sd)
    with pytest.raises(ValueError, match="unknown path-speed solver"):
        path_speeds(path, grid, np.ones(2), np.ones(2), 3, None, "simplex")  # type: ignore[arg-type]


def test_no_feasible_speeds_is_a_limits_error_with_the_default_solver():
    """The default solver's own failure path (the toppra one is tested in test_retime by a
    monkeypatched toppra): a path with no joint motion leaves the speed unbounded, not finite."""
    path = CubicSpline([0.0, 0.5, 1.0], np.zeros((3, 2)))
    with pytest.raises(LimitsError, match="no time parameterisation .* 3 waypoints") as err:
        path_speeds(path, np.linspace(0.0, 1.0, 11), np.ones(2), np.ones(2), 3)
    assert err.value.exit_code == 3
