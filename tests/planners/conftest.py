"""Shared planners fixtures: one reusable planner per robot, random reachable pen paths, and the
compiled kernels (``cscan``, ``cjerk``)."""

from __future__ import annotations

import importlib
import os
from types import ModuleType

import numpy as np
import pytest

from planners import _accel
from planners.demo_paths import random_stroke
from planners.ik import JointPath
from planners.pen_plan import PenPlan, digit_scale
from planners.planner import Planner
from robots.registry import RobotSpec, get_robot, robot_names

_PLANNERS: dict[str, Planner] = {}


def _planner_for(name: str) -> Planner:
    """A planner per robot, built once per test session (setup is not what is tested)."""
    if name not in _PLANNERS:
        _PLANNERS[name] = Planner(get_robot(name))
    return _PLANNERS[name]


@pytest.fixture
def planner_for():
    """``planner_for(name) -> Planner`` (shared within the session)."""
    return _planner_for


@pytest.fixture(params=robot_names())
def planner(request) -> Planner:
    return _planner_for(request.param)


@pytest.fixture
def make_random_plan():
    """``make_random_plan(planner, rng) -> PenPlan``: random reachable strokes (see below)."""
    return random_pen_plan


def random_strokes(rng: np.random.Generator) -> list[np.ndarray]:
    """1-3 smooth random strokes in one 40 x 40 pixel frame, 40-301 samples each."""
    return [random_stroke(rng, n=int(rng.integers(40, 302))) for _ in range(int(rng.integers(1, 4)))]


def random_pen_plan(planner: Planner, rng: np.random.Generator) -> PenPlan:
    """Random strokes, 2-6 cm tall, placed anywhere inside the robot's writing area."""
    strokes = random_strokes(rng)
    m = digit_scale(strokes, float(rng.uniform(0.02, 0.06)))
    pts = np.concatenate(strokes)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    w, h = planner.spec.writing_area.size_m
    room = 0.45 * (np.array([w, h]) - (hi - lo) * m)
    du, dv = rng.uniform(-room, room)
    centre = 0.5 * (lo + hi) - np.array([du / m, -dv / m])  # shifts the ink by (du, dv) on the paper
    return planner.place(strokes, m_per_px=m, centre_px=(float(centre[0]), float(centre[1])))


def joint_path_of(spec: RobotSpec, q, points=None, pen_down=None, breaks=None) -> JointPath:
    """A joint path of waypoints ``q`` (K, n) (rad) with tip points (K, 3) (m; default zeros), pen
    flags (default up) and breaks (default the ends), exact IK (zero errors)."""
    q = np.asarray(q, float)
    k = len(q)
    return JointPath(
        q=q,
        points=np.zeros((k, 3)) if points is None else np.asarray(points, float),
        pen_down=np.zeros(k, bool) if pen_down is None else np.asarray(pen_down, bool),
        breaks=np.array([0, k - 1] if breaks is None else breaks),
        normal=np.array([0.0, 0.0, 1.0]),
        tip_error_m=np.zeros(k),
        axis_error_rad=np.zeros(k),
        n_fallback=0,
        joint_names=spec.joint_names,
    )


@pytest.fixture
def make_joint_path():
    """``make_joint_path(spec, q, points=None, pen_down=None, breaks=None) -> JointPath``."""
    return joint_path_of


@pytest.fixture
def tiny_moves() -> tuple[RobotSpec, JointPath]:
    """A UR5e path of repeated waypoints, a piece that does not move at all and a 1 um step
    (breaks 0, 2, 3, 5): one piece to time."""
    spec = get_robot("ur5e")
    q0 = spec.q_home
    p0 = np.array([0.55, 0.0, 0.001])
    q = np.array([q0, q0, q0, q0 + 1e-6, q0 + 1e-6, q0 + 1e-6])
    pts = np.array([p0, p0, p0, p0 + [1e-6, 0, 0], p0 + [1e-6, 0, 0], p0 + [1e-6, 0, 0]])
    return spec, joint_path_of(spec, q, pts, breaks=[0, 2, 3, 5])


def _compiled(name: str) -> ModuleType:
    """``planners.<name>``, imported directly (also under HANDWRITE_NO_C=1). Missing, it fails the
    test where ``HANDWRITE_REQUIRE_C=1`` (.ci/run sets it where a C compiler is present: a skip
    there would hide a broken build) and skips it elsewhere."""
    try:
        return importlib.import_module(f"planners.{name}")
    except ImportError as exc:
        if os.environ.get("HANDWRITE_REQUIRE_C") == "1":
            pytest.fail(
                f"planners.{name} is not built ({exc}) but HANDWRITE_REQUIRE_C=1: the install lost the C extension"
            )
        pytest.skip(f"planners.{name} is not built ({exc}; no C compiler at install?): the Python path only")


@pytest.fixture(scope="module")
def cscan() -> ModuleType:
    """The compiled ``planners._cscan`` (see :func:`_compiled`)."""
    return _compiled("_cscan")


@pytest.fixture(scope="module")
def cjerk() -> ModuleType:
    """The compiled ``planners._cjerk`` (see :func:`_compiled`)."""
    return _compiled("_cjerk")


def _same_bytes(a, b) -> bool:
    """The same shape, dtype and bytes (tuples element by element)."""
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(_same_bytes(x, y) for x, y in zip(a, b))
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.fixture
def both_ways(monkeypatch):
    """``both_ways(module, fn, *args, fields=None)``: ``fn(*args)`` with the compiled ``module``
    as ``planners._accel``'s name for it, then with None there (the Python code); asserts that
    both give the same bytes (of each of ``fields`` for a dataclass result) and returns the
    compiled result."""

    def run(module: ModuleType, fn, *args, fields: tuple[str, ...] | None = None):
        name = module.__name__.rsplit(".", 1)[-1].lstrip("_")
        monkeypatch.setattr(_accel, name, module)
        compiled = fn(*args)
        monkeypatch.setattr(_accel, name, None)
        python = fn(*args)
        monkeypatch.setattr(_accel, name, module)
        if fields is None:
            assert _same_bytes(compiled, python)
        else:
            assert [f for f in fields if not _same_bytes(getattr(compiled, f), getattr(python, f))] == []
        return compiled

    return run
