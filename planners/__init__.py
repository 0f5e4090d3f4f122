"""What turns a pen path into a trajectory an arm can run: placing strokes on the paper,
inverse kinematics, time-optimal retiming, the trajectory type and its files.

Imports are light: ``import planners`` loads nothing heavy; the names below are loaded on
first use. (The retimer is ``planners.retime.retime``: a package attribute ``retime`` would be
replaced by the submodule of that name as soon as it is imported.)
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

# The package's logger stays silent unless the application configures logging (library convention).
logging.getLogger(__name__).addHandler(logging.NullHandler())

if TYPE_CHECKING:  # what editors and type checkers see; at run time __getattr__ imports on first use
    from planners.ik import JointPath, JointPathSolver
    from planners.pen_plan import PenPlan, place_on_paper, place_strokes
    from planners.planner import Plan, Planner, PlannerSettings, plan_strokes
    from planners.trajectory import (
        JointSamples,
        JointTrajectory,
        LimitCheck,
        check_limits,
        read_joints_csv,
        read_path_csv,
        write_joints_csv,
        write_path_csv,
    )

__all__ = [
    "Plan",
    "Planner",
    "PlannerSettings",
    "plan_strokes",
    "PenPlan",
    "place_strokes",
    "place_on_paper",
    "JointPath",
    "JointPathSolver",
    "JointTrajectory",
    "JointSamples",
    "LimitCheck",
    "check_limits",
    "write_joints_csv",
    "read_joints_csv",
    "write_path_csv",
    "read_path_csv",
]

_WHERE = {
    "Plan": "planners.planner",
    "Planner": "planners.planner",
    "PlannerSettings": "planners.planner",
    "plan_strokes": "planners.planner",
    "PenPlan": "planners.pen_plan",
    "place_strokes": "planners.pen_plan",
    "place_on_paper": "planners.pen_plan",
    "JointPath": "planners.ik",
    "JointPathSolver": "planners.ik",
    "JointTrajectory": "planners.trajectory",
    "JointSamples": "planners.trajectory",
    "LimitCheck": "planners.trajectory",
    "check_limits": "planners.trajectory",
    "write_joints_csv": "planners.trajectory",
    "read_joints_csv": "planners.trajectory",
    "write_path_csv": "planners.trajectory",
    "read_path_csv": "planners.trajectory",
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        import importlib

        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'planners' has no attribute {name!r}")
