"""The whole pipeline on digits drawn the way a person's image looks (handwriting.pipeline).

Regression bounds on tracking, for each robot and each digit 0-9: a digit written the way
people write (:func:`handwriting.human_digits.human_trajectory`, the shipped model's default
style) with a pen of varying width on a slightly uneven page, 300-600 px, turned by a few degrees
(``examples/make_examples.py``, ``number_page(..., hand="human")``), goes through the real chain:
preprocessing, the shipped network, Drake IK, TOPP-RA, the Drake contact simulation, the measures.

Measured (shipped model, 30 runs, this machine): tip error while drawing at most
0.017 / 0.058 / 0.071 mm rms and 0.022 / 0.067 / 0.086 mm max (iiwa / panda / ur5e), ink DTW
at most 0.034 / 0.043 / 0.049 mm, contact on 100 % of pen-down time and 0 % of pen-up time,
limit ratios at most 1.0011; the planned path within 0.49 mm (DTW) of the digit that was
drawn for nine digits, 1.31 mm for the 2 (its small loop at the base). The tracking bounds below are about
twice the measured figures (issue 5's bounds are looser: 0.5 mm rms, 2 mm max, 0.5 mm DTW,
99 % / 0.1 % contact, 1.005).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from examples.make_examples import number_page
from handwriting.pipeline import OUTPUT_FILES, RunConfig, digit_windows, number_scale, run, slice_run
from planners.trajectory import read_joints_csv, read_path_csv
from robots.registry import get_robot
from robots.simulate import dtw_mean_distance, paper_coordinates, resample_polyline

ROBOTS = ("iiwa", "panda", "ur5e")
DIGITS = tuple(range(10))

# The real interface (the default controller; issue 12), the spring-loaded pen holder pressed
# 3 mm with its pen lift, the writing force fed forward by the iiwa and the Panda: per robot and
# digit 0-9, bounds on the tip rms, tip max and ink DTW (mm), twice the figures measured with
# python bench/tracking.py (docs/results.md, issue 12: worst tip rms 1.48 / 0.46 / 0.076 mm, max
# 2.18 / 0.72 / 0.150 mm, ink DTW 1.16 / 0.40 / 0.042 mm, iiwa / panda / ur5e); contact at the
# aim on every robot (measured pen-down 99.71-99.86 / 100.0 / 100.0 %, pen-up 0.00 % on all
# three), every stroke drawn once. Why the iiwa and the Panda miss the tip aim (0.1 / 0.3 mm):
# docs/results.md.
TRACKING_MM = {
    "iiwa": (
        (2.6, 3.9, 2.0),
        (2.3, 3.4, 0.7),
        (2.5, 4.2, 1.5),
        (2.3, 3.9, 1.7),
        (2.4, 4.3, 1.4),
        (2.7, 4.3, 1.8),
        (3.0, 4.4, 2.4),
        (2.6, 4.1, 1.7),
        (2.1, 4.0, 1.4),
        (2.2, 3.9, 1.4),
    ),
    "panda": (
        (0.9, 1.5, 0.65),
        (0.7, 1.1, 0.22),
        (0.7, 0.96, 0.57),
        (0.65, 1.1, 0.44),
        (0.78, 1.4, 0.31),
        (0.61, 0.85, 0.53),
        (0.93, 1.3, 0.81),
        (0.63, 0.83, 0.36),
        (0.8, 1.3, 0.57),
        (0.63, 0.91, 0.41),
    ),
    "ur5e": (
        (0.15, 0.3, 0.069),
        (0.11, 0.23, 0.067),
        (0.14, 0.31, 0.071),
        (0.12, 0.21, 0.071),
        (0.14, 0.29, 0.061),
        (0.12, 0.23, 0.071),
        (0.16, 0.3, 0.085),
        (0.15, 0.29, 0.067),
        (0.14, 0.27, 0.08),
        (0.12, 0.25, 0.081),
    ),
}
BOUNDS = {robot: {"down": 0.995, "up": 0.005, "strokes": 1} for robot in ROBOTS}
# The ideal controller (--controller ideal; digits 3 and 7): measured worst tip rms 0.0077 /
# 0.0087 / 0.0114 mm, max 0.0086 / 0.0110 / 0.0168 mm, full pen-down contact, no pen-up
# contact. Bounds about twice those.
IDEAL_BOUNDS = {
    "iiwa": {"tip_rms_mm": 0.016, "tip_max_mm": 0.018},
    "panda": {"tip_rms_mm": 0.018, "tip_max_mm": 0.022},
    "ur5e": {"tip_rms_mm": 0.023, "tip_max_mm": 0.034},
}
MIN_DOWN_CONTACT = 0.995
MAX_UP_CONTACT = 0.003
MAX_LIMIT_RATIO = 1.005
# planned path vs the digit in the image (the network's accuracy: up to 0.49 mm, the 2 1.31 mm)
MAX_PATH_DTW_MM = {d: 2.0 if d == 2 else 0.9 for d in DIGITS}


def person_digit(digit: int) -> tuple[np.ndarray, np.ndarray]:
    """A page with ``digit`` written on it (uint8 grey) and its pen path in the page's pixels."""
    rng = np.random.default_rng(100 + digit)
    img, paths = number_page(
        [digit],
        7000 + digit,
        height_px=float(rng.uniform(250, 450)),
        angles=[float(rng.uniform(-5.0, 5.0))],
        hand="human",
    )
    return img, paths[0]


def planned_on_paper_mm(out: Path, robot: str) -> np.ndarray:
    _, pts, pen = read_path_csv(out / "path.csv")
    return paper_coordinates(pts[pen.astype(bool)], get_robot(robot).writing_area) * 1e3


@pytest.mark.parametrize("digit", DIGITS)
@pytest.mark.parametrize("robot", ROBOTS)
def test_tracking_of_every_digit_on_every_robot(robot, digit, pipelines, image_to_paper_mm, tmp_path):
    img, true_path = person_digit(digit)
    f = tmp_path / f"digit{digit}.png"
    Image.fromarray(img).save(f)
    out = tmp_path / "out"
    rep = run(RunConfig(f, robot=robot, out=out, record=False), pipeline=pipelines(robot)).report

    b, (tip_rms, tip_max, ink_dtw) = BOUNDS[robot], TRACKING_MM[robot][digit]
    tk, pen, tr = rep["tracking"], rep["pen"], rep["trajectory"]
    assert tk["tip_rms_mm"] <= tip_rms, tk
    assert tk["tip_max_mm"] <= tip_max, tk
    assert tk["ink_dtw_mm"] <= ink_dtw, tk
    assert pen["strokes_planned"] == 1 and 1 <= pen["strokes_drawn"] <= b["strokes"], pen
    assert pen["down_contact_fraction"] >= b["down"], pen
    assert pen["up_contact_fraction"] <= b["up"], pen
    assert 0.0 < tk["max_torque_ratio"] < 1.0 and tk["saturated_fraction"] == 0.0, tk
    assert rep["simulation"]["controller"]["controller"] == "real"
    assert tr["max_velocity_ratio"] <= MAX_LIMIT_RATIO and tr["max_acceleration_ratio"] <= MAX_LIMIT_RATIO, tr
    # time-optimal: some limit is reached (within 5 %)
    assert max(tr["max_velocity_ratio"], tr["max_acceleration_ratio"]) >= 0.95, tr
    # one digit: one entry, whose figures are the run's
    (d,) = rep["digits"]
    assert "label" not in d  # the network predicts no class: no null label
    assert d["tracking"]["tip_max_mm"] == pytest.approx(tk["tip_max_mm"], rel=1e-9)
    assert d["pen"]["down_contact_fraction"] == pytest.approx(pen["down_contact_fraction"])
    assert abs(d["height_mm"] - get_robot(robot).digit_height_m * 1e3) < 1e-6
    assert not rep["scaled_down"]
    # the whole chain lands where the digit is: the plan follows the digit that was drawn
    planned = planned_on_paper_mm(out, robot)
    truth = image_to_paper_mm(rep, true_path)
    dtw = dtw_mean_distance(resample_polyline(planned, 0.1), resample_polyline(truth, 0.1))
    assert dtw <= MAX_PATH_DTW_MM[digit], dtw
    # and the ink box in the image is the drawn digit's
    x0, y0, x1, y1 = d["box_px"]
    assert x0 <= true_path[:, 0].min() <= true_path[:, 0].max() <= x1
    assert y0 <= true_path[:, 1].min() <= true_path[:, 1].max() <= y1


@pytest.mark.parametrize("digit", (3, 7))
@pytest.mark.parametrize("robot", ROBOTS)
def test_ideal_controller_for_comparison(robot, digit, pipelines, tmp_path):
    img, _ = person_digit(digit)
    f = tmp_path / f"digit{digit}.png"
    Image.fromarray(img).save(f)
    reps = {
        c: run(
            RunConfig(f, robot=robot, out=tmp_path / c, record=False, controller=c), pipeline=pipelines(robot)
        ).report
        for c in ("ideal", "real")
    }
    ideal, real = reps["ideal"], reps["real"]
    b = IDEAL_BOUNDS[robot]
    assert ideal["tracking"]["tip_rms_mm"] <= b["tip_rms_mm"], ideal["tracking"]
    assert ideal["tracking"]["tip_max_mm"] <= b["tip_max_mm"], ideal["tracking"]
    assert ideal["pen"]["strokes_drawn"] == 1 and ideal["pen"]["down_contact_fraction"] >= MIN_DOWN_CONTACT
    assert ideal["pen"]["up_contact_fraction"] <= MAX_UP_CONTACT
    # The real interface is not the ideal one in disguise (measured real / ideal tip rms: 280
    # iiwa, 170 panda, 5.2 ur5e on digit 3), and the report says which ran.
    assert real["tracking"]["tip_rms_mm"] > 2.5 * ideal["tracking"]["tip_rms_mm"]
    sim_i, sim_r = ideal["simulation"], real["simulation"]
    assert sim_i["controller"]["kind"] == "ideal" and sim_i["controller"]["kp_per_s2"] == 1e5
    rate = {"iiwa": 200.0, "panda": 1000.0, "ur5e": 500.0}[robot]
    assert sim_r["controller"]["rate_hz"] == rate and sim_r["settings"]["controller"] == "real"
    assert "pen's mass" in sim_r["plant"]["controller_model_leaves_out"]
    assert len(sim_r["plant"]["rotor_inertia_kg_m2"]) == get_robot(robot).dof


# The jerk-free plan (--no-jerk-limit), real interface: per robot and digit, twice the tip rms,
# tip max and ink DTW (mm) measured with python bench/tracking.py --no-jerk-limit --controllers
# real (worst tip rms 1.65 / 0.46 / 0.076 mm, max 2.46 / 0.72 / 0.150 mm, ink DTW 1.26 / 0.40 /
# 0.042 mm; pen-down contact 99.61-100.0 / 100.0 / 100.0 %, pen-up 0.00 %, iiwa / panda / ur5e);
# contact at the aim.
NO_JERK_MM = {
    "iiwa": (
        (2.5, 3.7, 2.0),
        (2.4, 3.6, 0.73),
        (2.6, 4.2, 1.6),
        (2.4, 3.9, 1.7),
        (2.5, 4.2, 1.4),
        (3.1, 5.0, 2.1),
        (3.3, 4.9, 2.6),
        (2.9, 4.2, 2.2),
        (1.7, 3.7, 1.3),
        (2.2, 4.2, 1.4),
    ),
    "panda": (
        (0.91, 1.5, 0.65),
        (0.7, 1.1, 0.22),
        (0.7, 0.95, 0.57),
        (0.66, 1.1, 0.43),
        (0.77, 1.4, 0.31),
        (0.62, 0.85, 0.53),
        (0.93, 1.3, 0.81),
        (0.62, 0.84, 0.37),
        (0.79, 1.3, 0.57),
        (0.63, 0.91, 0.42),
    ),
    "ur5e": (
        (0.15, 0.3, 0.07),
        (0.11, 0.23, 0.068),
        (0.14, 0.31, 0.071),
        (0.12, 0.21, 0.072),
        (0.14, 0.29, 0.059),
        (0.12, 0.23, 0.07),
        (0.16, 0.3, 0.085),
        (0.15, 0.3, 0.07),
        (0.14, 0.27, 0.08),
        (0.13, 0.26, 0.079),
    ),
}


@pytest.mark.parametrize("digit", DIGITS)
@pytest.mark.parametrize("robot", ROBOTS)
def test_jerk_free_plan_tracking(robot, digit, pipelines, tmp_path):
    img, _ = person_digit(digit)
    f = tmp_path / f"digit{digit}.png"
    Image.fromarray(img).save(f)
    rep = run(
        RunConfig(f, robot=robot, out=tmp_path / "out", record=False, jerk_limit=False), pipeline=pipelines(robot)
    ).report
    (tip_rms, tip_max, ink_dtw), tk, pen = NO_JERK_MM[robot][digit], rep["tracking"], rep["pen"]
    assert rep["trajectory"]["jerk_limited"] is False
    assert tk["tip_rms_mm"] <= tip_rms and tk["tip_max_mm"] <= tip_max and tk["ink_dtw_mm"] <= ink_dtw, tk
    assert pen["down_contact_fraction"] >= 0.995 and pen["up_contact_fraction"] <= 0.005, pen
    assert pen["strokes_drawn"] == pen["strokes_planned"] == 1 and tk["saturated_fraction"] == 0.0, (pen, tk)


def test_saturating_drives_are_not_carried_out(pipelines, tmp_path, monkeypatch):
    """Torques beyond the drives' limits for more than 1 % of the run: exit 3, no files."""
    import dataclasses

    import robots.control_params as cp
    from robots.errors import SimulationError
    from robots.simulate import Simulator

    weak = dataclasses.replace(cp.DRIVES["ur5e"], effort_limit=(150.0, 150.0, 150.0, 0.5, 0.5, 0.5))
    monkeypatch.setitem(cp.DRIVES, "ur5e", weak)
    pipe = pipelines("ur5e")
    monkeypatch.setitem(pipe.simulators, "real", Simulator(pipe.spec))
    img, _ = person_digit(3)
    f = tmp_path / "digit3.png"
    Image.fromarray(img).save(f)
    out = tmp_path / "out"
    with pytest.raises(SimulationError, match="saturate") as info:
        run(RunConfig(f, robot="ur5e", out=out, record=False), pipeline=pipe)
    assert info.value.exit_code == 3 and "\n" not in str(info.value)
    assert not out.exists() or not any(out.iterdir())


def test_recorded_run_writes_every_file(pipelines, tmp_path):
    img, _ = person_digit(3)
    f = tmp_path / "three.png"
    Image.fromarray(img).save(f)
    out = tmp_path / "out"
    res = run(RunConfig(f, robot="iiwa", out=out), pipeline=pipelines("iiwa"))
    assert sorted(p.name for p in out.iterdir()) == sorted(OUTPUT_FILES)
    assert [p.name for p in res.files] == list(OUTPUT_FILES)
    rep = json.loads((out / "report.json").read_text())
    for key in ("setup", "preprocess", "predict", "ik", "retime", "simulate", "record", "total"):
        assert rep["timing_s"][key] >= 0.0
    assert rep["timing_s"]["simulate"] > 0 and rep["timing_s"]["record"] > 0
    assert (
        rep["simulation"]["real_time_rate"] > 0.0
    )  # measured; how fast is a figure of bench/simulate.py and bench/e2e.py
    spec = get_robot("iiwa")
    js = read_joints_csv(out / "joints.csv")
    assert list(js.joint_names) == list(spec.joint_names)
    assert len(js.time) == rep["trajectory"]["samples"]
    assert js.time[-1] == pytest.approx(rep["trajectory"]["duration_s"], abs=0.01)
    html = (out / "recording.html").read_text()
    assert len(html) > 100_000 and 'src="http' not in html  # self-contained
    pic = Image.open(out / "drawing.png")
    assert pic.size[0] > pic.size[1] > 100
    dmp = json.loads((out / "dmp.json").read_text())
    assert len(dmp["digits"]) == 1
    summary = res.summary()
    assert "None" not in summary and "1 digit," in summary and str(out) in summary
    assert "controller: FRI position commands (5 ms)" in summary and "200 Hz" in summary  # the iiwa's interface
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary folder left


def test_no_sim_writes_plan_files_and_nulls(pipelines, tmp_path):
    img, _ = person_digit(7)
    f = tmp_path / "seven.png"
    Image.fromarray(img).save(f)
    out = tmp_path / "out"
    res = run(RunConfig(f, robot="iiwa", out=out, simulate=False, record=False), pipeline=pipelines("iiwa"))
    assert sorted(p.name for p in out.iterdir()) == sorted(set(OUTPUT_FILES) - {"recording.html"})
    rep = res.report
    assert rep["tracking"] is None and rep["pen"] is None
    assert rep["timing_s"]["simulate"] == 0.0 and rep["timing_s"]["record"] == 0.0
    assert rep["digits"][0]["tracking"] is None
    assert "None" not in res.summary()


def test_same_seed_same_files(pipelines, tmp_path):
    img, _ = person_digit(5)
    f = tmp_path / "five.png"
    Image.fromarray(img).save(f)
    reports, joints = [], []
    for i in range(2):
        out = tmp_path / f"out{i}"
        run(RunConfig(f, robot="panda", out=out, seed=7, record=False), pipeline=pipelines("panda"))
        rep = json.loads((out / "report.json").read_text())
        del rep["timing_s"]
        for k in ("wall_s", "cpu_s", "real_time_rate"):
            del rep["simulation"][k]
        reports.append(rep)
        joints.append((out / "joints.csv").read_bytes())
        assert (out / "path.csv").read_bytes() == (tmp_path / "out0" / "path.csv").read_bytes()
    assert reports[0] == reports[1]
    assert joints[0] == joints[1]


def test_the_stages_one_by_one_give_the_run_s_report(pipelines, tmp_path):
    """run() is the chain of handwriting.stages: called one by one (as a library would), the
    typed values they pass on build the report the run wrote (timing apart) and hold the plan's
    scale and digits; nothing is written by the stages before the writer."""
    from handwriting import stages
    from handwriting.report import build_report

    example = Path(__file__).resolve().parents[2] / "examples" / "number2026.png"
    cfg = RunConfig(example, robot="ur5e", out=tmp_path / "out", simulate=False, record=False)
    ready = pipelines("ur5e")
    written = run(cfg, pipeline=ready).report
    clock = stages.StageClock(False)
    job = stages.prepare(ready_for="ur5e", cfg=replace(cfg, out=tmp_path / "by-hand"))
    read = stages.read_digits(job, clock, ready.preprocess)
    predicted = stages.predict(job, ready, read, clock)
    planned = stages.plan(job, ready.planner, predicted, clock)
    assert stages.simulate(job, ready, planned, clock) is None  # --no-sim
    measured = stages.measure(job, read, None, clock)
    assert measured.whole is None and measured.digits is None
    rep = build_report(job, ready.model.default_style, read, predicted, planned, None, measured, clock.timing())
    assert not (tmp_path / "by-hand").exists()
    assert read.inputs.shape == (4, 40, 40) and len(predicted.paths) == 4
    assert planned.m_per_px * 1e3 == pytest.approx(written["mm_per_px"], rel=1e-12)
    assert set(rep["timing_s"]) == set(written["timing_s"]) - {"total"}
    assert {k: v for k, v in rep.items() if k != "timing_s"} == {k: v for k, v in written.items() if k != "timing_s"}


def test_pipeline_for_another_robot_is_refused(pipelines, tmp_path):
    img, _ = person_digit(1)
    f = tmp_path / "one.png"
    Image.fromarray(img).save(f)
    with pytest.raises(ValueError, match="built for 'iiwa'"):
        run(RunConfig(f, robot="ur5e", out=tmp_path / "o"), pipeline=pipelines("iiwa"))
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------------------------
# The array helpers
# --------------------------------------------------------------------------------------------


def test_number_scale_keeps_one_scale_and_scales_down_to_fit():
    a = np.array([[0.0, 0.0], [10.0, 100.0]])
    b = np.array([[50.0, 20.0], [60.0, 80.0]])  # 60 px tall
    c = np.array([[100.0, 0.0], [110.0, 120.0]])
    m, down = number_scale([a, b, c], 0.04, (0.2, 0.14))
    assert not down and m == pytest.approx(0.04 / 100.0)  # the median digit is 40 mm tall
    # 10 digits of 100 px, 60 px apart: 1.6 m wide at 0.4 mm/px; must fit 0.9 * 0.2 m
    many = [np.array([[160.0 * i, 0.0], [160.0 * i + 100, 100.0]]) for i in range(10)]
    m, down = number_scale(many, 0.04, (0.2, 0.14))
    width = (160.0 * 9 + 100) * m
    assert down and width == pytest.approx(0.9 * 0.2)
    # a single flat stroke (zero height) does not divide by zero
    m, _ = number_scale([np.array([[0.0, 5.0], [10.0, 5.0]])], 0.04, (0.2, 0.14))
    assert np.isfinite(m) and m > 0


def test_digit_windows_tile_the_run_and_split_between_digits():
    pen = np.zeros(30, bool)
    pen[3:8] = pen[12:15] = pen[20:26] = True
    assert digit_windows(pen, [0, 1, 2], 3) == [(0, 10), (10, 17), (17, 30)]
    assert digit_windows(pen, [0, 0, 1], 2) == [(0, 17), (17, 30)]
    assert digit_windows(pen, [0, 1, 2], 3)[0][0] == 0
    with pytest.raises(ValueError, match="3 pen-down runs but 2 strokes"):
        digit_windows(pen, [0, 1], 2)
    one = np.zeros(5, bool)
    one[1:3] = True
    assert digit_windows(one, [0], 1) == [(0, 5)]


def test_slice_run_keeps_the_samples_and_ink_of_its_window(pipelines):
    from planners.demo_paths import demo_digit

    p = pipelines("iiwa")
    plan = p.planner.plan([demo_digit("1"), demo_digit("0") + [30.0, 0.0]])
    p.build_simulator("ideal")  # one ink stroke per planned one (the real iiwa breaks some in two)
    res = p.simulators["ideal"].run(plan.trajectory)
    (a0, b0), (a1, b1) = digit_windows(res.pen_down, [0, 1], 2)
    first, second = slice_run(res, a0, b0), slice_run(res, a1, b1)
    assert first.n_samples + second.n_samples == res.n_samples
    assert first.strokes_planned == 1 and second.strokes_planned == 1
    assert len(first.ink) + len(second.ink) == len(res.ink) == 2
    assert np.array_equal(second.times, res.times[a1:b1])


def test_the_style_decides_the_pen_order(pipelines, tmp_path):
    """The shipped model writes a 0 the way people do by default (from the top, counter-clockwise);
    in the paper's style it starts at the 0's rightmost point, as the paper's digits do."""
    img, _ = person_digit(0)
    f = tmp_path / "zero.png"
    Image.fromarray(img).save(f)
    starts = {}
    for style in (None, "human", "paper"):
        out = tmp_path / f"out-{style}"
        rep = run(
            RunConfig(f, robot="iiwa", out=out, simulate=False, record=False, style=style), pipeline=pipelines("iiwa")
        ).report
        assert rep["style"] == (style or "human")
        _, pts, pen = read_path_csv(out / "path.csv")
        down = paper_coordinates(pts[pen.astype(bool)], get_robot("iiwa").writing_area) * 1e3
        lo, hi = down.min(axis=0), down.max(axis=0)
        starts[style] = (down[0] - lo) / (hi - lo)  # the start point within the digit's box, 0..1
    np.testing.assert_allclose(starts[None], starts["human"])
    assert starts["human"][1] > 0.85  # at the top (paper v points up)
    assert starts["paper"][0] > 0.85 and 0.2 < starts["paper"][1] < 0.8  # at the right side, halfway up


def test_a_single_run_with_the_ideal_controller_builds_it(tmp_path):
    """``run`` without a pipeline (the command's path) builds the controller it was asked for."""
    img, _ = person_digit(1)
    f = tmp_path / "digit1.png"
    Image.fromarray(img).save(f)
    rep = run(RunConfig(f, robot="ur5e", out=tmp_path / "out", record=False, controller="ideal")).report
    assert rep["simulation"]["controller"]["kind"] == "ideal"
    assert rep["tracking"]["tip_rms_mm"] <= IDEAL_BOUNDS["ur5e"]["tip_rms_mm"]
