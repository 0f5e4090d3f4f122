"""report.json of a run (:func:`build_report`) and its human summary (:func:`summary`), built from
the stages' values (:mod:`handwriting.stages`); the keys are listed in
:mod:`handwriting.pipeline`'s docstring and CONTRACT.md."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from handwriting.stages import TIMED_STAGES, Job, Measured, Planned, Predicted, Read, Simulated, stroke_digits

if TYPE_CHECKING:
    from robots.registry import WritingArea

__all__ = ["build_report", "digit_entries", "summary"]

#: The tracking figures and pen counts each digit's entry keeps of its part of the run.
DIGIT_TRACKING = ("tip_rms_mm", "tip_max_mm", "ink_dtw_mm")
DIGIT_PEN = ("strokes_planned", "strokes_drawn", "down_contact_fraction", "up_contact_fraction")


def finite_or_none(x: Any) -> Any:
    """``x``, or None for a float that is not finite (JSON has no NaN or infinity)."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _digit_layout(i: int, read: Read, predicted: Predicted, planned: Planned, area: WritingArea) -> dict[str, Any]:
    """Digit ``i``'s entry without its measures: its line, ink and path boxes (image px),
    strokes, planned box on the paper (mm, u right / v up from the area's centre), height (mm)."""
    pen_plan = planned.pen_plan
    lines = getattr(read.digits, "lines", None)  # segment.Digits: the line of writing of each digit
    d, stroke = read.digits[i], predicted.paths[i]
    sids = [j for j, dd in enumerate(stroke_digits(len(read.digits))) if dd == i]
    pts = np.concatenate([pen_plan.stroke_points(j) for j in sids])
    uv = area.paper_coordinates(pts) * 1e3
    entry: dict[str, Any] = {"index": i, "line": int(lines[i]) if lines is not None else 0}
    entry.update(
        {
            "box_px": [float(v) for v in d.ink_bbox],
            "path_box_px": [float(v) for v in (*stroke.min(axis=0), *stroke.max(axis=0))],
            "strokes": {
                "count": len(sids),
                "indices": sids,
                "waypoints": int(sum(np.count_nonzero(pen_plan.stroke_id == j) for j in sids)),
            },
            "paper_box_mm": [float(v) for v in (*uv.min(axis=0), *uv.max(axis=0))],
            "height_mm": float(np.ptp(stroke[:, 1]) * planned.m_per_px * 1e3),
            "tracking": None,
            "pen": None,
        }
    )
    return entry


def digit_entries(
    job: Job, read: Read, predicted: Predicted, planned: Planned, measured: Measured
) -> list[dict[str, Any]]:
    """The ``digits`` entries of report.json, in reading order; ``tracking`` and ``pen`` measured
    over each digit's part of the run (null without the simulation)."""
    out = []
    for i in range(len(read.digits)):
        entry = _digit_layout(i, read, predicted, planned, job.spec.writing_area)
        if measured.digits is not None:
            td = measured.digits[i]
            entry["tracking"] = {k: finite_or_none(td["tracking"][k]) for k in DIGIT_TRACKING}
            entry["pen"] = {k: td["pen"][k] for k in DIGIT_PEN}
        out.append(entry)
    return out


def _simulation_entry(simulated: Simulated) -> dict[str, Any]:
    """report.json's ``simulation``: simulated, wall and CPU time, real-time rate, settings and
    the simulator's controller and plant."""
    r = simulated.result
    return {
        "simulated_s": float(r.times[-1]) if r.n_samples else 0.0,
        "wall_s": r.wall_time_s,
        "cpu_s": r.cpu_time_s,
        "real_time_rate": r.real_time_rate,
        "settings": r.settings.to_dict(),
        **simulated.description,
    }


def build_report(
    job: Job,
    default_style: str | None,
    read: Read,
    predicted: Predicted,
    planned: Planned,
    simulated: Simulated | None,
    measured: Measured,
    timing: dict[str, float],
) -> dict[str, Any]:
    """report.json of a run (``timing``: its ``timing_s``; ``total`` is added when it is written).
    ``default_style``: the model's, reported when the run asks for none."""
    cfg, m_per_px = job.cfg, planned.m_per_px
    report: dict[str, Any] = {
        "robot": job.spec.name,
        "image": str(job.image),
        "model": str(cfg.model) if cfg.model else "shipped",
        "style": cfg.style or default_style,
        "refined": cfg.refine,
        "seed": cfg.seed,
        "timing_s": timing,
        "trajectory": planned.plan.trajectory_report(cfg.rate_hz),
        "planning": planned.plan.planning_report(),
        "tracking": None,
        "pen": None,
        "simulation": None,
        "digits": digit_entries(job, read, predicted, planned, measured),
        "scaled_down": planned.scaled_down,
        "digit_height_mm": float(np.median([np.ptp(s[:, 1]) for s in predicted.paths]) * m_per_px * 1e3),
        "requested_digit_height_mm": planned.height_m * 1e3,
        "mm_per_px": m_per_px * 1e3,
    }
    if measured.whole is not None and simulated is not None:
        report["tracking"] = {k: finite_or_none(v) for k, v in measured.whole["tracking"].items()}
        report["pen"] = measured.whole["pen"]
        report["simulation"] = _simulation_entry(simulated)
    return report


def _tracking_lines(r: dict[str, Any]) -> list[str]:
    """The summary's tracking, contact and controller lines (one line without the simulation)."""
    tk = r.get("tracking") or {}
    pen = r.get("pen") or {}
    if tk.get("tip_rms_mm") is None:
        return ["no simulation (--no-sim): tracking and contact not measured"]
    sim = r.get("simulation") or {}
    lines = [
        f"tracking: tip {tk['tip_rms_mm']:.3f} mm rms / {tk['tip_max_mm']:.3f} mm max, "
        f"ink vs plan DTW {tk['ink_dtw_mm']:.3f} mm, joints {tk['joint_rms_rad']:.2e} rad rms; "
        f"strokes drawn {pen['strokes_drawn']}/{pen['strokes_planned']}, "
        f"contact {100 * pen['down_contact_fraction']:.1f} % pen-down / "
        f"{100 * pen['up_contact_fraction']:.2f} % pen-up"
        + (f"; simulated {sim['real_time_rate']:.1f}x real time" if sim.get("real_time_rate") else "")
    ]
    if sim.get("controller"):
        c = sim["controller"]
        lines.append(
            f"controller: {c['name']}, {c['rate_hz']:g} Hz; the peak torque "
            f"{100 * tk.get('max_torque_ratio', 0.0):.0f} % of the drives' limit"
        )
    return lines


def summary(r: dict[str, Any], out_dir: Path, files: list[Path]) -> str:
    """A short human summary of report ``r``: duration, tracking figures, where the files are."""
    tr = r["trajectory"]
    digits = r.get("digits") or []
    n = len(digits)
    what = f"{n} digit{'s' if n != 1 else ''}"
    lines = [
        f"{r['robot']}: wrote {what}, {r['digit_height_mm']:.1f} mm tall, in {tr['duration_s']:.2f} s of motion; "
        f"limits used: velocity {tr['max_velocity_ratio']:.3f}, acceleration {tr['max_acceleration_ratio']:.3f}",
    ]
    if r.get("scaled_down"):
        lines.append(f"scaled down to fit the writing area (asked for {r['requested_digit_height_mm']:.1f} mm digits)")
    lines += _tracking_lines(r)
    t = r["timing_s"]
    lines.append("time: " + ", ".join(f"{k} {t[k]:.2f} s" for k in (*TIMED_STAGES, "total") if k in t))
    lines.append(f"files: {out_dir}/ ({', '.join(p.name for p in files)})")
    return "\n".join(lines)
