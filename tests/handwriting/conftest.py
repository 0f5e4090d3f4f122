"""Fixtures shared by the end-to-end tests of the command (pipeline, numbers)."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="session")
def pipelines():
    """One :class:`~handwriting.pipeline.Pipeline` per robot, built on first use and reused by
    every test of the session (the one-off setup is the slow part)."""
    from handwriting.pipeline import Pipeline

    cache: dict = {}

    def get(robot: str) -> Pipeline:
        if robot not in cache:
            cache[robot] = Pipeline(robot)
        return cache[robot]

    return get


def _image_to_paper_mm(report: dict, points_px: np.ndarray) -> np.ndarray:
    """Map image pixels to paper mm the way the plan places the writing: one scale, image y
    down = paper v down, the bounding box of all planned strokes at the area's centre."""
    boxes = np.array([d["path_box_px"] for d in report["digits"]])
    cx = 0.5 * (boxes[:, 0].min() + boxes[:, 2].max())
    cy = 0.5 * (boxes[:, 1].min() + boxes[:, 3].max())
    s = report["mm_per_px"]
    return np.column_stack([(points_px[:, 0] - cx) * s, -(points_px[:, 1] - cy) * s])


@pytest.fixture(scope="session")
def image_to_paper_mm():
    """The function ``(report, points_px (N, 2)) -> (N, 2) mm`` (an independent re-derivation of
    the pipeline's layout, for checking it)."""
    return _image_to_paper_mm
