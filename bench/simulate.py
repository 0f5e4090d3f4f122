"""Benchmark of the writing simulation: speed (real-time rate) and how well each robot writes.

    python bench/simulate.py [--robots iiwa,panda,ur5e] [--digits 0-9] [--repeats 1]
                             [--controllers real,ideal] [--no-model-rotor-inertia]
                             [--tip-speed M_S] [--height-mm MM] [--kp KP] [--no-record]
                             [--compare | --baseline REV]

Each robot is simulated with each controller of ``--controllers`` (``real``: the arm's real
interface on its nominal model, :mod:`robots.control_params`; ``ideal``: exact inverse
dynamics at kp, the previous controller) on the same plant (rotor inertia, friction, pen mass,
torque limits); the torque columns are the largest commanded torque over its limit and the
fraction of saturated samples.

For each robot: the one-off setup (planner, simulation diagram) once, then for each digit
(the s-MNIST generator's 301-sample pen paths, seed 0) a plan and ``repeats`` simulations.
Per digit it prints the trajectory duration, the simulation's wall and CPU time of the physics,
the real-time rate (simulated time / wall time of the physics; and the same on CPU time, which
other jobs on the machine do not inflate), the post-processing time (commands + forward
kinematics) and the measure time (ink DTW), then the tracking figures of
:func:`robots.simulate.measure`; per robot the medians and the worst values. The acceptance
thresholds (issue 12: tip error 0.1 mm rms / 0.3 mm max, the arms' repeatability; contact
>= 99.5 % of pen-down time and <= 0.5 % of pen-up time; every stroke drawn; ink DTW <= 0.5 mm)
are checked at the end and the runs that miss them listed (exit status 1).
Unless ``--no-record``, every run is also replayed into ``recording.html`` and ``drawing.png``
(in a temporary folder): their sizes and times are printed per robot (medians).
It first prints the import time of the simulation and replay modules (Drake included).

``--compare`` also runs every simulation on the reference diagram (``Simulator(reference=True)``:
Drake's PID systems with their integrator state, the arm's collision geometry, the friction as a
Python ``LeafSystem``, the plant's sampled output ports; the way before issue 13), alternating
with this one, and prints per robot the medians of both real-time rates and their ratio, and
whether every run gave the same joints, torques and contact forces bit for bit. (The reference
diagram runs this tree's ``Simulator``: changes to its monitor speed both up alike.)
``--baseline REV`` does the same with REV's ``robots/`` (``git archive``, imported as
``robots_baseline``): its ``Simulator`` and registry, this tree's plans.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

_t_import = time.perf_counter()
from robots.replay import draw_run_picture, record_html  # noqa: E402
from robots.simulate import SimSettings, Simulator, measure  # noqa: E402

_IMPORT_S = time.perf_counter() - _t_import

import numpy as np  # noqa: E402

from bench.timing import baseline_package, load_average  # noqa: E402
from handwriting.digits import digit_trajectory  # noqa: E402
from planners.planner import Planner  # noqa: E402
from robots.registry import get_robot, robot_names  # noqa: E402


def _digits(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(x) for x in text.split(",")]


def _same(a, b) -> bool:
    """Whether two runs logged the same joints, commanded torques and contact forces, bit for bit."""
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ("q", "tau_cmd", "contact_force"))


def _rates(res) -> tuple[float, float]:
    """A run's real-time rates: simulated time over the physics' wall and CPU time."""
    return float(res.times[-1]) / res.wall_time_s, float(res.times[-1]) / max(res.cpu_time_s, 1e-9)


def _compare(label: str, new: list[tuple[float, float]], old: list[tuple[float, float]], same: list[bool]) -> None:
    """Print the old way's (``label``) and this one's median real-time rates (wall, CPU) and the ratio."""
    med = statistics.median
    (ow, oc), (nw, nc) = ((med(w for w, _ in r), med(c for _, c in r)) for r in (old, new))
    print(
        f"{label} {ow:.2f}x wall ({oc:.2f}x CPU) -> this one {nw:.2f}x wall ({nc:.2f}x CPU): "
        f"{nw / ow:.2f}x wall, {nc / oc:.2f}x CPU (medians of {len(new)} alternating runs); "
        f"the same results bit for bit in {sum(same)} of {len(same)} runs"
    )


def _misses(m) -> list[str]:
    """The thresholds a run's measures ``m`` miss (empty when it meets them all)."""
    bad = []
    if not (m.tip_rms_mm <= 0.1 and m.tip_max_mm <= 0.3):
        bad.append("tip error")
    if not (m.down_contact_fraction >= 0.995 and m.up_contact_fraction <= 0.005):
        bad.append("contact")
    if m.strokes_drawn != m.strokes_planned:
        bad.append("strokes")
    if not m.ink_dtw_mm <= 0.5:
        bad.append("ink dtw")
    if m.saturated_fraction > 0.01:
        bad.append("saturation")
    return bad


def _summary(rows: list[tuple]) -> None:
    """Print the medians and the worst figures of a robot's rows (digit, duration, wall, CPU,
    the two real-time rates, post, measure time, measures)."""
    ms = [r[-1] for r in rows]
    med = statistics.median
    print(
        f"median: duration {med(r[1] for r in rows):.2f} s, real-time rate {med(r[4] for r in rows):.2f}x wall "
        f"({med(r[5] for r in rows):.2f}x CPU), post {med(r[6] for r in rows):.3f} s, "
        f"measure {med(r[7] for r in rows):.3f} s"
    )
    print(
        f"worst:  real-time rate {min(r[4] for r in rows):.2f}x wall ({min(r[5] for r in rows):.2f}x CPU), "
        f"tip rms {max(m.tip_rms_mm for m in ms):.4f} mm, tip max {max(m.tip_max_mm for m in ms):.4f} mm, "
        f"ink DTW {max(m.ink_dtw_mm for m in ms):.4f} mm, down contact {min(m.down_contact_fraction for m in ms):.5f}, "
        f"up contact {max(m.up_contact_fraction for m in ms):.5f}, joint max {max(m.joint_max_rad for m in ms):.2e} rad, "
        f"torque ratio {max(m.max_torque_ratio for m in ms):.3f}, saturated {max(m.saturated_fraction for m in ms):.4f}"
    )


def _bench_robot(
    spec,
    settings: SimSettings,
    plans: dict,
    paths: dict,
    out_dir: Path | None,
    repeats: int,
    other: tuple[str, Any] | None = None,
) -> list[str]:
    """Simulate every plan of ``plans`` with ``settings``; print a row per digit and the
    medians (with ``other``, a label and an old way's simulator run alternately, its medians
    too); return the runs that miss the thresholds."""
    name = spec.name
    sim = Simulator(spec, settings)
    ref = None if other is None else other[1]
    new_rates: list[tuple[float, float]] = []
    old_rates: list[tuple[float, float]] = []
    same: list[bool] = []
    ctrl = sim.describe()["controller"]
    print(
        f"{name} / {settings.controller}: {ctrl['name']}, simulator setup {sim.setup_time_s:.3f} s, "
        f"depth {settings.pen_down_depth_m * 1e3:.2f} mm"
    )
    print(
        "digit  dur_s  wall_s  cpu_s  rt_wall  rt_cpu  post_s  meas_s | joint_rms  tip_rms  tip_max  "
        "ink_dtw  down     up       strokes  F_mean  F_max  tau_ratio  saturated"
    )
    rows = []
    rec: list[tuple[float, float, float, float, float]] = []
    failures = []
    for d, plan in plans.items():
        traj = plan.trajectory
        walls, cpus = [], []
        for _ in range(repeats):
            res = sim.run(traj)
            walls.append(res.wall_time_s)
            cpus.append(res.cpu_time_s)
            if ref is not None:
                old = ref.run(traj)
                same.append(_same(res, old))
                new_rates.append(_rates(res))
                old_rates.append(_rates(old))
        wall = statistics.median(walls)
        cpu = max(statistics.median(cpus), 1e-9)
        tm = time.perf_counter()
        m = measure(res, None, spec)
        t_meas = time.perf_counter() - tm
        sim_t = float(res.times[-1])
        rows.append((d, traj.duration, wall, cpu, sim_t / wall, sim_t / cpu, res.post_time_s, t_meas, m))
        if out_dir is not None:
            tr = time.perf_counter()
            info = record_html(spec, res, out_dir / f"{name}-{d}.html")
            t_html = time.perf_counter() - tr
            tp = time.perf_counter()
            draw_run_picture(np.zeros((40, 40)), paths[d], res, spec, out_dir / f"{name}-{d}.png")
            rec.append((info.size_bytes / 1e6, t_html, info.write_s, time.perf_counter() - tp, info.frames))
        print(
            f"{d:5d}  {traj.duration:5.2f}  {wall:6.3f}  {cpu:5.3f}  {sim_t / wall:6.2f}x  {sim_t / cpu:5.2f}x  "
            f"{res.post_time_s:6.3f}  {t_meas:6.3f} | {m.joint_rms_rad:9.2e}  {m.tip_rms_mm:7.4f}  "
            f"{m.tip_max_mm:7.4f}  {m.ink_dtw_mm:7.4f}  {m.down_contact_fraction:.5f}  "
            f"{m.up_contact_fraction:.5f}  {m.strokes_drawn}/{m.strokes_planned}      "
            f"{m.mean_force_n:6.2f}  {m.max_force_n:5.2f}  {m.max_torque_ratio:9.3f}  {m.saturated_fraction:9.4f}"
        )
        bad = _misses(m)
        if bad:
            failures.append(f"{name} / {settings.controller} digit {d}: {', '.join(bad)}")
    _summary(rows)
    med = statistics.median
    if other is not None:
        _compare(other[0], new_rates, old_rates, same)
    if rec:
        print(
            f"recording.html: {med(r[0] for r in rec):.2f} MB, {med(r[4] for r in rec):.0f} frames, "
            f"{med(r[1] for r in rec):.3f} s in all (StaticHtml + write {med(r[2] for r in rec):.3f} s); "
            f"drawing.png {med(r[3] for r in rec):.3f} s (medians)"
        )
    return failures


def _baseline_modules(rev: str, folder: Path) -> tuple[Any, Any]:
    """``rev``'s ``robots.simulate`` and ``robots.registry`` (as ``robots_baseline``)."""
    name = baseline_package(rev, "robots", folder)
    return importlib.import_module(f"{name}.simulate"), importlib.import_module(f"{name}.registry")


def _old_way(spec, settings: dict, compare: bool, baseline: tuple[str, Any, Any] | None) -> tuple[str, Any] | None:
    """The old way run alternately with this tree's simulator of ``spec`` and ``settings``
    (SimSettings' keywords): the reference diagram (``compare``), a baseline's (``(rev,
    simulate module, registry module)``) Simulator, or none."""
    if compare:
        return "reference diagram", Simulator(spec, SimSettings(**settings), reference=True)
    if baseline is not None:
        rev, simulate, registry = baseline
        return f"{rev}'s robots/", simulate.Simulator(registry.get_robot(spec.name), simulate.SimSettings(**settings))
    return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default=",".join(robot_names()))
    ap.add_argument("--digits", default="0-9")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--tip-speed", type=float, default=None, help="pen-tip speed limit (m/s), default none")
    ap.add_argument("--height-mm", type=float, default=None, help="digit height (default: each robot's)")
    ap.add_argument("--kp", type=float, default=None, help="controller kp (kd = 2 sqrt(kp))")
    ap.add_argument("--no-record", action="store_true", help="skip recording.html and drawing.png")
    ap.add_argument("--controllers", default="real,ideal", help="controllers to compare (real, ideal)")
    ap.add_argument(
        "--no-model-rotor-inertia",
        action="store_true",
        help="the real controllers' nominal model without the rotor inertia too",
    )
    ap.add_argument("--no-jerk-limit", action="store_true", help="plan without the jerk limit (if the planner has one)")
    old = ap.add_mutually_exclusive_group()
    old.add_argument(
        "--compare", action="store_true", help="also run the reference (pre-issue-13) diagram, alternating; print both"
    )
    old.add_argument("--baseline", metavar="REV", help="also run REV's robots/ simulator, alternating; print both")
    args = ap.parse_args(argv)
    print(f"import robots.simulate + robots.replay (pydrake, cv2): {_IMPORT_S:.2f} s; {load_average()}")
    keep = tempfile.TemporaryDirectory(prefix="bench-simulate-baseline-")
    baseline = None if args.baseline is None else (args.baseline, *_baseline_modules(args.baseline, Path(keep.name)))
    out_dir = Path(tempfile.mkdtemp(prefix="bench-simulate-"))
    rng = np.random.default_rng(0)
    paths = {d: digit_trajectory(d, rng) for d in range(10)}
    digits = _digits(args.digits)
    gains = {} if args.kp is None else dict(kp=args.kp, kd=2.0 * math.sqrt(args.kp))
    plan_kw = {"jerk_limit": False} if args.no_jerk_limit else {}
    height = None if args.height_mm is None else args.height_mm / 1000.0
    failures: list[str] = []
    for name in args.robots.split(","):
        spec = get_robot(name)
        t0 = time.perf_counter()
        planner = Planner(spec)
        t1 = time.perf_counter()
        plans = {
            d: planner.plan([paths[d]], height_m=height, tip_speed_limit=args.tip_speed, **plan_kw) for d in digits
        }
        print(f"\n{name}: planner setup {t1 - t0:.3f} s")
        for controller in args.controllers.split(","):
            kw = dict(
                controller=controller,
                max_saturated_fraction=1.0,
                model_rotor_inertia=not args.no_model_rotor_inertia,
                **gains,
            )
            other = _old_way(spec, kw, args.compare, baseline)
            failures += _bench_robot(
                spec, SimSettings(**kw), plans, paths, None if args.no_record else out_dir, args.repeats, other
            )
    print(f"\n{load_average()}")
    keep.cleanup()
    for f in out_dir.iterdir():
        f.unlink()
    out_dir.rmdir()
    if failures:
        print("missed the thresholds:\n  " + "\n  ".join(failures))
        return 1
    print(
        "all runs within the thresholds (tip 0.1 mm rms / 0.3 mm max, contact >= 99.5 % down / <= 0.5 % up, "
        "every stroke drawn, ink DTW <= 0.5 mm, saturated <= 1 %)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
