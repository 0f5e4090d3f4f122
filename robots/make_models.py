"""Write the project's URDF descriptions of the three arms (``robots/models/*.urdf``).

The generated files are committed and shipped; run this script only to regenerate them::

    python -m robots.make_models

Kinematics come from the makers' published figures (see ``/work/shared/REFERENCE.md``):

* KUKA LBR iiwa 14 R820: joint offsets along z at the zero pose, axes z, y, z, -y, z, y, z.
* Franka Emika Panda: modified (Craig) DH parameters, flange 0.107 m past joint 7.
* Universal Robots UR5e: standard DH parameters; the URDF's ``base_link`` is UR's DH base
  frame (the arm at q = 0 stretches along its -x axis).

Geometry is made of simple primitives (a cylinder per link segment and one per joint housing),
coloured like the real arms. Masses are the makers' published (or commonly used) link masses;
each inertia is that of the link's primitives as solid bodies of uniform density, so it is
physically valid and plausible. Acceleration limits are Drake ``drake:acceleration``
attributes of ``<limit>``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robots.registry import UR5E_JOINT_NAMES

MODELS_DIR = Path(__file__).resolve().parent / "models"

Vec3 = tuple[float, float, float]
RGBA = tuple[float, float, float, float]

# Colours
IIWA_ORANGE: RGBA = (1.0, 0.42, 0.04, 1.0)
IIWA_GREY: RGBA = (0.55, 0.55, 0.57, 1.0)
PANDA_WHITE: RGBA = (0.95, 0.95, 0.95, 1.0)
PANDA_DARK: RGBA = (0.22, 0.22, 0.24, 1.0)
UR_GREY: RGBA = (0.74, 0.75, 0.77, 1.0)
UR_BLUE: RGBA = (0.16, 0.52, 0.82, 1.0)
UR_DARK: RGBA = (0.25, 0.25, 0.27, 1.0)


@dataclass
class Cylinder:
    """A solid cylinder from ``p0`` to ``p1`` (m, in the link frame) of radius ``r`` (m)."""

    p0: Vec3
    p1: Vec3
    r: float
    rgba: RGBA

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.subtract(self.p1, self.p0)))


@dataclass
class Link:
    name: str
    mass: float
    parts: list[Cylinder] = field(default_factory=list)


@dataclass
class Joint:
    name: str
    parent: str
    child: str
    xyz: Vec3
    rpy: Vec3
    axis: Vec3 | None = None  # None: fixed joint
    lower: float = 0.0
    upper: float = 0.0
    velocity: float = 0.0
    acceleration: float = 0.0
    effort: float = 0.0


@dataclass
class Robot:
    name: str
    links: list[Link]
    joints: list[Joint]
    comment: str


# --------------------------------------------------------------------------------------------
# Geometry helpers
# --------------------------------------------------------------------------------------------


def _rot_z_to(d: np.ndarray) -> np.ndarray:
    """Rotation matrix whose z axis is the unit vector ``d``."""
    z = d / np.linalg.norm(d)
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def _rpy_from_matrix(R: np.ndarray) -> Vec3:
    """URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix."""
    pitch = math.asin(-max(-1.0, min(1.0, R[2, 0])))
    if abs(math.cos(pitch)) > 1e-9:
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock
        roll = math.atan2(-R[1, 2], R[1, 1])
        yaw = 0.0
    return (roll, pitch, yaw)


def _cylinder_inertia(m: float, r: float, h: float) -> np.ndarray:
    """Inertia (3, 3) about the centre of a solid cylinder along z."""
    ixx = m * (3 * r * r + h * h) / 12.0
    return np.diag([ixx, ixx, 0.5 * m * r * r])


def _housing(centre: Vec3, axis: Vec3, r: float, rgba: RGBA, length: float | None = None) -> Cylinder:
    """A joint housing: a cylinder of radius ``r`` along ``axis`` centred at ``centre``."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    half = 0.5 * (length if length is not None else 2.2 * r)
    c = np.asarray(centre, float)
    return Cylinder(tuple(c - half * a), tuple(c + half * a), r, rgba)


def _mass_properties(link: Link) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass (3,) and inertia about it (3, 3), uniform density over the parts."""
    parts = [p for p in link.parts if p.length > 1e-9]
    if not parts:
        r = 0.02
        return np.zeros(3), np.eye(3) * 0.4 * link.mass * r * r
    vols = np.array([math.pi * p.r**2 * p.length for p in parts])
    masses = link.mass * vols / vols.sum()
    centres = np.array([0.5 * (np.asarray(p.p0) + np.asarray(p.p1)) for p in parts])
    com = (masses[:, None] * centres).sum(axis=0) / masses.sum()
    inertia = np.zeros((3, 3))
    for m, c, p in zip(masses, centres, parts):
        R = _rot_z_to(np.subtract(p.p1, p.p0))
        i_c = R @ _cylinder_inertia(m, p.r, p.length) @ R.T
        d = c - com
        inertia += i_c + m * (d @ d * np.eye(3) - np.outer(d, d))
    return com, inertia


# --------------------------------------------------------------------------------------------
# URDF writer
# --------------------------------------------------------------------------------------------


def _f(x: float) -> str:
    s = f"{x:.15g}"
    return "0" if s in ("-0", "0") else s


def _v(v) -> str:
    return " ".join(_f(float(x)) for x in v)


def to_urdf(robot: Robot) -> str:
    """The URDF text of ``robot``."""
    out = [
        '<?xml version="1.0"?>',
        f"<!-- Generated by robots/make_models.py; do not edit by hand. {robot.comment} -->",
        f'<robot name="{robot.name}" xmlns:drake="http://drake.mit.edu">',
    ]
    for link in robot.links:
        out.append(f'  <link name="{link.name}">')
        com, inertia = _mass_properties(link)
        out.append("    <inertial>")
        out.append(f'      <origin xyz="{_v(com)}" rpy="0 0 0"/>')
        out.append(f'      <mass value="{_f(link.mass)}"/>')
        i = inertia
        out.append(
            f'      <inertia ixx="{_f(i[0, 0])}" ixy="{_f(i[0, 1])}" ixz="{_f(i[0, 2])}" '
            f'iyy="{_f(i[1, 1])}" iyz="{_f(i[1, 2])}" izz="{_f(i[2, 2])}"/>'
        )
        out.append("    </inertial>")
        for k, part in enumerate(link.parts):
            if part.length < 1e-9:
                continue
            centre = 0.5 * (np.asarray(part.p0) + np.asarray(part.p1))
            rpy = _rpy_from_matrix(_rot_z_to(np.subtract(part.p1, part.p0)))
            geom = f'<cylinder radius="{_f(part.r)}" length="{_f(part.length)}"/>'
            origin = f'<origin xyz="{_v(centre)}" rpy="{_v(rpy)}"/>'
            colour = _v(part.rgba)
            out.append(f'    <visual name="{link.name}_visual_{k}">')
            out.append(f"      {origin}")
            out.append(f"      <geometry>{geom}</geometry>")
            out.append(f'      <material name="{link.name}_mat_{k}"><color rgba="{colour}"/></material>')
            out.append("    </visual>")
            out.append(f'    <collision name="{link.name}_collision_{k}">')
            out.append(f"      {origin}")
            out.append(f"      <geometry>{geom}</geometry>")
            out.append("    </collision>")
        out.append("  </link>")
    for j in robot.joints:
        kind = "fixed" if j.axis is None else "revolute"
        out.append(f'  <joint name="{j.name}" type="{kind}">')
        out.append(f'    <parent link="{j.parent}"/>')
        out.append(f'    <child link="{j.child}"/>')
        out.append(f'    <origin xyz="{_v(j.xyz)}" rpy="{_v(j.rpy)}"/>')
        if j.axis is not None:
            out.append(f'    <axis xyz="{_v(j.axis)}"/>')
            out.append(
                f'    <limit lower="{_f(j.lower)}" upper="{_f(j.upper)}" effort="{_f(j.effort)}" '
                f'velocity="{_f(j.velocity)}" drake:acceleration="{_f(j.acceleration)}"/>'
            )
        out.append("  </joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


# --------------------------------------------------------------------------------------------
# The three arms
# --------------------------------------------------------------------------------------------


def iiwa14() -> Robot:
    """KUKA LBR iiwa 14 R820."""
    deg = math.pi / 180.0
    offsets = [0.1575, 0.2025, 0.2045, 0.2155, 0.1845, 0.2155, 0.081]  # joint i origin above joint i-1
    flange = 0.045
    axes: list[Vec3] = [(0, 0, 1), (0, 1, 0), (0, 0, 1), (0, -1, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1)]
    q_lim = [170, 120, 170, 120, 170, 120, 175]
    v_lim = [85, 85, 100, 75, 130, 135, 135]
    a_lim = [8.57, 8.57, 8.74, 11.36, 12.23, 15.72, 15.72]  # Drake's iiwa 14 figures (as the registry)
    effort = [320, 320, 176, 176, 110, 40, 40]
    masses = [5.0, 5.76, 6.35, 3.5, 3.5, 3.5, 1.8, 1.2]
    radii = [0.1, 0.075, 0.075, 0.07, 0.07, 0.06, 0.06, 0.045]
    links: list[Link] = []
    nxt = offsets + [flange]
    for i in range(8):
        colour = IIWA_GREY if i in (0, 7) else IIWA_ORANGE
        parts = [Cylinder((0, 0, 0), (0, 0, nxt[i]), radii[i], colour)]
        if 1 <= i:
            parts.append(_housing((0, 0, 0), axes[i - 1], radii[i] * 1.06, IIWA_GREY))
        links.append(Link(f"iiwa_link_{i}", masses[i], parts))
    links.append(Link("iiwa_link_ee", 0.01, [Cylinder((0, 0, -0.004), (0, 0, 0.0), 0.035, IIWA_GREY)]))
    joints = [
        Joint(
            f"iiwa_joint_{i + 1}",
            f"iiwa_link_{i}",
            f"iiwa_link_{i + 1}",
            (0, 0, offsets[i]),
            (0, 0, 0),
            axes[i],
            -q_lim[i] * deg,
            q_lim[i] * deg,
            v_lim[i] * deg,
            a_lim[i],
            effort[i],
        )
        for i in range(7)
    ]
    joints.append(Joint("iiwa_joint_ee", "iiwa_link_7", "iiwa_link_ee", (0, 0, flange), (0, 0, 0)))
    return Robot("iiwa14", links, joints, "KUKA LBR iiwa 14 R820 from published joint offsets.")


def panda() -> Robot:
    """Franka Emika Panda (modified DH, Craig convention)."""
    a = [0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088]
    d = [0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0]
    alpha = [0.0, -math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, math.pi / 2, math.pi / 2]
    flange_d = 0.107
    q_min = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
    q_max = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
    v_lim = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
    a_lim = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
    effort = [87, 87, 87, 87, 12, 12, 12]
    masses = [2.92, 2.74, 2.74, 2.38, 2.43, 3.5, 1.47, 0.45]
    radii = [0.075, 0.06, 0.06, 0.057, 0.057, 0.055, 0.05, 0.045]
    # Joint i+1 origin in link i: TransX(a) then TransZ(d) after RotX(alpha).
    nxt_a = a + [0.0]
    nxt_d = d + [flange_d]
    nxt_alpha = alpha + [0.0]
    links: list[Link] = []
    for i in range(8):
        ai, di, al = nxt_a[i], nxt_d[i], nxt_alpha[i]
        elbow = (ai, 0.0, 0.0)
        end = (ai, -di * math.sin(al), di * math.cos(al))
        parts = [
            Cylinder((0, 0, 0), elbow, radii[i], PANDA_WHITE),
            Cylinder(elbow, end, radii[i], PANDA_WHITE),
        ]
        if i >= 1:
            parts.append(_housing((0, 0, 0), (0, 0, 1), radii[i] * 1.05, PANDA_DARK if i >= 5 else PANDA_WHITE))
        links.append(Link(f"panda_link{i}", masses[i], parts))
    links.append(Link("panda_link8", 0.01, [Cylinder((0, 0, -0.004), (0, 0, 0.0), 0.032, PANDA_DARK)]))
    joints = []
    for i in range(7):
        xyz = (a[i], -d[i] * math.sin(alpha[i]), d[i] * math.cos(alpha[i]))
        joints.append(
            Joint(
                f"panda_joint{i + 1}",
                f"panda_link{i}",
                f"panda_link{i + 1}",
                xyz,
                (alpha[i], 0.0, 0.0),
                (0, 0, 1),
                q_min[i],
                q_max[i],
                v_lim[i],
                a_lim[i],
                effort[i],
            )
        )
    joints.append(Joint("panda_joint8", "panda_link7", "panda_link8", (0, 0, flange_d), (0, 0, 0)))
    return Robot("panda", links, joints, "Franka Emika Panda from published modified DH parameters.")


def ur5e() -> Robot:
    """Universal Robots UR5e (standard DH)."""
    d = [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996]
    a = [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0]
    alpha = [math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0]
    names = list(UR5E_JOINT_NAMES)
    link_names = [
        "base_link",
        "shoulder_link",
        "upper_arm_link",
        "forearm_link",
        "wrist_1_link",
        "wrist_2_link",
        "wrist_3_link",
    ]
    a_lim = [5.0, 5.0, 5.0, 8.0, 8.0, 8.0]
    effort = [150, 150, 150, 28, 28, 28]
    masses = [4.0, 3.761, 8.058, 2.846, 1.37, 1.3, 0.365]
    radii = [0.075, 0.06, 0.054, 0.045, 0.042, 0.042, 0.04]
    links = [Link("base_link", masses[0], [Cylinder((0, 0, 0), (0, 0, 0.09), radii[0], UR_GREY)])]
    for i in range(6):
        di, ai = d[i], a[i]
        parts = [
            Cylinder((0, 0, 0), (0, 0, di), radii[i + 1], UR_GREY),
            Cylinder((0, 0, di), (ai, 0, di), radii[i + 1], UR_GREY),
            _housing((0, 0, 0), (0, 0, 1), radii[i + 1] * 1.12, UR_BLUE, length=2.4 * radii[i + 1]),
        ]
        links.append(Link(link_names[i + 1], masses[i + 1], parts))
    links.append(Link("tool0", 0.01, [Cylinder((0, 0, -0.004), (0, 0, 0.0), 0.032, UR_DARK)]))
    joints = [
        Joint(
            names[0],
            "base_link",
            "shoulder_link",
            (0, 0, 0),
            (0, 0, 0),
            (0, 0, 1),
            -2 * math.pi,
            2 * math.pi,
            math.pi,
            a_lim[0],
            effort[0],
        )
    ]
    for i in range(1, 6):
        joints.append(
            Joint(
                names[i],
                link_names[i],
                link_names[i + 1],
                (a[i - 1], 0.0, d[i - 1]),
                (alpha[i - 1], 0.0, 0.0),
                (0, 0, 1),
                -2 * math.pi,
                2 * math.pi,
                math.pi,
                a_lim[i],
                effort[i],
            )
        )
    joints.append(Joint("tool0_joint", "wrist_3_link", "tool0", (a[5], 0.0, d[5]), (alpha[5], 0.0, 0.0)))
    return Robot(
        "ur5e",
        links,
        joints,
        "Universal Robots UR5e from published standard DH parameters; base_link is UR's DH base frame.",
    )


ROBOTS = {"iiwa": iiwa14, "panda": panda, "ur5e": ur5e}


def write_all(folder: Path = MODELS_DIR) -> list[Path]:
    """Write every model into ``folder``; returns the paths."""
    paths = []
    for key, make in ROBOTS.items():
        path = folder / f"{key}.urdf"
        tmp = path.with_suffix(".urdf.tmp")
        tmp.write_text(to_urdf(make()))
        tmp.replace(path)
        paths.append(path)
    return paths


if __name__ == "__main__":  # pragma: no cover
    for p in write_all():
        print(f"wrote {p}")
