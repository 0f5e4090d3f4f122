"""The stages of ``handwrite IMAGE``, each a function of typed values (:func:`handwriting.pipeline.run`
chains them)::

    RunConfig --prepare--> Job --read_digits--> Read --predict--> Predicted --plan--> Planned
        --simulate--> Simulated (or None with --no-sim) --measure--> Measured

then :func:`handwriting.report.build_report` and :mod:`handwriting.writer`. A stage that runs
long prints its progress line and keeps its wall time in the run's :class:`StageClock`
(report.json's ``timing_s``, keys :data:`TIMED_STAGES`). Everything heavy (OpenCV, Drake,
toppra) is imported inside the stage that needs it.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, Protocol

import numpy as np

from handwriting import progress
from handwriting.outpaths import check_output_folder

if TYPE_CHECKING:
    from handwriting.image_settings import Preprocessed
    from handwriting.tracing import Traced
    from planners.pen_plan import PenPlan
    from planners.planner import Plan, Planner
    from robots.registry import RobotSpec
    from robots.sim_result import SimResult
    from robots.simulate import Simulator

__all__ = [
    "RunConfig",
    "TIMED_STAGES",
    "StageClock",
    "Ready",
    "Job",
    "Read",
    "Predicted",
    "Planned",
    "Simulated",
    "Measured",
    "prepare",
    "read_digits",
    "predict",
    "plan",
    "simulate",
    "measure",
    "check_settings",
    "height_range_mm",
    "digit_windows",
]

#: The run's timed stages, in order (report.json ``timing_s`` also has ``write`` and ``total``).
TIMED_STAGES = ("imports", "setup", "preprocess", "predict", "ik", "retime", "simulate", "record", "measure")

MAX_RATE_HZ = 10_000.0  # joints.csv / path.csv sample rate: a robot interface runs at most ~1-8 kHz
MIN_HEIGHT_MM = 2.0  # a digit lower than this is a blot: the pen's ink line is about 1 mm wide
FILL = 0.9  # the writing may take at most this fraction of the writing area (number_scale)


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


class StageClock:
    """Prints the stages as they run (``verbose``) and keeps their wall times (s) by key."""

    def __init__(self, verbose: bool, stream: IO[str] | None = None):
        self.verbose = verbose
        self.stream = stream or sys.stderr
        self.times: dict[str, float] = {}
        self.t_start = time.perf_counter()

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

    def add(self, key: str, seconds: float) -> None:
        self.times[key] = self.times.get(key, 0.0) + seconds

    def run(self, key: str, text: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """``fn(*args, **kwargs)`` on a progress line ``text``, its wall time added to ``key``."""
        self.start(text)
        t0 = time.perf_counter()
        try:
            out = fn(*args, **kwargs)
        except BaseException:
            self.end("failed")  # end the progress line: the error line must start a line
            raise
        dt = time.perf_counter() - t0
        self.add(key, dt)
        self.end(f"{dt:.2f} s")
        return out

    def quietly(self, key: str, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)`` without a progress line, its wall time added to ``key``."""
        t0 = time.perf_counter()
        out = fn(*args)
        self.add(key, time.perf_counter() - t0)
        return out

    def timing(self) -> dict[str, float]:
        """report.json's ``timing_s`` so far: every timed stage and ``write`` (0 when not run)."""
        return {k: float(self.times.get(k, 0.0)) for k in (*TIMED_STAGES, "write")}

    def elapsed(self) -> float:
        """Wall time (s) since the clock was made: the run's ``total``."""
        return time.perf_counter() - self.t_start


class Ready(Protocol):
    """What the stages use of a ready :class:`handwriting.pipeline.Pipeline`."""

    spec: RobotSpec
    model: Any
    planner: Planner
    simulators: dict[str, Simulator]

    def trace(self, digits: list[Any], style: str | None = None, refine: bool = True) -> Traced: ...

    def record(self, result: Any, path: Path) -> Any: ...


# --------------------------------------------------------------------------------------------
# The values passed from stage to stage
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Job:
    """A run request checked before any work: its settings, the arm, the output folder."""

    cfg: RunConfig
    spec: RobotSpec
    out_dir: Path

    @property
    def image(self) -> Path:
        return Path(self.cfg.image)


@dataclass(frozen=True)
class Read:
    """The image's digits in reading order (:class:`handwriting.segment.Digits`, with ``lines``)
    and the network inputs: (N, 40, 40) float32."""

    digits: list[Preprocessed]
    inputs: np.ndarray


@dataclass(frozen=True)
class Predicted:
    """The traced digits (DMPs, paths in image px)."""

    traced: Traced

    @property
    def paths(self) -> list[np.ndarray]:
        """Each digit's pen path, (301, 2) in the image's pixels."""
        return self.traced.paths


@dataclass(frozen=True)
class Planned:
    """The checked plan and the one scale of the number: ``m_per_px`` (m per image px),
    ``scaled_down`` (smaller than asked, to fit the writing area), ``height_m`` (the digit
    height asked for, m)."""

    plan: Plan
    m_per_px: float
    scaled_down: bool
    height_m: float

    @property
    def pen_plan(self) -> PenPlan:
        return self.plan.pen_plan


@dataclass(frozen=True)
class Simulated:
    """The simulated run and its simulator's report entries (``controller``, ``plant``)."""

    result: SimResult
    description: dict[str, Any]


@dataclass(frozen=True)
class Measured:
    """Tracking, tip, ink and pen measures (``TrackingReport.to_dict()``) of the whole run and of
    each digit's part of it (:func:`digit_windows`); None without the simulation."""

    whole: dict[str, Any] | None
    digits: list[dict[str, Any]] | None


# --------------------------------------------------------------------------------------------
# Checks before any work
# --------------------------------------------------------------------------------------------


def height_range_mm(spec: RobotSpec) -> tuple[float, float]:
    """The digit heights (mm) the robot can write: from :data:`MIN_HEIGHT_MM` to the height that
    fits :data:`FILL` of its writing area's height."""
    return MIN_HEIGHT_MM, FILL * spec.writing_area.size_m[1] * 1e3


def check_settings(cfg: RunConfig, spec: RobotSpec) -> None:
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


# --------------------------------------------------------------------------------------------
# The stages
# --------------------------------------------------------------------------------------------


def prepare(cfg: RunConfig, ready_for: str | None = None) -> Job:
    """Seed NumPy and check the request before any work: the robot (an unknown one is bad
    input, refused first), ``--rate`` and ``--height-mm``, the output folder. ``ready_for``: the
    robot a ready pipeline was built for, which must be the run's."""
    from robots.registry import get_robot

    np.random.seed(cfg.seed % 2**32)
    spec = get_robot(cfg.robot)
    if ready_for is not None and ready_for != spec.name:
        raise ValueError(f"the pipeline is built for {ready_for!r}, the run asks for {spec.name!r}")
    check_settings(cfg, spec)
    out_dir = cfg.out_dir()
    check_output_folder(out_dir)
    return Job(cfg, spec, out_dir)


_WARM: list[bool] = []


def warm_page() -> np.ndarray:
    """A 320 x 320 page with a ring of ink (a 0): what the warm-ups preprocess."""
    yy, xx = np.mgrid[0:320, 0:320]
    r = np.hypot((xx - 160) / 70.0, (yy - 160) / 110.0)
    return np.where(np.abs(r - 1.0) < 0.08, 20, 240).astype(np.uint8)


def warm_images(preprocess: Callable[[np.ndarray], Any]) -> None:
    """Import the image code and run it once on a tiny page (first-call initialisation), once
    per process."""
    if not _WARM:
        preprocess(warm_page())
        _WARM.append(True)


def read_digits(job: Job, clock: StageClock, preprocess: Callable[[Path], list[Preprocessed]]) -> Read:
    """The image's digits (bad input fails here, before the expensive setup). Importing OpenCV
    and SciPy and their first-call initialisation are a one-off cost timed apart
    (``imports``), not part of ``preprocess``."""
    clock.quietly("imports", warm_images, preprocess)
    digits = clock.run("preprocess", f"reading {job.image} and finding the digits", preprocess, job.image)
    return Read(digits, np.stack([d.image for d in digits]).astype(np.float32))


def predict(job: Job, ready: Ready, read: Read, clock: StageClock) -> Predicted:
    """Each digit's DMP (refined on its ink unless ``--no-refine``) and path in the image's
    pixels; then, unless ``--force``, the picture is refused when its ink is no digit (noise,
    shapes, a doodle, a letter: :func:`handwriting.refuse.check_digits`)."""
    cfg = job.cfg
    torch = sys.modules.get("torch")  # the NumPy forward pass needs no torch; seed it if a .pt brought it in
    if torch is not None:
        torch.manual_seed(cfg.seed)
    n = len(read.digits)
    traced = clock.run(
        "predict",
        f"predicting the pen motion of {n} digit{'s' if n != 1 else ''}" + ("" if cfg.refine else " (no refinement)"),
        ready.trace,
        read.digits,
        cfg.style,
        cfg.refine,
    )
    if not cfg.force:
        from handwriting.refuse import check_digits

        boxes = [d.ink_bbox for d in read.digits]
        # the network's own paths (network px), before refinement
        clock.quietly("predict", check_digits, read.inputs, traced.predicted_net, boxes, repr(str(job.image)))
    return Predicted(traced)


def plan(job: Job, planner: Planner, predicted: Predicted, clock: StageClock) -> Planned:
    """Place the whole number with one scale (the median digit is the digit height, smaller if
    it would not fit), then inverse kinematics and TOPP-RA retiming (``ik``, ``retime``)."""
    from planners.pen_plan import number_scale

    spec = job.spec
    height_m = (job.cfg.height_mm / 1000.0) if job.cfg.height_mm is not None else spec.digit_height_m
    m_per_px, scaled_down = number_scale(predicted.paths, height_m, spec.writing_area.size_m)
    clock.start("inverse kinematics and TOPP-RA retiming")
    try:
        t0 = time.perf_counter()
        pen_plan = planner.place(predicted.paths, m_per_px=m_per_px)
        the_plan = planner.plan_pen_plan(pen_plan, jerk_limit=job.cfg.jerk_limit, _t_place=time.perf_counter() - t0)
    except BaseException:
        clock.end("failed")
        raise
    t = the_plan.timings
    clock.add("ik", t["ik"])
    clock.add("retime", t["retime"])
    clock.end(f"{t['ik'] + t['retime']:.2f} s ({the_plan.trajectory.duration:.2f} s of motion)")
    return Planned(the_plan, m_per_px, scaled_down, height_m)


def simulate(job: Job, ready: Ready, planned: Planned, clock: StageClock) -> Simulated | None:
    """The contact simulation of the arm writing the plan with the run's controller (None with
    ``--no-sim``; ``simulate`` is then 0)."""
    if not job.cfg.simulate:
        return None
    simulator = ready.simulators[job.cfg.controller]
    text = "simulating the arm writing (contact with the paper)"
    result = clock.run("simulate", text, simulator.run, planned.plan.trajectory)
    return Simulated(result, simulator.describe())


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
    from robots.measure import runs

    r = runs(pen_down)
    if len(r) != len(stroke_digit):
        raise ValueError(f"{len(r)} pen-down runs but {len(stroke_digit)} strokes")
    first = [min(a for (a, _), d in zip(r, stroke_digit) if d == i) for i in range(n_digits)]
    last = [max(b for (_, b), d in zip(r, stroke_digit) if d == i) for i in range(n_digits)]
    cuts = [0] + [(last[i] + first[i + 1]) // 2 for i in range(n_digits - 1)] + [len(pen_down)]
    return [(cuts[i], cuts[i + 1]) for i in range(n_digits)]


def stroke_digits(n_digits: int) -> list[int]:
    """The digit of each of the plan's strokes: the network writes a digit in one stroke."""
    return list(range(n_digits))


def measure(job: Job, read: Read, simulated: Simulated | None, clock: StageClock) -> Measured:
    """Tracking, ink and contact measures of the whole run, and of each digit's part of it
    (:meth:`robots.sim_result.SimResult.slice` over its :func:`digit_windows`; a digit whose window
    is the whole run reuses the whole run's)."""
    if simulated is None:
        return Measured(None, None)
    from robots.measure import measure as measure_run

    t0 = time.perf_counter()
    result, spec = simulated.result, job.spec
    whole = measure_run(result, None, spec).to_dict()
    n = len(read.digits)
    per_digit = []
    for a, b in digit_windows(result.pen_down, stroke_digits(n), n):
        whole_run = (a, b) == (0, result.n_samples)
        per_digit.append(whole if whole_run else measure_run(result.slice(a, b), None, spec).to_dict())
    clock.add("measure", time.perf_counter() - t0)
    return Measured(whole, per_digit)
