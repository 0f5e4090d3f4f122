"""Shared planners fixtures: one reusable planner per robot and random reachable pen paths."""

from __future__ import annotations

import numpy as np
import pytest

from planners.demo_paths import random_stroke
from planners.pen_plan import PenPlan, digit_scale
from planners.planner import Planner
from robots.registry import get_robot, robot_names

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
