"""Measures of a simulated writing run: tracking, tip and ink errors, contact, torques.

Pure array functions of a :class:`robots.sim_result.SimResult` (split out of
``robots/simulate.py``, which re-exports them): :func:`measure` gives a :class:`TrackingReport`;
:func:`runs`, :func:`paper_coordinates`, :func:`resample_polyline` and
:func:`dtw_mean_distance` are the helpers it is made of. Units: m and rad in, mm in the report
where named ``_mm``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from common.dtw import dtw_mean_distance
from common.polyline import resample_spacing as resample_polyline
from robots.registry import RobotSpec, WritingArea

if TYPE_CHECKING:  # pragma: no cover - types only
    from robots.sim_result import SimResult

__all__ = [
    "TrackingReport",
    "measure",
    "torque_measures",
    "runs",
    "paper_coordinates",
    "resample_polyline",
    "dtw_mean_distance",
    "DTW_SPACING_M",
]


@dataclass(frozen=True)
class TrackingReport:
    """How well one simulated run wrote what was planned.

    Attributes
    ----------
    joint_rms_rad, joint_max_rad : float
        RMS over all samples and joints, and largest absolute value, of ``q - q_cmd``.
    tip_rms_mm, tip_max_mm : float
        Tip error while drawing: distance in the plane of the paper between the simulated and
        the planned on-paper tip at the same time, over the samples where the plan has the pen
        down (mm). The commanded pen-down depth is normal to the paper and not an error.
    tip_depth_mm : float
        Mean depth of the tip below the paper surface while in contact (mm).
    ink_dtw_mm : float
        DTW between the ink and the planned pen path in the paper plane (mm); see
        :func:`measure`.
    down_contact_fraction, up_contact_fraction : float
        Fraction of the pen-down (pen-up) time during which the tip is in contact.
    strokes_planned, strokes_drawn : int
        Pen-down runs of the plan; separate ink strokes (runs of contact).
    stroke_contact_fractions : tuple[float, ...]
        For each planned stroke, the fraction of its time in contact.
    max_force_n, mean_force_n : float
        Largest normal force, and mean force while in contact (N).
    max_torque_ratio : float
        Largest ``|tau_cmd| / effort_limit`` over the joints and the samples of the run: the
        controller's commanded torque against the drive's limit (above 1: the drive saturates).
        0 for a run without torque records.
    saturated_fraction : float
        Fraction of the samples at which at least one joint's commanded torque exceeds its
        effort limit (the drive applies the limit instead).

    Every figure depends on the simulated run only (no wall-clock times), so the same input
    gives the same report; the run's speed is in :class:`SimResult`.
    """

    joint_rms_rad: float
    joint_max_rad: float
    tip_rms_mm: float
    tip_max_mm: float
    tip_depth_mm: float
    ink_dtw_mm: float
    down_contact_fraction: float
    up_contact_fraction: float
    strokes_planned: int
    strokes_drawn: int
    stroke_contact_fractions: tuple[float, ...]
    max_force_n: float
    mean_force_n: float
    max_torque_ratio: float = 0.0
    saturated_fraction: float = 0.0

    def to_dict(self) -> dict:
        """CONTRACT's ``tracking`` and ``pen`` entries of ``report.json`` (plus a few more keys)."""
        return {
            "tracking": {
                "joint_rms_rad": self.joint_rms_rad,
                "joint_max_rad": self.joint_max_rad,
                "tip_rms_mm": self.tip_rms_mm,
                "tip_max_mm": self.tip_max_mm,
                "ink_dtw_mm": self.ink_dtw_mm,
                "tip_depth_mm": self.tip_depth_mm,
                "max_torque_ratio": self.max_torque_ratio,
                "saturated_fraction": self.saturated_fraction,
            },
            "pen": {
                "strokes_planned": self.strokes_planned,
                "strokes_drawn": self.strokes_drawn,
                "down_contact_fraction": self.down_contact_fraction,
                "up_contact_fraction": self.up_contact_fraction,
                "stroke_contact_fractions": list(self.stroke_contact_fractions),
                "max_force_n": self.max_force_n,
                "mean_force_n": self.mean_force_n,
            },
        }


def runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges ``[start, end)`` of the runs of True in a (S,) bool array."""
    f = np.asarray(flags, bool).astype(np.int8)
    d = np.diff(np.r_[0, f, 0])
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def paper_coordinates(points: np.ndarray, area: WritingArea) -> np.ndarray:
    """World points (M, 3) to paper coordinates (M, 2) in m: :meth:`WritingArea.paper_coordinates`."""
    return area.paper_coordinates(points)


DTW_SPACING_M = 1.0e-4


def torque_measures(tau_cmd: np.ndarray | None, effort_limit: np.ndarray | None) -> tuple[float, float]:
    """``(max_torque_ratio, saturated_fraction)`` of commanded torques (S, n) against limits (n,).

    See :class:`TrackingReport`. No torques (None or no samples) gives ``(0.0, 0.0)``.
    """
    if tau_cmd is None or effort_limit is None or len(tau_cmd) == 0:
        return 0.0, 0.0
    ratio = np.abs(np.asarray(tau_cmd, float)) / np.asarray(effort_limit, float)
    return float(np.max(ratio)), float(np.mean(np.any(ratio > 1.0, axis=1)))


def measure(result: SimResult, planned_tip_on_paper: np.ndarray | None, spec: RobotSpec) -> TrackingReport:
    """Tracking, tip and ink measures of a run.

    Parameters
    ----------
    result : SimResult
    planned_tip_on_paper : np.ndarray or None
        (S, 3) planned tip positions at ``result.times`` (m, world), on the paper while the
        plan has the pen down; None uses ``result.planned_tip``.
    spec : RobotSpec
        The robot (its writing area gives the paper plane).

    Returns
    -------
    TrackingReport

    Notes
    -----
    Ink DTW: the planned pen path is the planned tip over each pen-down run, the ink is the
    simulated tip over each run of contact; both are projected onto the paper plane, each
    stroke is resampled uniformly by arc length every 0.1 mm (so slow and fast parts weigh
    the same and the sampling adds at most ~0.03 mm), and the strokes are concatenated in
    drawing order into one sequence per side. The figure is the DTW's mean distance between
    matched points (:func:`dtw_mean_distance`), in mm. No ink at all gives ``inf``.
    """
    planned = result.planned_tip if planned_tip_on_paper is None else np.asarray(planned_tip_on_paper, float)
    if planned.shape != result.tip.shape:
        raise ValueError(f"planned tip path must have shape {result.tip.shape}, got {planned.shape}")
    area = spec.writing_area
    normal = area.normal
    t_end = result.duration
    in_traj = result.times <= t_end + 1e-9
    ej = (result.q - result.q_cmd)[in_traj]
    joint_rms = float(np.sqrt(np.mean(ej**2))) if ej.size else 0.0
    joint_max = float(np.max(np.abs(ej))) if ej.size else 0.0

    down = result.pen_down
    up = ~down
    contact = result.in_contact
    diff = result.tip - planned
    inplane = diff - np.outer(diff @ normal, normal)
    e = np.linalg.norm(inplane, axis=1)[down]
    tip_rms = float(np.sqrt(np.mean(e**2)) * 1e3) if e.size else 0.0
    tip_max = float(np.max(e) * 1e3) if e.size else 0.0
    depth = (area.z - result.tip[contact] @ normal) if np.any(contact) else np.zeros(0)

    planned_runs = runs(down)
    stroke_fracs = tuple(float(np.mean(contact[a:b])) for a, b in planned_runs)
    plan_seq = [resample_polyline(paper_coordinates(planned[a:b], area), DTW_SPACING_M) for a, b in planned_runs]
    ink_seq = [resample_polyline(paper_coordinates(s, area), DTW_SPACING_M) for s in result.ink]
    if plan_seq and ink_seq:
        dtw = dtw_mean_distance(np.concatenate(ink_seq), np.concatenate(plan_seq)) * 1e3
    elif not plan_seq and not ink_seq:
        dtw = 0.0
    else:
        dtw = float("inf")
    f_c = result.contact_force[contact]
    torque_ratio, saturated = torque_measures(getattr(result, "tau_cmd", None), getattr(result, "effort_limit", None))
    return TrackingReport(
        joint_rms_rad=joint_rms,
        joint_max_rad=joint_max,
        tip_rms_mm=tip_rms,
        tip_max_mm=tip_max,
        tip_depth_mm=float(np.mean(depth) * 1e3) if depth.size else 0.0,
        ink_dtw_mm=float(dtw),
        down_contact_fraction=float(np.mean(contact[down])) if np.any(down) else 1.0,
        up_contact_fraction=float(np.mean(contact[up])) if np.any(up) else 0.0,
        strokes_planned=len(planned_runs),
        strokes_drawn=len(result.ink),
        stroke_contact_fractions=stroke_fracs,
        max_force_n=float(np.max(result.contact_force)) if result.n_samples else 0.0,
        mean_force_n=float(np.mean(f_c)) if f_c.size else 0.0,
        max_torque_ratio=torque_ratio,
        saturated_fraction=saturated,
    )
