"""The robot arms the project knows: kinematics files, limits, pen, home pose, writing area.

Every setting of a robot lives in its :class:`RobotSpec`; nothing else in the project
hard-codes a robot. World frame (all robots): origin at the robot base on the table top,
x forward (away from the robot, toward the paper), y to the robot's left, z up. A person
standing at the base looking at the paper reads the text with image x toward world -y
(their right) and image y-down toward world -x (toward them).

Units: m, rad, rad/s, rad/s^2, rad/s^3, kg.

Jerk limits (``j_max``, rad/s^3). The Panda's are libfranka's table for this arm (FER): 7500,
3750, 5000, 6250, 7500, 10000, 10000. KUKA and Universal Robots publish none. For them we take
Franka's own rule: every FER joint's jerk limit is 500 1/s times its acceleration limit (full
acceleration from rest in 2 ms), capped at 5000 rad/s^3, the uniform limit of Franka's newer
FR3 arm, so that no joint is asked for a sharper change of acceleration than a Franka allows.
iiwa 14: 500 x (8.57, 8.57, 8.74, 11.36, 12.23, 15.72, 15.72) -> 4285, 4285, 4370, 5000, 5000,
5000, 5000. UR5e: 500 x (5, 5, 5, 8, 8, 8) -> 2500, 2500, 2500, 4000, 4000, 4000.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np

from robots.errors import UnknownRobotError

__all__ = [
    "MODELS_DIR",
    "PenSettings",
    "WritingArea",
    "TableSettings",
    "RobotSpec",
    "robot_names",
    "get_robot",
]

MODELS_DIR = Path(__file__).resolve().parent / "models"

UR5E_JOINT_NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
"""The UR5e's joints, base to flange (UR's names; ``robots/make_models.py`` writes them into the URDF)."""


def _frozen(values, n: int | None = None, name: str = "array") -> np.ndarray:
    a = np.array(values, dtype=float)
    if n is not None and a.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got {a.shape}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class PenSettings:
    """A pen fixed on the flange, along the flange's +z axis.

    Attributes
    ----------
    length_m : float
        Flange face to pen tip (m).
    radius_m : float
        Barrel radius (m), for the visual.
    tip_radius_m : float
        Radius of the contact sphere at the tip (m); the sphere's lowest point is the tip.
    mass_kg : float
        Pen mass (kg).
    """

    length_m: float = 0.12
    radius_m: float = 0.007
    tip_radius_m: float = 0.001
    mass_kg: float = 0.03


@dataclass(frozen=True)
class WritingArea:
    """The sheet of paper the robot writes on (a rectangle on the table, in the world frame).

    Attributes
    ----------
    centre : tuple[float, float, float]
        Centre of the paper's top surface (m).
    size_m : tuple[float, float]
        (width, height) of the usable area as the text reads: width along ``right``, height
        along ``up`` (m).
    right : tuple[float, float, float]
        Unit vector of the reader's right (image +x) on the paper.
    up : tuple[float, float, float]
        Unit vector of the reader's up (image -y) on the paper.
    thickness_m : float
        Paper thickness (m); the paper lies on the table, its top at ``centre[2]``.
    """

    centre: tuple[float, float, float]
    size_m: tuple[float, float] = (0.20, 0.14)
    right: tuple[float, float, float] = (0.0, -1.0, 0.0)
    up: tuple[float, float, float] = (1.0, 0.0, 0.0)
    thickness_m: float = 0.001

    @property
    def normal(self) -> np.ndarray:
        """Unit normal of the paper pointing away from the table (3,)."""
        n = np.cross(np.asarray(self.right, float), np.asarray(self.up, float))
        return n / np.linalg.norm(n)

    @property
    def z(self) -> float:
        """Height of the paper surface (m)."""
        return float(self.centre[2])

    def paper_coordinates(self, points: np.ndarray) -> np.ndarray:
        """World points (M, 3) to paper coordinates (M, 2): (u along ``right``, v along ``up``)
        from the area's centre, in m (the distance from the paper plane is dropped)."""
        p = np.atleast_2d(np.asarray(points, float)) - np.asarray(self.centre, float)
        return np.column_stack([p @ np.asarray(self.right, float), p @ np.asarray(self.up, float)])

    def contains(self, points: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """Whether points (K, 3) lie within the area (in-plane, ``margin_m`` inside its edges).

        Returns a (K,) bool array; the distance from the paper plane is ignored.
        """
        uv = self.paper_coordinates(points)
        u, v = uv[:, 0], uv[:, 1]
        w, h = self.size_m
        return (np.abs(u) <= 0.5 * w - margin_m) & (np.abs(v) <= 0.5 * h - margin_m)

    def to_dict(self) -> dict:
        return {
            "centre": list(self.centre),
            "size_m": list(self.size_m),
            "right": list(self.right),
            "up": list(self.up),
            "thickness_m": self.thickness_m,
        }


@dataclass(frozen=True)
class TableSettings:
    """The table (a slab) the robot stands on and writes on.

    Attributes
    ----------
    top_z : float
        Height of the table top (m). The robot base stands on it; the paper lies on it.
    x_range, y_range : tuple[float, float]
        Extent of the table top in the world frame (m).
    thickness_m : float
        Slab thickness (m).
    """

    top_z: float = 0.0
    x_range: tuple[float, float] = (-0.35, 1.0)
    y_range: tuple[float, float] = (-0.7, 0.7)
    thickness_m: float = 0.04


@dataclass(frozen=True, eq=False)
class RobotSpec:
    """Everything the project needs to know about one arm.

    Attributes
    ----------
    name : str
        Registry key (``iiwa``, ``panda``, ``ur5e``).
    title : str
        Maker and model.
    urdf : Path
        The arm's URDF (written by ``robots/make_models.py``).
    base_link : str
        Name of the arm's root link, welded to the world at ``base_xyz``, ``base_rpy``.
    base_xyz, base_rpy : tuple[float, float, float]
        Pose of the base link in the world (m, rad; URDF roll-pitch-yaw).
    flange_frame : str
        Name of the flange link (the pen is fixed to it, along its +z axis).
    joint_names : tuple[str, ...]
        Joint names (n,), in the order of the position vector.
    q_lower, q_upper : np.ndarray
        Position limits (n,) rad.
    v_max : np.ndarray
        Velocity limits (n,) rad/s (symmetric).
    a_max : np.ndarray
        Acceleration limits (n,) rad/s^2 (symmetric).
    j_max : np.ndarray
        Jerk limits (n,) rad/s^3 (symmetric; see the module docstring for their sources).
    q_home : np.ndarray
        Home pose (n,) rad: the pen vertical, its tip ``hover_m`` above the centre of the
        writing area.
    pen : PenSettings
    writing_area : WritingArea
    table : TableSettings
    hover_m : float
        Height of the pen tip above the paper at the home pose (m).
    lift_m : float
        Height of the pen tip above the paper during pen-up moves (m).
    digit_height_m : float
        Default height of a written digit (m).
    notes : str
        Sources of the figures and choices made where the maker publishes none.
    """

    name: str
    title: str
    urdf: Path
    base_link: str
    flange_frame: str
    joint_names: tuple[str, ...]
    q_lower: np.ndarray
    q_upper: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray
    j_max: np.ndarray
    q_home: np.ndarray
    writing_area: WritingArea
    pen: PenSettings = field(default_factory=PenSettings)
    table: TableSettings = field(default_factory=TableSettings)
    base_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    base_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    hover_m: float = 0.05
    lift_m: float = 0.012
    digit_height_m: float = 0.04
    notes: str = ""

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        for attr in ("q_lower", "q_upper", "v_max", "a_max", "j_max", "q_home"):
            object.__setattr__(self, attr, _frozen(getattr(self, attr), n, f"{self.name}.{attr}"))
        if np.any(self.q_lower >= self.q_upper):
            raise ValueError(f"{self.name}: q_lower must be below q_upper")
        if np.any(self.v_max <= 0) or np.any(self.a_max <= 0) or np.any(self.j_max <= 0):
            raise ValueError(f"{self.name}: velocity, acceleration and jerk limits must be positive")

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @property
    def home_tip(self) -> np.ndarray:
        """Planned pen-tip position at the home pose (3,) m: ``hover_m`` above the area centre."""
        return np.asarray(self.writing_area.centre, float) + self.hover_m * self.writing_area.normal

    def summary_dict(self) -> dict:
        """The ``handwrite robots --json`` entry of this robot (CONTRACT keys first)."""
        return {
            "joint_names": list(self.joint_names),
            "position_limits": [[float(lo), float(hi)] for lo, hi in zip(self.q_lower, self.q_upper)],
            "velocity_limits": [float(v) for v in self.v_max],
            "acceleration_limits": [float(a) for a in self.a_max],
            "jerk_limits": [float(j) for j in self.j_max],
            "title": self.title,
            "dof": self.dof,
            "urdf": self.urdf.name,
            "flange_frame": self.flange_frame,
            "base_pose": {"xyz": list(self.base_xyz), "rpy": list(self.base_rpy)},
            "q_home": [float(q) for q in self.q_home],
            "pen_length_m": self.pen.length_m,
            "writing_area": self.writing_area.to_dict(),
            "hover_m": self.hover_m,
            "lift_m": self.lift_m,
            "digit_height_m": self.digit_height_m,
            "notes": self.notes,
        }

    def summary_text(self) -> str:
        """A few human-readable lines describing this robot and its limits."""
        c = self.writing_area.centre
        w, h = self.writing_area.size_m
        lines = [
            f"{self.name}: {self.title}, {self.dof} joints, pen {self.pen.length_m * 1000:.0f} mm, "
            f"paper centre ({c[0]:.3f}, {c[1]:.3f}, {c[2]:.3f}) m, {w * 1000:.0f} x {h * 1000:.0f} mm, "
            f"digit height {self.digit_height_m * 1000:.0f} mm"
        ]
        width = max(len(j) for j in self.joint_names)
        for j, lo, hi, v, a, jk in zip(
            self.joint_names, self.q_lower, self.q_upper, self.v_max, self.a_max, self.j_max
        ):
            lines.append(
                f"  {j:<{width}}  [{math.degrees(lo):7.1f}, {math.degrees(hi):6.1f}] deg  "
                f"{v:5.3f} rad/s  {a:5.2f} rad/s^2  {jk:5.0f} rad/s^3"
            )
        return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# The registry
# --------------------------------------------------------------------------------------------

_DEG = math.pi / 180.0


def _iiwa() -> RobotSpec:
    return RobotSpec(
        name="iiwa",
        title="KUKA LBR iiwa 14 R820",
        urdf=MODELS_DIR / "iiwa.urdf",
        base_link="iiwa_link_0",
        flange_frame="iiwa_link_ee",
        joint_names=tuple(f"iiwa_joint_{i}" for i in range(1, 8)),
        q_lower=np.array([-d * _DEG for d in (170, 120, 170, 120, 170, 120, 175)]),
        q_upper=np.array([d * _DEG for d in (170, 120, 170, 120, 170, 120, 175)]),
        v_max=np.array([d * _DEG for d in (85, 85, 100, 75, 130, 135, 135)]),
        a_max=np.array([8.57, 8.57, 8.74, 11.36, 12.23, 15.72, 15.72]),
        j_max=np.array([4285.0, 4285.0, 4370.0, 5000.0, 5000.0, 5000.0, 5000.0]),
        q_home=np.array(HOME["iiwa"]),
        writing_area=WritingArea(centre=AREA_CENTRE["iiwa"]),
        notes="KUKA's published joint offsets, ranges and speeds; acceleration limits as in Drake's "
        "own iiwa 14 figures (8.57-15.72 rad/s^2). KUKA publishes no jerk limits: 500 1/s times the "
        "acceleration limit (Franka's rule), capped at 5000 rad/s^3 (Franka FR3's uniform limit).",
    )


def _panda() -> RobotSpec:
    return RobotSpec(
        name="panda",
        title="Franka Emika Panda",
        urdf=MODELS_DIR / "panda.urdf",
        base_link="panda_link0",
        flange_frame="panda_link8",
        joint_names=tuple(f"panda_joint{i}" for i in range(1, 8)),
        q_lower=np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]),
        q_upper=np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]),
        v_max=np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]),
        a_max=np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]),
        j_max=np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]),
        q_home=np.array(HOME["panda"]),
        writing_area=WritingArea(centre=AREA_CENTRE["panda"]),
        notes="Franka's published modified DH parameters and joint limits; jerk limits from libfranka's "
        "table for this arm (FER).",
    )


def _ur5e() -> RobotSpec:
    return RobotSpec(
        name="ur5e",
        title="Universal Robots UR5e",
        urdf=MODELS_DIR / "ur5e.urdf",
        base_link="base_link",
        flange_frame="tool0",
        joint_names=UR5E_JOINT_NAMES,
        q_lower=np.array([-2 * math.pi] * 6),
        q_upper=np.array([2 * math.pi] * 6),
        v_max=np.array([math.pi] * 6),
        a_max=np.array([5.0, 5.0, 5.0, 8.0, 8.0, 8.0]),
        j_max=np.array([2500.0, 2500.0, 2500.0, 4000.0, 4000.0, 4000.0]),
        q_home=np.array(HOME["ur5e"]),
        writing_area=WritingArea(centre=AREA_CENTRE["ur5e"]),
        base_rpy=(0.0, 0.0, math.pi),
        notes="UR's published standard DH parameters, +-2 pi rad and 180 deg/s on every joint. UR "
        "publishes no joint acceleration limits: 5 rad/s^2 (shoulder, elbow) and 8 rad/s^2 (wrists) are "
        "a conservative choice (UR's controller allows joint accelerations up to about 14 rad/s^2). "
        "UR publishes no jerk limits either: 500 1/s times the acceleration limit (Franka's rule), "
        "2500 and 4000 rad/s^3, below Franka FR3's uniform 5000. "
        "The base is turned 180 deg about z so that the arm works toward world +x.",
    )


# Home poses: the pen vertical (tip down), tip ``hover_m`` above the writing-area centre,
# elbow up. Found once with Drake's InverseKinematics (see tests/robots/test_registry.py, which
# checks them with forward kinematics).
HOME: dict[str, list[float]] = {
    "iiwa": [0.0, 0.953547270507, 0.0, -1.488653386647, 0.0, 0.699391996435, 0.0],
    "panda": [0.0, 0.356489650085, 0.0, -2.3885725335, 0.0, 2.745062183584, 0.785],
    "ur5e": [-0.244801385188, -1.175706184133, 1.986051508899, -2.381141651561, -1.570796326795, 0.0],
}

# Centres of the writing areas (paper surface; the table top is at z = 0 and the paper 1 mm
# thick), chosen where the pen-vertical task Jacobian is well conditioned over the whole area
# and the joints stay clear of their limits.
AREA_CENTRE: dict[str, tuple[float, float, float]] = {
    "iiwa": (0.6, 0.0, 0.001),
    "panda": (0.5, 0.0, 0.001),
    "ur5e": (0.55, 0.0, 0.001),
}

_FACTORIES = {"iiwa": _iiwa, "panda": _panda, "ur5e": _ur5e}


def robot_names() -> list[str]:
    """Names of the known robots, in the registry's order."""
    return list(_FACTORIES)


@cache
def _spec(name: str) -> RobotSpec:
    return _FACTORIES[name]()


def get_robot(name: str) -> RobotSpec:
    """The :class:`RobotSpec` of robot ``name`` (one shared, immutable instance per name).

    Raises
    ------
    UnknownRobotError
        ``name`` is not a known robot (exit code 2); the message lists the valid names.
    """
    if not isinstance(name, str) or name not in _FACTORIES:
        raise UnknownRobotError(str(name), robot_names())
    return _spec(name)
