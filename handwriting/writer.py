"""The one writer of a run's files: every member of the set (:data:`handwriting.pipeline.OUTPUT_FILES`)
goes into the output set's temporary folder, report.json last, and the set is published as a
whole (:mod:`handwriting.publish`: stale members of an earlier set go). An OSError on the way is
the typed output error (exit 2, or 3 for a full disk) and leaves no file behind."""

from __future__ import annotations

import json
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from handwriting.stages import Job, Planned, Predicted, Read, Ready, Simulated, StageClock

if TYPE_CHECKING:
    from handwriting.publish import OutputSet

__all__ = ["output_set", "write_files", "publish"]


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_json(path: Path, obj: Any) -> None:
    """``obj`` as indented JSON (NumPy scalars and arrays, paths as plain values)."""
    path.write_text(json.dumps(obj, indent=2, default=_json_default) + "\n")


@contextmanager
def output_set(job: Job, members: Iterable[str], clock: StageClock) -> Iterator[OutputSet]:
    """The run's :class:`~handwriting.publish.OutputSet` (its temporary folder made), closed on
    the way out. A failure inside ends an open progress line first; an OSError becomes the
    typed output error."""
    from handwriting.publish import OutputSet, output_error

    outset = OutputSet(job.out_dir, tuple(members)).open()
    try:
        yield outset
    except OSError as exc:
        clock.abort()
        raise output_error(exc, f"the output files to {str(job.out_dir)!r}") from exc
    except BaseException:
        clock.abort()  # end an open progress line: the error line must start a line
        raise
    finally:
        outset.close()


def _write_plan_files(tmp: Path, job: Job, ready: Ready, planned: Planned) -> None:
    """joints.csv, path.csv, joints_bag/ (at ``--rate``) and path.svg (the pen-down strokes, mm)."""
    from planners.export import paper_strokes_mm, write_joint_bag, write_path_svg
    from planners.trajectory import write_joints_csv, write_path_csv

    traj, rate, area = planned.plan.trajectory, job.cfg.rate_hz, job.spec.writing_area
    write_joints_csv(traj, tmp / "joints.csv", rate_hz=rate)
    t_path, tip, pen = ready.planner.tip_path(traj, rate_hz=rate)
    write_path_csv(tmp / "path.csv", t_path, tip, pen)
    write_joint_bag(traj, tmp / "joints_bag", rate_hz=rate)
    pen_plan = planned.pen_plan
    strokes_mm = paper_strokes_mm([pen_plan.stroke_points(j) for j in range(pen_plan.n_strokes)], area)
    width_m, height_m = area.size_m
    write_path_svg(tmp / "path.svg", strokes_mm, (1e3 * width_m, 1e3 * height_m))


def _write_dmp_json(tmp: Path, ready: Ready, read: Read, predicted: Predicted) -> None:
    """dmp.json: the first digit's DMP at the top level, every digit's under ``digits``."""
    from handwriting.dmp import DMP

    dmp_cfg = ready.model.dmp_config
    docs = [DMP(p.astype(np.float64), dmp_cfg).to_json_dict() for p in predicted.traced.params]
    dmp_json = dict(docs[0])
    dmp_json["digits"] = [dict(d, box_px=list(digit.ink_bbox)) for d, digit in zip(docs, read.digits)]
    write_json(tmp / "dmp.json", dmp_json)


def _draw(
    tmp: Path, job: Job, ready: Ready, predicted: Predicted, planned: Planned, simulated: Simulated | None
) -> None:
    """drawing.png (input, predicted path and the simulated ink, or the planned path with
    ``--no-sim``) and, with the simulation and recording, recording.html."""
    from handwriting.image_files import read_image
    from robots.replay import draw_picture, draw_run_picture

    picture = read_image(job.image)
    if simulated is not None:
        draw_run_picture(picture, predicted.paths, simulated.result, job.spec, tmp / "drawing.png")
        if job.cfg.record:
            ready.record(simulated.result, tmp / "recording.html")
        return
    pen_plan, area = planned.pen_plan, job.spec.writing_area
    planned_mm = [area.paper_coordinates(pen_plan.stroke_points(j)) * 1e3 for j in range(pen_plan.n_strokes)]
    draw_picture(
        picture,
        predicted.paths,
        [],
        tmp / "drawing.png",
        planned_on_paper=planned_mm,
        title="--no-sim: nothing was simulated, the right panel shows the planned path (red) only",
    )


def write_files(
    tmp: Path,
    job: Job,
    ready: Ready,
    read: Read,
    predicted: Predicted,
    planned: Planned,
    simulated: Simulated | None,
    clock: StageClock,
) -> None:
    """Every member but report.json into ``tmp``: the CSV, bag, SVG and JSON files (``write``),
    then drawing.png and recording.html on a progress line (``record``; ``write`` with
    ``--no-sim``, where nothing is recorded and drawing.png shows the plan)."""
    t0 = time.perf_counter()
    _write_plan_files(tmp, job, ready, planned)
    _write_dmp_json(tmp, ready, read, predicted)
    clock.add("write", time.perf_counter() - t0)
    t0 = time.perf_counter()
    clock.start("drawing.png" + (" and the meshcat replay" if simulated is not None and job.cfg.record else ""))
    _draw(tmp, job, ready, predicted, planned, simulated)
    dt = time.perf_counter() - t0
    clock.add("record" if simulated is not None else "write", dt)
    clock.end(f"{dt:.2f} s")


def publish(outset: OutputSet, report: dict[str, Any], clock: StageClock) -> list[Path]:
    """Write report.json (``timing_s.total``: the run's wall time until now) and publish the set;
    returns the published members."""
    report["timing_s"]["total"] = clock.elapsed()
    write_json(outset.tmp / "report.json", report)
    return outset.publish()
