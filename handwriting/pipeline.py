"""The one place where the stages are chained: image -> DMP -> plan -> simulation -> files.

::

    image file --preprocess--> Input40 (one per digit) --model--> DMP (55) --rollout--> PixelPath
        --map to the image frame--> strokes (image px) --place, IK, retime--> Plan
        --simulate--> SimResult --measure--> TrackingReport
    files: joints.csv, path.csv, dmp.json, report.json, recording.html, drawing.png

Every file is written to a temporary folder beside the output folder and moved into place
only when the whole run has succeeded, so a failed run leaves no partial files.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from handwriting.errors import OutputError

__all__ = ["RunConfig", "RunResult", "Pipeline", "run", "OUTPUT_FILES"]

OUTPUT_FILES = ("joints.csv", "path.csv", "dmp.json", "report.json", "recording.html", "drawing.png")


@dataclass(frozen=True)
class RunConfig:
    """One run of ``handwrite IMAGE``.

    Attributes
    ----------
    image : Path
        The input image.
    robot : str
        Registry name of the arm (iiwa, panda, ur5e).
    out : Path or None
        Output folder (default ``handwrite-out/<image stem>/``).
    model : Path or None
        Model file (default: the shipped model).
    simulate, record : bool
        Run the contact simulation; write ``recording.html`` (needs ``simulate``).
    rate_hz : float
        Sample rate of ``joints.csv`` and ``path.csv``.
    seed : int
        Seeds NumPy and torch for the run (the stages are deterministic anyway).
    height_mm : float or None
        Height of one digit on the paper (default: the robot's setting).
    verbose : bool
        Print the stages to stderr as they run.
    """

    image: Path
    robot: str = "iiwa"
    out: Path | None = None
    model: Path | None = None
    simulate: bool = True
    record: bool = True
    rate_hz: float = 100.0
    seed: int = 0
    height_mm: float | None = None
    verbose: bool = False

    def out_dir(self) -> Path:
        return self.out if self.out is not None else Path("handwrite-out") / Path(self.image).stem


@dataclass
class RunResult:
    """What a run produced: the report (as written to report.json) and the files."""

    report: dict[str, Any]
    out_dir: Path
    files: list[Path] = field(default_factory=list)

    def summary(self) -> str:
        """A short human summary: duration, tracking figures, where the files are."""
        r = self.report
        tr = r["trajectory"]
        digits = r.get("digits") or []
        lines = [
            f"{r['robot']}: wrote {len(digits)} digit{'s' if len(digits) != 1 else ''} "
            f"({' '.join(str(d['label']) for d in digits)}) in {tr['duration_s']:.2f} s of motion; "
            f"limits used: velocity {tr['max_velocity_ratio']:.3f}, acceleration {tr['max_acceleration_ratio']:.3f}",
        ]
        tk = r.get("tracking") or {}
        pen = r.get("pen") or {}
        if tk.get("tip_rms_mm") is not None:
            lines.append(
                f"tracking: tip {tk['tip_rms_mm']:.3f} mm rms / {tk['tip_max_mm']:.3f} mm max, "
                f"ink vs plan DTW {tk['ink_dtw_mm']:.3f} mm, joints {tk['joint_rms_rad']:.2e} rad rms; "
                f"strokes drawn {pen['strokes_drawn']}/{pen['strokes_planned']}, "
                f"contact {100 * pen['down_contact_fraction']:.1f} % pen-down / "
                f"{100 * pen['up_contact_fraction']:.2f} % pen-up"
            )
        t = r["timing_s"]
        lines.append(
            "time: " + ", ".join(f"{k} {t[k]:.2f} s" for k in ("setup", "preprocess", "predict", "ik", "retime",
                                                                "simulate", "record", "total"))
        )
        lines.append(f"files: {self.out_dir}/ ({', '.join(p.name for p in self.files)})")
        return "\n".join(lines)


class _Stages:
    """Prints the stages as they run and keeps their wall times."""

    def __init__(self, verbose: bool, stream: IO[str] | None = None):
        self.verbose = verbose
        self.stream = stream or sys.stderr
        self.times: dict[str, float] = {}

    def run(self, key: str, text: str, fn, *args, **kwargs):
        if self.verbose:
            self.stream.write(f"handwrite: {text} ...")
            self.stream.flush()
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        dt = time.perf_counter() - t0
        self.times[key] = self.times.get(key, 0.0) + dt
        if self.verbose:
            self.stream.write(f" {dt:.2f} s\n")
            self.stream.flush()
        return out


def _check_out_dir(out: Path) -> None:
    """Refuse an output path that is a file, or a folder that cannot be created or written."""
    if out.exists() and not out.is_dir():
        raise OutputError(f"output path {str(out)!r} is a file, expected a folder")
    probe = out
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise OutputError(f"cannot create output folder {str(out)!r}: {str(probe)!r} is not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(f"output folder {str(probe)!r} is not writable")


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _finite_or_none(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _write_json(path: Path, obj: Any) -> None:
    path.write_text(json.dumps(obj, indent=2, default=_json_default) + "\n")


class Pipeline:
    """The stages of a run for one robot and model, with the one-off setup done once.

    Parameters
    ----------
    robot : str
        Registry name.
    model : Path or None
        Model file (None: the shipped model).
    simulate : bool
        Build the simulator too.
    """

    def __init__(self, robot: str = "iiwa", model: Path | None = None, *, simulate: bool = True):
        import torch

        from handwriting.models import load_model
        from planners.planner import Planner
        from robots.registry import get_robot

        # One image at a time: a single thread is fastest, and idle OpenMP workers would
        # otherwise spin and slow the planning and simulation stages that follow.
        torch.set_num_threads(1)
        self.spec = get_robot(robot)
        self.model = load_model(model)
        self.planner = Planner(self.spec)
        # Warm-up (one-off setup): the first forward pass and the first plan pay lazy
        # initialisation inside torch, toppra and SciPy; the timed stages should not.
        self.model.predict_dmp(np.zeros((1, 40, 40), np.float32))
        from planners.demo_paths import demo_digit

        self.planner.plan([demo_digit("1")])
        self.simulator = None
        if simulate:
            from robots.simulate import Simulator

            self.simulator = Simulator(self.spec)

    # ---- stages, each a function of plain values -------------------------------------------

    @staticmethod
    def preprocess(image: Path | np.ndarray):
        """The digits of the image, left to right: a list of ``Preprocessed``."""
        from handwriting.images import preprocess_details, preprocess_digits

        digits = preprocess_digits(image)
        return digits if digits else [preprocess_details(image)]

    def predict(self, inputs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """DMP parameters (N, 55) and their roll-outs (N, 301, 2) in network pixels."""
        params = self.model.predict_dmp(inputs)
        from handwriting.dmp import rollout

        return params, rollout(params, self.model.dmp_config).astype(np.float64)


def run(cfg: RunConfig, *, pipeline: Pipeline | None = None) -> RunResult:
    """Run ``handwrite IMAGE`` end to end and write the output files.

    Raises
    ------
    HandwriteError subclasses (exit code 2) for bad input; planners / robots errors for plans
    or simulations that cannot be carried out (exit code 3).
    """
    from handwriting.dmp import DMP
    from handwriting.images import map_points, read_image

    t_start = time.perf_counter()
    np.random.seed(cfg.seed % 2**32)
    out_dir = cfg.out_dir()
    _check_out_dir(out_dir)
    image_path = Path(cfg.image)
    st = _Stages(cfg.verbose)

    # Validate the image before the expensive setup (bad input fails fast).
    picture = st.run("preprocess", f"reading {image_path}", read_image, image_path)
    digits = st.run("preprocess", "finding and preprocessing the digits", Pipeline.preprocess, image_path)

    if pipeline is None:
        import torch

        torch.manual_seed(cfg.seed)
        from robots.registry import get_robot

        get_robot(cfg.robot)  # an unknown robot is bad input: fail before loading anything
        pipeline = st.run("setup", f"loading the model and building the {cfg.robot} planner"
                          + (" and simulator" if cfg.simulate else ""),
                          Pipeline, cfg.robot, cfg.model, simulate=cfg.simulate)
    else:
        st.times["setup"] = 0.0
    spec = pipeline.spec

    inputs = np.stack([d.image for d in digits]).astype(np.float32)
    params, trajs_net = st.run("predict", f"predicting the pen motion of {len(digits)} digit(s)",
                               pipeline.predict, inputs)
    labels = [int(x) for x in pipeline.model.classify(inputs)] if hasattr(pipeline.model, "classify") else [None] * len(digits)
    strokes_img = [map_points(d.transform, tr) for d, tr in zip(digits, trajs_net)]

    # Scale: one digit is ``height`` tall on the paper (the median digit for a number).
    height_m = (cfg.height_mm / 1000.0) if cfg.height_mm is not None else spec.digit_height_m
    heights_px = [float(np.ptp(s[:, 1])) for s in strokes_img]
    ref_px = float(np.median(heights_px)) if heights_px else 1.0
    m_per_px = height_m / max(ref_px, 1e-6)
    scaled_down = False
    area_w, area_h = spec.writing_area.size_m
    all_pts = np.concatenate(strokes_img)
    span = np.ptp(all_pts, axis=0) * m_per_px
    fit = min(1.0, 0.9 * area_w / max(span[0], 1e-9), 0.9 * area_h / max(span[1], 1e-9))
    if fit < 1.0:
        m_per_px *= fit
        scaled_down = True

    t_ik0 = time.perf_counter()
    pen_plan = pipeline.planner.place(strokes_img, m_per_px=m_per_px)
    t_place = time.perf_counter() - t_ik0
    if cfg.verbose:
        sys.stderr.write("handwrite: inverse kinematics and TOPP-RA retiming ...")
        sys.stderr.flush()
    plan = pipeline.planner.plan_pen_plan(pen_plan, _t_place=t_place)
    st.times["ik"] = plan.timings["ik"]
    st.times["retime"] = plan.timings["retime"]
    if cfg.verbose:
        sys.stderr.write(f" {plan.timings['ik'] + plan.timings['retime']:.2f} s "
                         f"({plan.trajectory.duration:.2f} s of motion)\n")

    sim_result = tracking = None
    if cfg.simulate:
        sim_result = st.run("simulate", "simulating the arm writing (contact with the paper)",
                            pipeline.simulator.run, plan.trajectory)
        from robots.simulate import measure

        tracking = measure(sim_result, None, spec)
    st.times.setdefault("simulate", 0.0)

    # ---- write every file into a temporary folder, then move them into place -------------
    parent = out_dir.parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=parent))
    try:
        from planners.trajectory import write_joints_csv, write_path_csv

        write_joints_csv(plan.trajectory, tmp / "joints.csv", rate_hz=cfg.rate_hz)
        t_path, tip, pen = pipeline.planner.tip_path(plan.trajectory, rate_hz=cfg.rate_hz)
        write_path_csv(tmp / "path.csv", t_path, tip, pen)
        dmp_cfg = pipeline.model.dmp_config
        dmp_docs = [DMP(p.astype(np.float64), dmp_cfg).to_json_dict() for p in params]
        dmp_json = dict(dmp_docs[0])
        dmp_json["digits"] = [dict(d, box_px=list(digit.ink_bbox)) for d, digit in zip(dmp_docs, digits)]
        _write_json(tmp / "dmp.json", dmp_json)

        t_rec0 = time.perf_counter()
        if cfg.simulate:
            from robots.replay import draw_picture, record_html

            draw_picture(picture, strokes_img, sim_result, spec, tmp / "drawing.png")
            if cfg.record:
                if cfg.verbose:
                    sys.stderr.write("handwrite: recording the meshcat replay ...")
                    sys.stderr.flush()
                record_html(spec, sim_result, tmp / "recording.html")
                if cfg.verbose:
                    sys.stderr.write(f" {time.perf_counter() - t_rec0:.2f} s\n")
        st.times["record"] = time.perf_counter() - t_rec0 if cfg.simulate else 0.0

        timing = {k: float(st.times.get(k, 0.0)) for k in
                  ("setup", "preprocess", "predict", "ik", "retime", "simulate", "record")}
        timing["total"] = time.perf_counter() - t_start
        report: dict[str, Any] = {
            "robot": spec.name,
            "image": str(image_path),
            "model": str(cfg.model) if cfg.model else "shipped",
            "seed": cfg.seed,
            "timing_s": timing,
            "trajectory": plan.trajectory_report(cfg.rate_hz),
            "planning": plan.planning_report(),
            "tracking": None,
            "pen": None,
            "digits": [],
            "scaled_down": scaled_down,
            "digit_height_mm": height_m * 1000.0 * (fit if scaled_down else 1.0),
        }
        if tracking is not None:
            td = tracking.to_dict()
            report["tracking"] = {k: _finite_or_none(v) for k, v in td["tracking"].items()}
            report["pen"] = td["pen"]
        for i, (d, lab) in enumerate(zip(digits, labels)):
            report["digits"].append({"index": i, "label": lab, "box_px": [float(v) for v in d.ink_bbox]})
        _write_json(tmp / "report.json", report)

        out_dir.mkdir(parents=True, exist_ok=True)
        written = []
        for name in OUTPUT_FILES:
            src = tmp / name
            if src.exists():
                os.replace(src, out_dir / name)
                written.append(out_dir / name)
    except OSError as exc:
        raise OutputError(f"cannot write the output files to {str(out_dir)!r}: {exc.strerror or exc}") from exc
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    report["timing_s"]["total"] = time.perf_counter() - t_start
    return RunResult(report, out_dir, written)
