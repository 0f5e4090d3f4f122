"""The one place where the stages are chained: image -> DMP -> plan -> simulation -> files.

::

    image file --preprocess--> Input40 (one per digit) --model--> DMP (55) --rollout--> PixelPath
        --map to the image frame--> strokes (image px) --place, IK, retime--> Plan
        --simulate--> SimResult --measure--> TrackingReport
    files: joints.csv, path.csv, dmp.json, report.json, recording.html, drawing.png,
        joints_bag/ (rosbag2 of joints.csv's samples), path.svg (the pen-down strokes, mm)

Every file is written to a temporary folder inside the output folder and the set is published
as a whole only when the whole run has succeeded (:mod:`handwriting.publish`: report.json last,
an earlier run's other members removed), so a failed run leaves no partial files and the folder
never mixes two runs.

A number is written like a single digit: the image's digits (left to right, see
:func:`handwriting.segment.preprocess_digits`) go through the network together, each predicted
path is mapped back into the image's pixels, and all of them are placed with one scale (the
median digit is the digit height; smaller if the number would not fit 90 % of the writing
area: ``scaled_down``), so relative sizes, baseline and spacing stay as written. One pen plan
(pen-up hops between digits), one retimed trajectory, one simulation, one replay.

report.json, beyond CONTRACT.md's keys:

* ``timing_s``: also ``imports`` (loading OpenCV/SciPy and the image code's first call),
  ``measure`` (tracking figures, the whole run's and each digit's) and ``write`` (the CSV and
  JSON files; drawing.png too with ``--no-sim``); ``total`` is the whole run's wall time.
* ``digits``: one entry per digit, in reading order (top line first, each line left to right):
  ``index``, ``line`` (0 = the top line of writing), ``label`` (only when the model can
  classify), ``box_px`` (its ink in the image, x0 y0 x1 y1), ``path_box_px`` (its predicted path
  in the image), ``strokes`` (``count``, ``indices`` into the plan's strokes, ``waypoints``),
  ``paper_box_mm`` (its planned path on the paper, u right / v up from the area's centre),
  ``height_mm``, and ``tracking`` (``tip_rms_mm``, ``tip_max_mm``, ``ink_dtw_mm``) and ``pen``
  (``strokes_planned``, ``strokes_drawn``, ``down_contact_fraction``, ``up_contact_fraction``)
  measured over the digit's part of the run (its strokes and half the pen-up time on either
  side), null without the simulation.
* ``scaled_down``, ``digit_height_mm`` (the median digit as written), ``requested_digit_height_mm``,
  ``mm_per_px``; ``planning`` (waypoints, IK errors); ``simulation`` (simulated time, wall and
  CPU time of the physics, real-time rate, settings).
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from handwriting import progress
from handwriting.errors import OutputError

__all__ = ["RunConfig", "RunResult", "Pipeline", "run", "OUTPUT_FILES", "digit_windows", "slice_run"]

OUTPUT_FILES = (
    "joints.csv",
    "path.csv",
    "dmp.json",
    "report.json",
    "recording.html",
    "drawing.png",
    "joints_bag",
    "path.svg",
)
# every name a run may put in its output folder (files and folders): an earlier run's members
# that this run does not write are removed when its set is published (handwriting.publish)
KNOWN_MEMBERS = tuple(dict.fromkeys(OUTPUT_FILES + ("joints_bag", "path.svg")))


#: The run's timed stages, in order (report.json ``timing_s`` also has ``write`` and ``total``).
TIMED_STAGES = ("imports", "setup", "preprocess", "predict", "ik", "retime", "simulate", "record", "measure")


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
    style : str or None
        The pen convention a style-coded model writes in (``"human"``, ``"paper"``; None: the
        model's default, ``"human"`` for the shipped model).
    refine : bool
        Refine each predicted DMP on its digit's ink (:mod:`handwriting.refine`; ``--no-refine``
        turns it off).
    controller : str
        The simulated arm's controller: ``"real"`` (its real interface, gains and rate on its
        nominal model; :mod:`robots.control_params`) or ``"ideal"`` (exact inverse dynamics,
        kp 1e5, for comparison).
    verbose : bool
        Print the stages to stderr as they run.
    jerk_limit : bool
        Limit the joint jerk too (the robot's ``jerk_limits``; ``--no-jerk-limit``: TOPP-RA's
        jerk-free plan, for comparison).
    force : bool
        Write a picture that :mod:`handwriting.refuse` would refuse as holding no digit.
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
    style: str | None = None
    refine: bool = True
    controller: str = "real"
    verbose: bool = False
    jerk_limit: bool = True
    force: bool = False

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
        n = len(digits)
        labels = [str(d["label"]) for d in digits if d.get("label") is not None]
        what = f"{n} digit{'s' if n != 1 else ''}" + (f" ({''.join(labels)})" if len(labels) == n and n else "")
        lines = [
            f"{r['robot']}: wrote {what}, {r['digit_height_mm']:.1f} mm tall, in {tr['duration_s']:.2f} s of motion; "
            f"limits used: velocity {tr['max_velocity_ratio']:.3f}, acceleration {tr['max_acceleration_ratio']:.3f}",
        ]
        if r.get("scaled_down"):
            lines.append(
                f"scaled down to fit the writing area (asked for {r['requested_digit_height_mm']:.1f} mm digits)"
            )
        tk = r.get("tracking") or {}
        pen = r.get("pen") or {}
        if tk.get("tip_rms_mm") is not None:
            sim = r.get("simulation") or {}
            lines.append(
                f"tracking: tip {tk['tip_rms_mm']:.3f} mm rms / {tk['tip_max_mm']:.3f} mm max, "
                f"ink vs plan DTW {tk['ink_dtw_mm']:.3f} mm, joints {tk['joint_rms_rad']:.2e} rad rms; "
                f"strokes drawn {pen['strokes_drawn']}/{pen['strokes_planned']}, "
                f"contact {100 * pen['down_contact_fraction']:.1f} % pen-down / "
                f"{100 * pen['up_contact_fraction']:.2f} % pen-up"
                + (f"; simulated {sim['real_time_rate']:.1f}x real time" if sim.get("real_time_rate") else "")
            )
            if sim.get("controller"):
                c = sim["controller"]
                lines.append(
                    f"controller: {c['name']}, {c['rate_hz']:g} Hz; the peak torque "
                    f"{100 * tk.get('max_torque_ratio', 0.0):.0f} % of the drives' limit"
                )
        else:
            lines.append("no simulation (--no-sim): tracking and contact not measured")
        t = r["timing_s"]
        lines.append("time: " + ", ".join(f"{k} {t[k]:.2f} s" for k in (*TIMED_STAGES, "total") if k in t))
        lines.append(f"files: {self.out_dir}/ ({', '.join(p.name for p in self.files)})")
        return "\n".join(lines)


class _Stages:
    """Prints the stages as they run and keeps their wall times."""

    def __init__(self, verbose: bool, stream: IO[str] | None = None):
        self.verbose = verbose
        self.stream = stream or sys.stderr
        self.times: dict[str, float] = {}

    def start(self, text: str) -> None:
        if self.verbose:
            self.stream.write(f"handwrite: {text} ...")
            self.stream.flush()
            progress.line_opened(self.stream)

    def end(self, text: str) -> None:
        if self.verbose:
            self.stream.write(f" {text}\n")
            self.stream.flush()
            progress.line_closed(self.stream)

    def abort(self) -> None:
        """End a progress line left open by a failing stage with "failed"."""
        if self.verbose and progress.line_is_open(self.stream):
            self.end("failed")

    def run(self, key: str, text: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        self.start(text)
        t0 = time.perf_counter()
        try:
            out = fn(*args, **kwargs)
        except BaseException:
            self.end("failed")  # end the progress line: the error line must start a line
            raise
        dt = time.perf_counter() - t0
        self.times[key] = self.times.get(key, 0.0) + dt
        self.end(f"{dt:.2f} s")
        return out


def _check_out_dir(out: Path) -> None:
    """Refuse an output path that is a file, or a folder that cannot be created or written.

    Writability is tried, not inferred from permission bits (root ignores them; a read-only
    file system does not): a temporary file is made and removed in the nearest existing folder.
    """
    if out.exists() and not out.is_dir():
        raise OutputError(f"output path {str(out)!r} is a file, expected a folder")
    probe = out
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise OutputError(f"cannot create output folder {str(out)!r}: {str(probe)!r} is not a folder")
    try:
        fd, name = tempfile.mkstemp(prefix=".handwrite-probe-", dir=probe)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise OutputError(f"output folder {str(probe)!r} is not writable ({exc.strerror or exc})") from None


MAX_RATE_HZ = 10_000.0  # joints.csv / path.csv sample rate: a robot interface runs at most ~1-8 kHz
MIN_HEIGHT_MM = 2.0  # a digit lower than this is a blot: the pen's ink line is about 1 mm wide
FILL = 0.9  # the writing may take at most this fraction of the writing area (number_scale)


def height_range_mm(spec: Any) -> tuple[float, float]:
    """The digit heights (mm) the robot can write: from :data:`MIN_HEIGHT_MM` to the height that
    fits :data:`FILL` of its writing area's height."""
    return MIN_HEIGHT_MM, FILL * spec.writing_area.size_m[1] * 1e3


def check_settings(cfg: RunConfig, spec: Any) -> None:
    """Refuse a ``--rate`` that is not above 0 or is above :data:`MAX_RATE_HZ`
    (:func:`planners.trajectory.check_rate_hz`: SampleRateError) and a ``--height-mm`` outside
    :func:`height_range_mm` (SettingError); both exit 2, the message names the valid range."""
    from handwriting.errors import SettingError
    from planners.trajectory import check_rate_hz

    check_rate_hz(cfg.rate_hz, max_hz=MAX_RATE_HZ, name="--rate")
    if cfg.height_mm is not None:
        lo, hi = height_range_mm(spec)
        if not (math.isfinite(cfg.height_mm) and lo <= cfg.height_mm <= hi):
            what = "too small for the pen to write" if not cfg.height_mm > lo else "too large for the paper"
            raise SettingError(
                f"--height-mm {cfg.height_mm:g} is {what}: the {spec.name} writes digits from "
                f"{lo:g} to {hi:g} mm high ({spec.writing_area.size_m[0] * 1e3:g} x "
                f"{spec.writing_area.size_m[1] * 1e3:g} mm writing area)"
            )


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer, np.bool_)):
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


# --------------------------------------------------------------------------------------------
# Layout and per-digit measures (pure array functions)
# --------------------------------------------------------------------------------------------


def __getattr__(name: str) -> Any:
    """``number_scale`` lives with the placing of the pen plan (:mod:`planners.pen_plan`); it is
    still importable from here."""
    if name == "number_scale":
        from planners.pen_plan import number_scale

        return number_scale
    raise AttributeError(f"module 'handwriting.pipeline' has no attribute {name!r}")


def digit_windows(pen_down: np.ndarray, stroke_digit: Sequence[int], n_digits: int) -> list[tuple[int, int]]:
    """Sample ranges ``[a, b)`` of a run that belong to each digit.

    Parameters
    ----------
    pen_down : np.ndarray
        (S,) bool, the plan's pen flag at each sample.
    stroke_digit : sequence of int
        For each pen-down run (stroke) in order, the digit it belongs to (non-decreasing).
    n_digits : int

    Returns
    -------
    list of (int, int)
        Digit ``i`` owns its strokes and half of the pen-up time on each side (the first digit
        from the start, the last to the end), so windows tile ``[0, S)``.
    """
    from robots.simulate import runs

    r = runs(pen_down)
    if len(r) != len(stroke_digit):
        raise ValueError(f"{len(r)} pen-down runs but {len(stroke_digit)} strokes")
    first = [min(a for (a, _), d in zip(r, stroke_digit) if d == i) for i in range(n_digits)]
    last = [max(b for (_, b), d in zip(r, stroke_digit) if d == i) for i in range(n_digits)]
    cuts = [0] + [(last[i] + first[i + 1]) // 2 for i in range(n_digits - 1)] + [len(pen_down)]
    return [(cuts[i], cuts[i + 1]) for i in range(n_digits)]


def slice_run(result: Any, a: int, b: int) -> Any:
    """The part ``[a, b)`` of a :class:`robots.simulate.SimResult`: :meth:`SimResult.slice`."""
    return result.slice(a, b)


# --------------------------------------------------------------------------------------------
# The pipeline
# --------------------------------------------------------------------------------------------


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
    warm : bool
        Run a tiny image and plan through the stages once, so that their lazy first-call
        initialisation (OpenCV, toppra, SciPy) is paid here and not by the first timed run.
        A single run (:func:`run` without a pipeline) skips it: there it would only add time.
    """

    def __init__(self, robot: str = "iiwa", model: Path | None = None, *, simulate: bool = True, warm: bool = True):
        from handwriting.inference import load_model
        from planners.planner import Planner
        from robots.registry import get_robot

        _single_threaded()
        self.recorder: Any = None  # robots.replay.Recorder, built by the first record()
        self.spec = get_robot(robot)
        self.model = load_model(model)
        self.model_path = model
        self.planner = Planner(self.spec)
        if warm:
            # Warm-up (one-off setup): the first preprocess, forward pass, roll-out and plan pay
            # lazy initialisation inside OpenCV, toppra and SciPy; the timed stages should not.
            from planners.demo_paths import demo_digit

            self.predict(np.stack([d.image for d in self.preprocess(_warm_page())]))
            self.planner.plan([demo_digit("1")])
        self.simulator = None
        self.simulators: dict = {}
        if simulate:
            self.build_simulator()

    def build_simulator(self, controller: str = "real") -> None:
        """Build the contact simulation with ``controller`` (once each; ``simulator`` is the
        real controller's)."""
        if controller not in self.simulators:
            from robots.simulate import SimSettings, Simulator

            self.simulators[controller] = Simulator(self.spec, SimSettings(controller=controller))
        if controller == "real":
            self.simulator = self.simulators["real"]

    # ---- stages, each a function of plain values -------------------------------------------

    @staticmethod
    def preprocess(image: Path | np.ndarray) -> list[Any]:
        """The digits of the image, left to right: a list of ``Preprocessed`` (at least one).

        Raises NoDigitsError when nothing digit-like is found, and the errors of
        :func:`handwriting.images.read_image`.
        """
        from handwriting.segment import preprocess_digits

        return preprocess_digits(image)

    def predict(self, inputs: np.ndarray, style: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """DMP parameters (N, 55) and their roll-outs (N, 301, 2) in network pixels, written in
        ``style`` (None: the model's default; an unknown style raises ModelError)."""
        from handwriting.dmp import rollout

        params = self.model.predict_dmp(inputs, style)
        return params, rollout(params, self.model.dmp_config).astype(np.float64)

    def trace(self, digits: list[Any], style: str | None = None, refine: bool = True) -> Any:
        """The image-to-path step of :func:`handwriting.trace` for preprocessed digits: a
        :class:`handwriting.tracing.Traced` (DMPs, refined unless ``refine`` is False, and paths in
        the image's pixels)."""
        from handwriting.tracing import trace_digits

        return trace_digits(digits, self.model, style, refine)

    def record(self, result: Any, path: Path) -> Any:
        """Write ``recording.html`` of a simulated run (:func:`robots.replay.record_html`) with
        the pipeline's :class:`robots.replay.Recorder`, built on first use and kept, so later
        runs do not build Meshcat and the scene again."""
        from robots.replay import Recorder, record_html

        if self.recorder is None:
            self.recorder = Recorder(self.spec)
        return record_html(self.spec, result, path, recorder=self.recorder)

    def labels(self, inputs: np.ndarray) -> list[int] | None:
        """The digits' classes when the model can tell them (a ``classify`` method), else None."""
        classify = getattr(self.model, "classify", None)
        return [int(x) for x in classify(inputs)] if callable(classify) else None


def _single_threaded() -> None:
    """One image at a time: one BLAS thread is fastest (the network's products are small), and
    idle BLAS or OpenMP workers would otherwise spin and slow the planning and simulation
    stages that follow. Also torch's threads when a ``.pt`` model brought torch in.

    NumPy's and SciPy's wheels bundle OpenBLAS in ``numpy.libs`` / ``scipy.libs``: its
    ``set_num_threads`` is called directly (~1 ms); threadpoolctl, which finds any BLAS but
    scans every loaded library (~30-90 ms with Drake's), only when that finds none."""
    if not _openblas_threads(1):
        from threadpoolctl import threadpool_limits

        threadpool_limits(1, user_api="blas")
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


def _openblas_threads(n: int) -> bool:
    """Set the thread count of the OpenBLAS bundled with NumPy (and SciPy, when loaded); False
    when NumPy's is not found."""
    import ctypes
    import glob

    done = False
    for name in ("numpy", "scipy"):
        mod = sys.modules.get(name)
        if mod is None or mod.__file__ is None:
            continue
        libs = os.path.join(os.path.dirname(os.path.dirname(mod.__file__)), f"{name}.libs")
        for path in glob.glob(os.path.join(libs, "lib*openblas*.so*")):
            lib = ctypes.CDLL(path)
            for sym in (
                "scipy_openblas_set_num_threads64_",
                "scipy_openblas_set_num_threads",
                "openblas_set_num_threads64_",
                "openblas_set_num_threads",
            ):
                fn = getattr(lib, sym, None)
                if fn is not None:
                    fn(int(n))
                    done = done or name == "numpy"
                    break
    return done


_WARM: list[bool] = []


def _warm_images() -> None:
    """Import the image code and run it once on a tiny page (first-call initialisation)."""
    if not _WARM:
        Pipeline.preprocess(_warm_page())
        _WARM.append(True)


def _warm_page() -> np.ndarray:
    """A 320 x 320 page with a ring of ink (a 0): what the warm-ups preprocess."""
    yy, xx = np.mgrid[0:320, 0:320]
    r = np.hypot((xx - 160) / 70.0, (yy - 160) / 110.0)
    return np.where(np.abs(r - 1.0) < 0.08, 20, 240).astype(np.uint8)


def _digit_entries(
    digits: list[Any],
    labels: list[int] | None,
    strokes_img: list[np.ndarray],
    plan: Any,
    spec: Any,
    sim_result: Any,
    m_per_px: float,
    whole: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """The ``digits`` entries of report.json, left to right. ``whole``: the whole run's measures
    (``TrackingReport.to_dict()``), reused for a digit whose window is the whole run (a single
    digit) instead of measuring the same samples again."""
    from robots.simulate import measure, paper_coordinates

    pen_plan = plan.pen_plan
    area = spec.writing_area
    lines = getattr(digits, "lines", None)  # segment.Digits: the line of writing of each digit
    # each digit is one stroke here (the network writes a digit in one stroke)
    stroke_digit = list(range(len(digits)))
    windows = None
    if sim_result is not None:
        windows = digit_windows(sim_result.pen_down, stroke_digit, len(digits))
    out = []
    for i, (d, stroke) in enumerate(zip(digits, strokes_img)):
        sids = [j for j, dd in enumerate(stroke_digit) if dd == i]
        pts = np.concatenate([pen_plan.stroke_points(j) for j in sids])
        uv = paper_coordinates(pts, area) * 1e3
        entry: dict[str, Any] = {"index": i, "line": int(lines[i]) if lines is not None else 0}
        if labels is not None:
            entry["label"] = labels[i]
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
                "height_mm": float(np.ptp(stroke[:, 1]) * m_per_px * 1e3),
                "tracking": None,
                "pen": None,
            }
        )
        if windows is not None:
            a, b = windows[i]
            if whole is not None and (a, b) == (0, sim_result.n_samples):
                td = whole
            else:
                td = measure(sim_result.slice(a, b), None, spec).to_dict()
            entry["tracking"] = {
                k: _finite_or_none(td["tracking"][k]) for k in ("tip_rms_mm", "tip_max_mm", "ink_dtw_mm")
            }
            entry["pen"] = {
                k: td["pen"][k]
                for k in ("strokes_planned", "strokes_drawn", "down_contact_fraction", "up_contact_fraction")
            }
        out.append(entry)
    return out


def run(cfg: RunConfig, *, pipeline: Pipeline | None = None) -> RunResult:
    """Run ``handwrite IMAGE`` end to end and write the output files.

    Parameters
    ----------
    cfg : RunConfig
    pipeline : Pipeline, optional
        A ready pipeline for ``cfg.robot`` (and ``cfg.model``) to reuse; its setup is then not
        part of this run (``timing_s.setup`` is 0).

    Raises
    ------
    HandwriteError subclasses (exit code 2) for bad input (an unusable image, nothing
    digit-like in it, an output folder that cannot be written); UnknownRobotError (2);
    planners / robots errors for plans or simulations that cannot be carried out (exit code 3).
    """
    from handwriting.dmp import DMP
    from robots.registry import get_robot

    t_start = time.perf_counter()
    np.random.seed(cfg.seed % 2**32)
    spec = get_robot(cfg.robot)  # an unknown robot is bad input: fail before anything else
    if pipeline is not None and pipeline.spec.name != spec.name:
        raise ValueError(f"the pipeline is built for {pipeline.spec.name!r}, the run asks for {spec.name!r}")
    check_settings(cfg, spec)
    out_dir = cfg.out_dir()
    _check_out_dir(out_dir)
    image_path = Path(cfg.image)
    st = _Stages(cfg.verbose)

    # Image code: importing OpenCV and SciPy and their first-call initialisation are a one-off
    # cost ("imports"), not part of the preprocessing stage.
    t_imp = time.perf_counter()
    _warm_images()
    st.times["imports"] = time.perf_counter() - t_imp
    # The image first (bad input fails fast, before the expensive setup).
    digits = st.run("preprocess", f"reading {image_path} and finding the digits", Pipeline.preprocess, image_path)

    if pipeline is None:
        pipeline = st.run(
            "setup",
            f"loading the model and building the {cfg.robot} planner" + (" and simulator" if cfg.simulate else ""),
            Pipeline,
            cfg.robot,
            cfg.model,
            simulate=cfg.simulate,
            warm=False,
        )
    else:
        st.times["setup"] = 0.0
    if cfg.simulate and cfg.controller not in pipeline.simulators:
        st.run(
            "setup", f"building the simulator ({cfg.controller} controller)", pipeline.build_simulator, cfg.controller
        )

    torch = sys.modules.get("torch")  # the NumPy forward pass needs no torch; seed it if a .pt brought it in
    if torch is not None:
        torch.manual_seed(cfg.seed)
    inputs = np.stack([d.image for d in digits]).astype(np.float32)
    n = len(digits)
    traced = st.run(
        "predict",
        f"predicting the pen motion of {n} digit{'s' if n != 1 else ''}" + ("" if cfg.refine else " (no refinement)"),
        pipeline.trace,
        digits,
        cfg.style,
        cfg.refine,
    )
    params = traced.params
    trajs_net = traced.predicted_net  # the network's own paths (network px), before refinement
    labels = pipeline.labels(inputs)
    if not cfg.force:  # refuse a picture whose ink is no digit (noise, shapes, a doodle, a letter)
        from handwriting.refuse import check_digits

        t_r = time.perf_counter()
        check_digits(inputs, trajs_net, [d.ink_bbox for d in digits], repr(str(image_path)))
        st.times["predict"] = st.times.get("predict", 0.0) + time.perf_counter() - t_r
    strokes_img = traced.paths

    # One scale for the whole number: the median digit is ``height`` tall on the paper.
    height_m = (cfg.height_mm / 1000.0) if cfg.height_mm is not None else spec.digit_height_m
    from planners.pen_plan import number_scale

    m_per_px, scaled_down = number_scale(strokes_img, height_m, spec.writing_area.size_m)

    st.start("inverse kinematics and TOPP-RA retiming")
    try:
        t_ik0 = time.perf_counter()
        pen_plan = pipeline.planner.place(strokes_img, m_per_px=m_per_px)
        plan = pipeline.planner.plan_pen_plan(pen_plan, jerk_limit=cfg.jerk_limit, _t_place=time.perf_counter() - t_ik0)
    except BaseException:
        st.end("failed")
        raise
    st.times["ik"] = plan.timings["ik"]
    st.times["retime"] = plan.timings["retime"]
    st.end(f"{plan.timings['ik'] + plan.timings['retime']:.2f} s ({plan.trajectory.duration:.2f} s of motion)")

    sim_result = tracking = None
    if cfg.simulate:
        sim_result = st.run(
            "simulate",
            "simulating the arm writing (contact with the paper)",
            pipeline.simulators[cfg.controller].run,
            plan.trajectory,
        )
        from robots.simulate import measure

        t_m = time.perf_counter()
        tracking = measure(sim_result, None, spec)
        st.times["measure"] = time.perf_counter() - t_m
    st.times.setdefault("simulate", 0.0)

    # ---- write every file into a temporary folder inside the output folder, then publish the
    # set as a whole (handwriting.publish: report.json last, stale members of an earlier set go)
    from handwriting.publish import OutputSet, output_error

    outset = OutputSet(out_dir, KNOWN_MEMBERS).open()
    tmp = outset.tmp
    try:
        from planners.trajectory import write_joints_csv, write_path_csv

        t_w = time.perf_counter()
        write_joints_csv(plan.trajectory, tmp / "joints.csv", rate_hz=cfg.rate_hz)
        t_path, tip, pen = pipeline.planner.tip_path(plan.trajectory, rate_hz=cfg.rate_hz)
        write_path_csv(tmp / "path.csv", t_path, tip, pen)
        from planners.export import paper_strokes_mm, write_joint_bag, write_path_svg

        write_joint_bag(plan.trajectory, tmp / "joints_bag", rate_hz=cfg.rate_hz)
        strokes_mm = paper_strokes_mm([pen_plan.stroke_points(j) for j in range(pen_plan.n_strokes)], spec.writing_area)
        width_m, height_m_paper = spec.writing_area.size_m
        write_path_svg(tmp / "path.svg", strokes_mm, (1e3 * width_m, 1e3 * height_m_paper))
        dmp_cfg = pipeline.model.dmp_config
        dmp_docs = [DMP(p.astype(np.float64), dmp_cfg).to_json_dict() for p in params]
        dmp_json = dict(dmp_docs[0])
        dmp_json["digits"] = [dict(d, box_px=list(digit.ink_bbox)) for d, digit in zip(dmp_docs, digits)]
        _write_json(tmp / "dmp.json", dmp_json)
        st.times["write"] = time.perf_counter() - t_w
        st.times["record"] = 0.0

        t_rec0 = time.perf_counter()
        st.start("drawing.png" + (" and the meshcat replay" if cfg.simulate and cfg.record else ""))
        from handwriting.image_files import read_image
        from robots.replay import draw_picture, draw_run_picture

        picture = read_image(image_path)
        if sim_result is not None:
            draw_run_picture(picture, strokes_img, sim_result, spec, tmp / "drawing.png")
            if cfg.record:
                pipeline.record(sim_result, tmp / "recording.html")
        else:
            from robots.simulate import paper_coordinates

            planned = [
                paper_coordinates(pen_plan.stroke_points(j), spec.writing_area) * 1e3 for j in range(pen_plan.n_strokes)
            ]
            draw_picture(
                picture,
                strokes_img,
                [],
                tmp / "drawing.png",
                planned_on_paper=planned,
                title="--no-sim: nothing was simulated, the right panel shows the planned path (red) only",
            )
        t_rec = time.perf_counter() - t_rec0
        # without the simulation nothing is recorded: drawing.png (the plan) counts as writing
        st.times["record" if sim_result is not None else "write"] += t_rec
        st.end(f"{t_rec:.2f} s")

        t_m = time.perf_counter()
        digit_entries = _digit_entries(
            digits,
            labels,
            strokes_img,
            plan,
            spec,
            sim_result,
            m_per_px,
            None if tracking is None else tracking.to_dict(),
        )
        st.times["measure"] = st.times.get("measure", 0.0) + time.perf_counter() - t_m
        timing = {k: float(st.times.get(k, 0.0)) for k in (*TIMED_STAGES, "write")}
        report: dict[str, Any] = {
            "robot": spec.name,
            "image": str(image_path),
            "model": str(cfg.model) if cfg.model else "shipped",
            "style": cfg.style or pipeline.model.default_style,
            "refined": cfg.refine,
            "seed": cfg.seed,
            "timing_s": timing,
            "trajectory": plan.trajectory_report(cfg.rate_hz),
            "planning": plan.planning_report(),
            "tracking": None,
            "pen": None,
            "simulation": None,
            "digits": digit_entries,
            "scaled_down": scaled_down,
            "digit_height_mm": float(np.median([np.ptp(s[:, 1]) for s in strokes_img]) * m_per_px * 1e3),
            "requested_digit_height_mm": height_m * 1e3,
            "mm_per_px": m_per_px * 1e3,
        }
        if tracking is not None and sim_result is not None:
            td = tracking.to_dict()
            report["tracking"] = {k: _finite_or_none(v) for k, v in td["tracking"].items()}
            report["pen"] = td["pen"]
            report["simulation"] = {
                "simulated_s": float(sim_result.times[-1]) if sim_result.n_samples else 0.0,
                "wall_s": sim_result.wall_time_s,
                "cpu_s": sim_result.cpu_time_s,
                "real_time_rate": sim_result.real_time_rate,
                "settings": sim_result.settings.to_dict(),
                **pipeline.simulators[cfg.controller].describe(),
            }
        timing["total"] = time.perf_counter() - t_start
        _write_json(tmp / "report.json", report)
        written = outset.publish()
    except OSError as exc:
        st.abort()
        raise output_error(exc, f"the output files to {str(out_dir)!r}") from exc
    except BaseException:
        st.abort()  # end an open progress line: the error line must start a line
        raise
    finally:
        outset.close()
    return RunResult(report, out_dir, written)
