"""The one place where the stages are chained: image -> DMP -> plan -> simulation -> files.

:func:`run` is the flow; the stages are functions of typed values in :mod:`handwriting.stages`
(prepare, read, predict, plan, simulate, measure), report.json is built by
:mod:`handwriting.report` and the files are written by :mod:`handwriting.writer`.
:class:`Pipeline` holds what a run sets up once (the model, the planner, the simulators).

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
  ``index``, ``line`` (0 = the top line of writing), ``box_px`` (its ink in the image, x0 y0 x1 y1), ``path_box_px`` (its predicted path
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

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from handwriting import report as reports, stages, writer
from handwriting.stages import Job, RunConfig, StageClock, digit_windows, warm_page as _warm_page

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
# OUTPUT_FILES is every name a run may put in its output folder (files and folders): an earlier
# run's members that this run does not write are removed when its set is published
# (handwriting.publish)


@dataclass
class RunResult:
    """What a run produced: the report (as written to report.json) and the files."""

    report: dict[str, Any]
    out_dir: Path
    files: list[Path] = field(default_factory=list)

    def summary(self) -> str:
        """A short human summary: duration, tracking figures, where the files are."""
        return reports.summary(self.report, self.out_dir, self.files)


def __getattr__(name: str) -> Any:
    """``number_scale`` lives with the placing of the pen plan (:mod:`planners.pen_plan`); it is
    still importable from here."""
    if name == "number_scale":
        from planners.pen_plan import number_scale

        return number_scale
    raise AttributeError(f"module 'handwriting.pipeline' has no attribute {name!r}")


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
        self.simulators: dict = {}  # by controller name
        if simulate:
            self.build_simulator()

    def build_simulator(self, controller: str = "real") -> None:
        """Build the contact simulation with ``controller`` into ``simulators`` (once each)."""
        if controller not in self.simulators:
            from robots.simulate import SimSettings, Simulator

            self.simulators[controller] = Simulator(self.spec, SimSettings(controller=controller))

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


def _set_up(job: Job, pipeline: Pipeline | None, clock: StageClock) -> Pipeline:
    """The run's :class:`Pipeline`: ``pipeline`` when one is ready (its setup is then not part
    of the run: ``setup`` is 0), else one built now; with the simulator of the run's controller."""
    cfg = job.cfg
    if pipeline is None:
        text = f"loading the model and building the {cfg.robot} planner" + (" and simulator" if cfg.simulate else "")
        pipeline = clock.run("setup", text, Pipeline, cfg.robot, cfg.model, simulate=cfg.simulate, warm=False)
    if cfg.simulate and cfg.controller not in pipeline.simulators:
        text = f"building the simulator ({cfg.controller} controller)"
        clock.run("setup", text, pipeline.build_simulator, cfg.controller)
    return pipeline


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
    clock = StageClock(cfg.verbose)
    job = stages.prepare(cfg, None if pipeline is None else pipeline.spec.name)
    read = stages.read_digits(job, clock, Pipeline.preprocess)  # bad input fails before the setup
    ready = _set_up(job, pipeline, clock)
    predicted = stages.predict(job, ready, read, clock)
    planned = stages.plan(job, ready.planner, predicted, clock)
    simulated = stages.simulate(job, ready, planned, clock)
    measured = stages.measure(job, read, simulated, clock)
    with writer.output_set(job, OUTPUT_FILES, clock) as outset:
        writer.write_files(outset.tmp, job, ready, read, predicted, planned, simulated, clock)
        style = ready.model.default_style
        report = reports.build_report(job, style, read, predicted, planned, simulated, measured, clock.timing())
        written = writer.publish(outset, report, clock)
    return RunResult(report, job.out_dir, written)
