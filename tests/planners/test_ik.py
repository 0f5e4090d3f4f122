"""Joint paths: on the pen path by an independent Drake FK, pen perpendicular, no branch jumps,
unreachable waypoints named, the SNOPT fallback, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from planners.errors import InvalidPathError, UnreachableError
from planners.ik import IKSettings, JointPathSolver
from planners.pen_plan import PenPlan
from robots.registry import get_robot, robot_names
from robots.scene import build_scene

_FK_SCENES: dict = {}


def independent_fk(name: str, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tip positions (K, 3) and pen axes (K, 3) (tip toward flange) from a separately built plant."""
    if name not in _FK_SCENES:
        _FK_SCENES[name] = build_scene(get_robot(name))
    scene = _FK_SCENES[name]
    plant = scene.plant
    ctx = plant.CreateDefaultContext()
    tips, axes = [], []
    for qi in q:
        plant.SetPositions(ctx, qi)
        X_WT = scene.pen_tip_frame.CalcPoseInWorld(ctx)
        X_WF = scene.flange_frame.CalcPoseInWorld(ctx)
        tips.append(X_WT.translation())
        d = X_WF.translation() - X_WT.translation()
        axes.append(d / np.linalg.norm(d))
    return np.array(tips), np.array(axes)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_reachable_paths_are_followed(planner, make_random_plan, seed):
    rng = np.random.default_rng(seed)
    spec = planner.spec
    plan = make_random_plan(planner, rng)
    jp = planner.solver.solve(plan)
    tips, axes = independent_fk(spec.name, jp.q)
    err = np.linalg.norm(tips - plan.points, axis=1)
    assert err.max() < 1e-6  # the project's bound is 0.05 mm
    np.testing.assert_allclose(jp.tip_error_m, err, atol=1e-10)  # the solver reports Drake FK's error
    assert jp.max_error_m < 5e-5
    # Pen perpendicular to the paper (the axis along the normal), at every waypoint.
    angle = np.arctan2(np.linalg.norm(np.cross(axes, plan.normal), axis=1), axes @ plan.normal)
    assert angle.max() < 1e-6
    assert jp.max_axis_error_rad < 1e-6
    # No branch jumps: waypoints are <= 2 mm apart, joints move a few mrad between them.
    assert jp.max_joint_step_rad < 0.03
    assert np.all(jp.q >= spec.q_lower) and np.all(jp.q <= spec.q_upper)
    # Starts at the home pose (the plan starts at the home tip position).
    np.testing.assert_allclose(jp.q[0], spec.q_home, atol=1e-6)


def test_same_plan_same_joints(planner_for, make_random_plan):
    planner = planner_for("iiwa")
    plan = make_random_plan(planner, np.random.default_rng(7))
    a = planner.solver.solve(plan)
    b = planner.solver.solve(plan)
    np.testing.assert_array_equal(a.q, b.q)


@pytest.mark.parametrize("name", robot_names())
def test_unreachable_waypoint_is_named(planner_for, name):
    planner = planner_for(name)
    spec = planner.spec
    c = np.asarray(spec.writing_area.centre)
    pts = np.array([spec.home_tip, c + [0, 0, 0.01], c + [1.5, 0.0, 0.01], c + [0, 0, 0.01]])
    plan = PenPlan.from_points(pts)
    with pytest.raises(UnreachableError) as err:
        planner.solver.solve(plan)
    assert err.value.exit_code == 3
    assert err.value.index == 2
    np.testing.assert_allclose(err.value.position, pts[2])
    assert "waypoint 2" in str(err.value) and "out of reach" in str(err.value)


def test_point_under_the_base_is_unreachable_with_the_pen_vertical(planner_for):
    planner = planner_for("panda")
    pts = np.array([planner.spec.home_tip, [0.0, 0.0, -0.3]])
    with pytest.raises(UnreachableError) as err:
        planner.solver.solve(PenPlan.from_points(pts))
    assert err.value.index == 1


def test_snopt_fallback_alone_is_accurate():
    """With no tracker iterations every waypoint goes through Drake's InverseKinematics (SNOPT),
    then the bound still holds: the 1 um box plus the cost toward the previous solution lands
    near the box corner (sqrt(3) um, plus SNOPT's feasibility tolerance)."""
    spec = get_robot("ur5e")
    solver = JointPathSolver(spec, IKSettings(max_iter=0))
    c = np.asarray(spec.writing_area.centre)
    pts = c + np.column_stack([np.linspace(0, 0.01, 20), np.linspace(0, 0.005, 20), np.zeros(20)])
    jp = solver.solve(PenPlan.from_points(pts, pen_down=np.ones(20, bool)), q_start=spec.q_home)
    assert jp.n_fallback == 20
    tips, _ = independent_fk("ur5e", jp.q)
    err = np.linalg.norm(tips - pts, axis=1)
    assert 1e-6 < err.max() <= 2e-6
    assert jp.max_joint_step_rad < 0.05


def test_snopt_at_every_waypoint_then_polished(planner_for, make_random_plan):
    spec = get_robot("panda")
    plan = make_random_plan(planner_for("panda"), np.random.default_rng(21))
    jp = JointPathSolver(spec, IKSettings(method="snopt")).solve(plan)
    assert jp.n_fallback == plan.n_waypoints
    tips, _ = independent_fk("panda", jp.q)
    assert np.linalg.norm(tips - plan.points, axis=1).max() < 1e-7
    assert jp.max_joint_step_rad < 0.03
    with pytest.raises(InvalidPathError):
        IKSettings(method="ipopt")


def test_tracker_and_fallback_agree(planner_for):
    spec = get_robot("iiwa")
    planner = planner_for("iiwa")
    c = np.asarray(spec.writing_area.centre)
    pts = c + np.column_stack([np.linspace(0, 0.02, 15), np.zeros(15), np.full(15, 0.01)])
    plan = PenPlan.from_points(pts)
    a = planner.solver.solve(plan)
    b = JointPathSolver(spec, IKSettings(max_iter=0, cost_weight=1.0)).solve(plan)
    assert a.n_fallback == 0
    # Both stay on one branch near the home pose: the same configurations within SNOPT's tolerance.
    assert np.abs(a.q - b.q).max() < 5e-3


@pytest.mark.parametrize("q_start", [np.zeros(3), np.full(7, np.nan), np.full(7, 10.0)])
def test_bad_start(planner_for, q_start):
    planner = planner_for("iiwa")
    plan = PenPlan.from_points(np.array([planner.spec.home_tip]))
    with pytest.raises(InvalidPathError):
        planner.solver.solve(plan, q_start=q_start)


def test_single_point_plan(planner_for):
    planner = planner_for("panda")
    jp = planner.solver.solve(PenPlan.from_points(np.array([planner.spec.home_tip])))
    assert jp.q.shape == (1, 7) and jp.max_joint_step_rad == 0.0
    np.testing.assert_allclose(jp.q[0], planner.spec.q_home, atol=1e-9)


@pytest.mark.parametrize("name", robot_names())
def test_whole_writing_area_is_reachable_with_sparse_waypoints(planner_for, name):
    """The four corners of the paper, on it and 3 cm above, visited 14-20 cm apart."""
    planner = planner_for(name)
    spec = planner.spec
    c = np.asarray(spec.writing_area.centre)
    w, h = spec.writing_area.size_m
    pts = [spec.home_tip] + [c + [sx * h / 2, sy * w / 2, z] for sx in (-1, 1) for sy in (-1, 1) for z in (0.0, 0.03)]
    jp = planner.solver.solve(PenPlan.from_points(np.array(pts)))
    tips, _ = independent_fk(name, jp.q)
    assert np.linalg.norm(tips - np.array(pts), axis=1).max() < 1e-6


def test_a_joint_jump_is_refused():
    """A step above the branch-jump bound is an error naming the waypoint (here the bound is tiny)."""
    spec = get_robot("iiwa")
    solver = JointPathSolver(spec, IKSettings(max_step_rad=1e-4, step_rad_per_m=0.0))
    pts = np.array([spec.home_tip, spec.home_tip + [0.01, 0.0, 0.0]])
    with pytest.raises(UnreachableError) as err:
        solver.solve(PenPlan.from_points(pts))
    assert err.value.index == 1 and "joint jump" in str(err.value)


@pytest.mark.parametrize("damping", [0.0, -1e-4, float("nan")])
def test_ik_settings_refuse_a_damping_that_is_not_positive(damping):
    with pytest.raises(InvalidPathError, match="damping must be > 0"):
        IKSettings(damping=damping)
