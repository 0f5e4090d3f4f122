"""Exports a real controller or plotter reads: a ROS 2 bag of the joint trajectory and an SVG of
the pen-down strokes.

* :func:`write_joint_bag` -> ``joints_bag/``: a rosbag2 folder (MCAP storage, metadata version
  8) written with the pure-Python ``rosbags`` library. One ``trajectory_msgs/msg/JointTrajectory``
  on ``/joint_trajectory`` (``header.frame_id`` "world", ``header.stamp`` 0: "start when
  received", as a ``joint_trajectory_controller`` reads it; the bag's own timestamp 0), holding
  the robot's joint names and one point per sample at the given rate (the samples of
  joints.csv): positions (rad), velocities (rad/s), accelerations (rad/s^2) and
  ``time_from_start``. ``ros2 bag play joints_bag`` publishes it once.
* :func:`write_path_svg` -> ``path.svg``: one ``<polyline>`` per pen-down stroke on the paper,
  in millimetres; the page is the paper (``width``/``height`` in mm, ``viewBox`` in mm), x to
  the reader's right, y down the page (SVG's convention), the origin at the paper's top-left
  corner.

Both write to a temporary name beside the target and rename it when complete.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from planners.errors import TrajectoryFileError
from planners.trajectory import sample_times

__all__ = ["BAG_TOPIC", "BAG_MSGTYPE", "write_joint_bag", "read_joint_bag", "paper_strokes_mm", "write_path_svg"]

BAG_TOPIC = "/joint_trajectory"
BAG_MSGTYPE = "trajectory_msgs/msg/JointTrajectory"


def _bag_types() -> dict:
    """The definitions of the bag's message type and the types it holds (those of ROS 2 Humble,
    as rosbags' ``Stores.ROS2_HUMBLE`` has them; ``Time`` and ``Duration`` are built in)."""
    from rosbags.interfaces import Nodetype as T

    f64s = (T.SEQUENCE, ((T.BASE, ("float64", 0)), 0))
    return {
        "std_msgs/msg/Header": (
            [],
            [("stamp", (T.NAME, "builtin_interfaces/msg/Time")), ("frame_id", (T.BASE, ("string", 0)))],
        ),
        "trajectory_msgs/msg/JointTrajectoryPoint": (
            [],
            [
                ("positions", f64s),
                ("velocities", f64s),
                ("accelerations", f64s),
                ("effort", f64s),
                ("time_from_start", (T.NAME, "builtin_interfaces/msg/Duration")),
            ],
        ),
        BAG_MSGTYPE: (
            [],
            [
                ("header", (T.NAME, "std_msgs/msg/Header")),
                ("joint_names", (T.SEQUENCE, ((T.BASE, ("string", 0)), 0))),
                ("points", (T.SEQUENCE, ((T.NAME, "trajectory_msgs/msg/JointTrajectoryPoint"), 0))),
            ],
        ),
    }


def _typestore(humble: bool = False):
    """A rosbags type store with the bag's types: rosbags' empty store plus :func:`_bag_types`
    (~2 ms), or with ``humble`` the whole ROS 2 Humble store (loads the Dashing, Eloquent, Foxy
    and Galactic stores it is built on: ~0.1 s; kept as the reference the test and
    ``bench/e2e.py`` compare with: the same bag bytes)."""
    from rosbags.typesys import Stores, get_typestore

    if humble:
        return get_typestore(Stores.ROS2_HUMBLE)
    ts = get_typestore(Stores.EMPTY)
    ts.register(_bag_types())
    return ts


def _message(ts, names: Sequence[str], t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray):
    """A JointTrajectory message (one point per sample)."""
    msgs = ts.types
    Header = msgs["std_msgs/msg/Header"]
    Time = msgs["builtin_interfaces/msg/Time"]
    Duration = msgs["builtin_interfaces/msg/Duration"]
    Point = msgs["trajectory_msgs/msg/JointTrajectoryPoint"]
    Trajectory = msgs[BAG_MSGTYPE]
    ns = np.rint(t * 1e9).astype(np.int64)
    empty = np.zeros(0, np.float64)
    points = [
        Point(
            positions=np.ascontiguousarray(q[k], np.float64),
            velocities=np.ascontiguousarray(qd[k], np.float64),
            accelerations=np.ascontiguousarray(qdd[k], np.float64),
            effort=empty,
            time_from_start=Duration(sec=int(ns[k] // 1_000_000_000), nanosec=int(ns[k] % 1_000_000_000)),
        )
        for k in range(len(t))
    ]
    return Trajectory(
        header=Header(stamp=Time(sec=0, nanosec=0), frame_id="world"), joint_names=list(names), points=points
    )


def write_joint_bag(traj, folder: str | os.PathLike, rate_hz: float = 100.0) -> int:
    """Write ``traj`` sampled at ``rate_hz`` as a rosbag2 folder (see the module docstring).

    ``traj``: a :class:`planners.trajectory.JointTrajectory` or any object with ``duration``,
    ``joint_names`` and ``sample(t)``. ``folder`` must not exist. Returns the number of points.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    folder = Path(folder)
    if folder.exists():
        raise FileExistsError(f"{str(folder)!r} exists")
    t = sample_times(traj.duration, rate_hz)
    q, qd, qdd = traj.sample(t)
    ts = _typestore()
    data = ts.serialize_cdr(_message(ts, traj.joint_names, t, q, qd, qdd), BAG_MSGTYPE)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.tmp-", dir=folder.parent))
    try:
        with Writer(tmp / "bag", version=8, storage_plugin=StoragePlugin.MCAP) as writer:
            conn = writer.add_connection(BAG_TOPIC, BAG_MSGTYPE, typestore=ts)
            writer.write(conn, 0, data)
        os.replace(tmp / "bag", folder)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return len(t)


def read_joint_bag(folder: str | os.PathLike) -> tuple[tuple[str, ...], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Read a bag of :func:`write_joint_bag` back with ``rosbags.highlevel.AnyReader``:
    joint names, times (N,) s and positions, velocities, accelerations (N, n)."""
    from rosbags.highlevel import AnyReader

    folder = Path(folder)
    try:
        with AnyReader([folder], default_typestore=_typestore()) as reader:
            conns = [c for c in reader.connections if c.topic == BAG_TOPIC and c.msgtype == BAG_MSGTYPE]
            msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]
    except Exception as exc:  # noqa: BLE001 - rosbags raises its own types for unreadable bags
        raise TrajectoryFileError(f"cannot read the bag {str(folder)!r}: {exc}") from None
    if len(msgs) != 1:
        raise TrajectoryFileError(f"{str(folder)!r}: expected one {BAG_MSGTYPE} on {BAG_TOPIC}, found {len(msgs)}")
    msg: Any = msgs[0]
    pts = msg.points
    t = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in pts])
    q = np.array([p.positions for p in pts])
    qd = np.array([p.velocities for p in pts])
    qdd = np.array([p.accelerations for p in pts])
    return tuple(msg.joint_names), t, q, qd, qdd


def paper_strokes_mm(strokes_world: Sequence[np.ndarray], area) -> list[np.ndarray]:
    """Stroke points (M_i, 3) m in the world -> (M_i, 2) mm on the paper, x from the paper's left
    edge to the reader's right, y from its top edge down the page (``area``: a
    :class:`robots.registry.WritingArea`)."""
    c = np.asarray(area.centre, float)
    right = np.asarray(area.right, float)
    up = np.asarray(area.up, float)
    w, h = area.size_m
    out = []
    for p in strokes_world:
        d = np.atleast_2d(np.asarray(p, float)) - c
        out.append(np.column_stack([(d @ right + 0.5 * w) * 1e3, (0.5 * h - d @ up) * 1e3]))
    return out


def write_path_svg(path: str | os.PathLike, strokes_mm: Sequence[np.ndarray], size_mm: tuple[float, float]) -> int:
    """Write ``path.svg``: one polyline per stroke ((M_i, 2) mm, page coordinates as
    :func:`paper_strokes_mm`), on a page of ``size_mm`` (width, height). Returns the number of
    polylines (strokes with fewer than two points are left out)."""
    from common.files import atomic_write_text

    w, h = (float(x) for x in size_mm)
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{w:g}mm" height="{h:g}mm" '
        f'viewBox="0 0 {w:g} {h:g}">',
        "<title>handwrite: pen-down strokes on the paper (mm)</title>",
        '<g fill="none" stroke="black" stroke-width="0.5" stroke-linecap="round" stroke-linejoin="round">',
    ]
    count = 0
    for i, pts in enumerate(strokes_mm):
        pts = np.asarray(pts, float).reshape(-1, 2)
        if len(pts) < 2:
            continue
        coords = " ".join(f"{x:.4f},{y:.4f}" for x, y in pts)
        lines.append(f'<polyline id="stroke{i}" points="{coords}"/>')  # numbers only: nothing to escape
        count += 1
    lines += ["</g>", "</svg>", ""]
    atomic_write_text(Path(path), "\n".join(lines))
    return count
