"""Exports: the ROS 2 bag read back with rosbags' AnyReader against joints.csv, path.svg read by
vpype (the plotter tool) and by svgelements, bad bags."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planners.errors import TrajectoryFileError
from planners.export import BAG_MSGTYPE, BAG_TOPIC, paper_strokes_mm, read_joint_bag, write_joint_bag, write_path_svg
from planners.trajectory import read_joints_csv, write_joints_csv


@pytest.fixture(scope="module")
def plan():
    from tests.planners.conftest import _planner_for, random_pen_plan

    planner = _planner_for("panda")
    return planner.plan_pen_plan(random_pen_plan(planner, np.random.default_rng(8)))


def test_bag_reads_back_with_the_csv_values(plan, tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    n = write_joint_bag(plan.trajectory, tmp_path / "joints_bag", rate_hz=1000.0)
    write_joints_csv(plan.trajectory, tmp_path / "joints.csv", rate_hz=1000.0)
    js = read_joints_csv(tmp_path / "joints.csv")
    assert n == len(js.time)
    files = sorted(p.name for p in (tmp_path / "joints_bag").iterdir())
    assert len(files) == 2 and files[0].endswith(".mcap") and files[1] == "metadata.yaml"
    assert "storage_identifier: mcap" in (tmp_path / "joints_bag" / "metadata.yaml").read_text()
    # The raw reader: one message of the right type on the right topic, frame "world".
    with AnyReader([tmp_path / "joints_bag"], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        assert [(c.topic, c.msgtype) for c in reader.connections] == [(BAG_TOPIC, BAG_MSGTYPE)]
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()]
    assert len(msgs) == 1 and msgs[0].header.frame_id == "world"
    names, t, q, qd, qdd = read_joint_bag(tmp_path / "joints_bag")
    assert names == js.joint_names == plan.trajectory.joint_names
    np.testing.assert_allclose(t, js.time, atol=1e-9)
    for a, b in ((q, js.q), (qd, js.qd), (qdd, js.qdd)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    # time_from_start exact to the nanosecond; starts and ends at rest with zero acceleration.
    assert msgs[0].points[1].time_from_start.nanosec == 1_000_000
    assert not qd[0].any() and not qdd[0].any() and np.abs(qd[-1]).max() < 1e-9 and np.abs(qdd[-1]).max() < 1e-6


def test_csv_finite_differences_reproduce_its_columns(plan, tmp_path):
    """joints.csv at 1 kHz has the digits for finite differences: those of its positions and
    velocities equal those of the exact trajectory to 1e-8, and reproduce the velocity and
    acceleration columns within the Taylor bound (dt / 2 x the acceleration / jerk limit)."""
    spec = get_spec()
    write_joints_csv(plan.trajectory, tmp_path / "joints.csv", rate_hz=1000.0)
    js = read_joints_csv(tmp_path / "joints.csv")
    dt = 1e-3
    q, qd, qdd = plan.trajectory.sample(js.time)
    np.testing.assert_allclose(np.diff(js.q, axis=0) / dt, np.diff(q, axis=0) / dt, rtol=0, atol=1e-8)
    np.testing.assert_allclose(np.diff(js.qd, axis=0) / dt, np.diff(qd, axis=0) / dt, rtol=0, atol=1e-8)
    amax = 1.005 * spec.a_max  # the plan's limits (checked densely elsewhere)
    jmax = 1.005 * spec.j_max
    assert np.all(np.abs(np.diff(js.q, axis=0) / dt - js.qd[:-1]) <= amax * dt / 2 + 1e-9)
    assert np.all(np.abs(np.diff(js.qd, axis=0) / dt - js.qdd[:-1]) <= jmax * dt / 2 + 1e-9)
    # One-sided differences of the positions stay within the limits (what libfranka computes).
    assert np.max(np.abs(np.diff(js.q, axis=0) / dt) / spec.v_max) <= 1.005
    assert np.max(np.abs(np.diff(js.q, 2, axis=0) / dt**2) / spec.a_max) <= 1.005
    assert np.max(np.abs(np.diff(js.q, 3, axis=0) / dt**3) / spec.j_max) <= 1.005


def get_spec():
    from robots.registry import get_robot

    return get_robot("panda")


def test_the_bags_own_typestore_writes_the_humble_stores_bytes(plan, tmp_path, monkeypatch):
    """The bag's typestore (rosbags' empty store plus the bag's types) has Humble's definitions
    of every type it holds, and the bag it writes equals, file by file and byte for byte, the
    one written with the whole ROS 2 Humble store (schema text, type hash, message)."""
    import planners.export as export

    own, humble = export._typestore(), export._typestore(humble=True)
    assert sorted(own.fielddefs) == sorted(
        {BAG_MSGTYPE, "std_msgs/msg/Header", "trajectory_msgs/msg/JointTrajectoryPoint"}
        | {"builtin_interfaces/msg/Time", "builtin_interfaces/msg/Duration"}
    )
    for name, fields in own.fielddefs.items():
        assert fields == humble.fielddefs[name], name
    assert own.generate_msgdef(BAG_MSGTYPE, ros_version=2) == humble.generate_msgdef(BAG_MSGTYPE, ros_version=2)
    assert own.hash_rihs01(BAG_MSGTYPE) == humble.hash_rihs01(BAG_MSGTYPE)
    write_joint_bag(plan.trajectory, tmp_path / "own")
    monkeypatch.setattr(export, "_typestore", lambda: humble)
    write_joint_bag(plan.trajectory, tmp_path / "humble")
    files = sorted(p.name for p in (tmp_path / "own").iterdir())
    assert files == sorted(p.name for p in (tmp_path / "humble").iterdir()) and len(files) == 2
    for name in files:
        assert (tmp_path / "own" / name).read_bytes() == (tmp_path / "humble" / name).read_bytes(), name


def test_bad_bags(plan, tmp_path):
    (tmp_path / "exists").mkdir()
    with pytest.raises(FileExistsError):
        write_joint_bag(plan.trajectory, tmp_path / "exists")
    write_joint_bag(plan.trajectory, tmp_path / "bag")
    mcap = next((tmp_path / "bag").glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[:200])
    with pytest.raises(TrajectoryFileError):
        read_joint_bag(tmp_path / "bag")
    with pytest.raises(TrajectoryFileError):
        read_joint_bag(tmp_path / "missing")
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary folder left


def test_svg_reads_in_vpype_and_svgelements(plan, tmp_path):
    spec = get_spec()
    pp = plan.pen_plan
    strokes = paper_strokes_mm([pp.stroke_points(j) for j in range(pp.n_strokes)], spec.writing_area)
    size = tuple(1e3 * x for x in spec.writing_area.size_m)
    assert write_path_svg(tmp_path / "path.svg", strokes, size) == pp.n_strokes
    # svgelements: the page is the paper (mm), one polyline per stroke with its points.
    import svgelements

    svg = svgelements.SVG.parse(str(tmp_path / "path.svg"), ppi=25.4)  # 1 user unit = 1 mm
    assert (svg.width, svg.height) == pytest.approx(size)
    lines = [e for e in svg.elements() if isinstance(e, svgelements.Polyline)]
    assert len(lines) == pp.n_strokes
    for line, want in zip(lines, strokes):
        np.testing.assert_allclose([[p.x, p.y] for p in line.points], want, atol=5e-4)  # svgelements: mm via px
    # The planned strokes lie on the paper, in mm from its top-left corner.
    ink = np.concatenate(strokes)
    assert np.all((ink > 0) & (ink < np.array(size)))
    # vpype (the plotter tool): `vpype read path.svg stat` lists the strokes.
    vpype = shutil.which("vpype", path=str(Path(sys.executable).parent))
    assert vpype is not None, "vpype is not installed (the test extra pins it)"
    out = subprocess.run(
        [vpype, "read", str(tmp_path / "path.svg"), "stat"], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    totals = out.stdout.split("Totals")[1]
    assert f"Path count: {pp.n_strokes}\n" in totals, out.stdout
    page = [line for line in out.stdout.splitlines() if "page size" in line][0]
    w_px, h_px = (float(x) for x in page.split("(")[1].rstrip(")").split(","))
    np.testing.assert_allclose([w_px, h_px], np.array(size) / 25.4 * 96, rtol=1e-5)  # vpype's px: 96 per inch
