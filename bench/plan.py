"""Benchmark of planning one digit: per-stage wall times and the plan's quality, per robot.

    python bench/plan.py [--repeats 5] [--robots iiwa,panda,ur5e] [--height-mm 40] [--no-compare]
    python bench/plan.py --ab {local,smoothing,solver,c,cscan} [--repeats 3]
    python bench/plan.py --baseline REV [--repeats 3]

Issue 13's goal, printed per robot with PASS/FAIL: ik + retime of the shipped (jerk-limited)
plan of one digit, the median over the digits 0-9 of each digit's median, at most 40 ms.
``--baseline REV``: the same figure for REV's ``planners/`` (``git archive``, imported as
``planners_baseline``; the rest of this tree) and for this tree in one process, plan by plan
in turn, with the ratios and a digest of every plan's joint samples (the same digest: the
same plans).

Jerk limit (the default plan) against TOPP-RA's jerk-free plan (``--no-jerk-limit``), side by
side per robot: the planning time (ik + retime) of both, the duration ratio (jerk-limited /
jerk-free) over the ten digits, the largest jerk ratio of both (the jerk-free plan's by finite
differences of its accelerations at 1 kHz), and a second option for the pen-up hops (the
two-waypoint straight pieces): Ruckig's exact time-optimal jerk-limited rest-to-rest profile
(state to state, offline) against our filtered trapezoid, with the plan duration it would give
and its computation time.

For each robot: the one-off setup (plant, IK program) once, then for each digit 0-9 (the
s-MNIST generator's 301-sample pen paths, seed 0) ``repeats`` plans; it prints the medians of
the stages (place = strokes to waypoints, ik = place + joint path, retime = TOPP-RA + dense
check, total = ik + retime), and over the ten digits: waypoints, duration, the dense (1 kHz)
velocity / acceleration ratios, the fraction of time a limit is saturated (>= 95 % of it), the
duration ratio against the same plan retimed on a 4 x denser TOPP-RA grid, and the IK errors.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import hashlib
import importlib
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
GOAL_MS = 40.0

import numpy as np  # noqa: E402

from bench.timing import baseline_package  # noqa: E402
from handwriting.digits import digit_trajectory  # noqa: E402
from planners import _accel  # noqa: E402
from planners.ik import IKSettings, JointPathSolver  # noqa: E402
from planners.planner import Planner  # noqa: E402
from planners.retime import RetimeSettings, retime  # noqa: E402
from planners.trajectory import check_limits, sample_times  # noqa: E402
from robots.registry import get_robot, robot_names  # noqa: E402


def _ruckig_hop(piece, spec) -> float:
    """Ruckig's time-optimal jerk-limited rest-to-rest duration (s) of a straight piece."""
    import ruckig

    q0, q1 = piece.path(piece.s[0]), piece.path(piece.s[-1])
    d = np.abs(q1 - q0)
    m = d > 0
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [1.0]
    inp.max_velocity = [float(np.min(spec.v_max[m] / d[m]))]
    inp.max_acceleration = [float(np.min(spec.a_max[m] / d[m]))]
    inp.max_jerk = [float(np.min(spec.j_max[m] / d[m]))]
    out = ruckig.Trajectory(1)
    if ruckig.Ruckig(1).calculate(inp, out) != ruckig.Result.Working:
        raise RuntimeError("ruckig failed")
    return float(out.duration)


def _compare(planner: Planner, stroke: np.ndarray, plan, repeats: int) -> dict:
    """The jerk-free plan of the same digit and the Ruckig hops of the jerk-limited plan."""
    spec = planner.spec
    t_free: list[float] = []
    cpu_free: list[float] = []
    free = None
    for _ in range(repeats):
        c0 = time.process_time()
        free = planner.plan([stroke], jerk_limit=False)
        t_free.append(free.timings["ik"] + free.timings["retime"])
        cpu_free.append(time.process_time() - c0)
    assert free is not None
    hops = [p for p in plan.trajectory.pieces if len(p.path.x) == 2]
    t0 = time.perf_counter()
    exact = [_ruckig_hop(p, spec) for p in hops]
    t_ruckig = time.perf_counter() - t0
    ours = sum(p.duration for p in hops)
    return {
        "t_free": statistics.median(t_free),
        "cpu_free": statistics.median(cpu_free),
        "ratio": plan.trajectory.duration / free.trajectory.duration,
        "jerk": plan.limits.max_jerk_ratio,
        "free_jerk": free.limits.max_jerk_ratio,
        "hops": len(hops),
        "hop_ratio": ours / sum(exact) if hops else 1.0,
        "ruckig_ratio": (plan.trajectory.duration - ours + sum(exact)) / free.trajectory.duration,
        "t_ruckig": t_ruckig,
    }


def _print_compare(c: list[dict]) -> None:
    g = {k: np.array([x[k] for x in c]) for k in c[0]}
    print(
        f"  jerk-free (--no-jerk-limit): median ik+retime {1000 * np.median(g['t_free']):.1f} ms "
        f"(CPU of a whole plan {1000 * np.median(g['cpu_free']):.1f} ms); "
        f"max jerk / limit {g['free_jerk'].max():.2f} (1 kHz finite differences)"
    )
    print(
        f"  jerk-limited / jerk-free duration: median {np.median(g['ratio']):.4f}, max {g['ratio'].max():.4f}; "
        f"max jerk / limit {g['jerk'].max():.4f}"
    )
    print(
        f"  pen-up hops (straight pieces, {int(g['hops'].sum())} in all): filtered trapezoid / Ruckig's exact "
        f"profile median {np.median(g['hop_ratio']):.3f}, max {g['hop_ratio'].max():.3f}; with Ruckig's hops the "
        f"duration ratio would be median {np.median(g['ruckig_ratio']):.4f}, max {g['ruckig_ratio'].max():.4f} "
        f"(Ruckig {1e6 * np.median(g['t_ruckig'] / np.maximum(g['hops'], 1)):.0f} us per hop)"
    )


def _variants(which: str, planner: Planner) -> dict[str, Callable[[], object]]:
    """The variants compared by ``--ab``, each as a call that selects it (the default first)."""
    base = planner.settings
    rs, pl = base.retime, base.placement
    use = functools.partial(setattr, planner, "settings")
    if which == "local":
        without = dataclasses.replace(
            base, retime=dataclasses.replace(rs, jerk=dataclasses.replace(rs.jerk, max_local=0))
        )
        return {"with": lambda: use(base), "without": lambda: use(without)}
    if which == "smoothing":
        pchip = dataclasses.replace(base, placement=dataclasses.replace(pl, smoothing_m=0.0))
        return {f"smoothing {pl.smoothing_m * 1e6:g} um": lambda: use(base), "PCHIP": lambda: use(pchip)}
    if which == "solver":
        toppra = dataclasses.replace(base, retime=dataclasses.replace(rs, solver="toppra"))
        return {"reachability": lambda: use(base), "toppra": lambda: use(toppra)}
    if which in ("c", "cscan"):  # every compiled module (HANDWRITE_NO_C=1's switch), or planners._cscan alone
        compiled = {n: getattr(_accel, n) for n in (_accel.__all__ if which == "c" else ["cscan"])}
        if None in compiled.values():
            raise SystemExit(
                f"bench/plan.py: --ab {which} needs {sorted(compiled)} built (pip install; HANDWRITE_NO_C unset)"
            )

        def use(on: bool) -> None:
            for n, module in compiled.items():
                setattr(_accel, n, module if on else None)

        names = ", ".join(f"planners._{n}" for n in compiled)
        return {f"compiled ({names})": lambda: use(True), f"Python (no {names})": lambda: use(False)}
    raise SystemExit(f"bench/plan.py: --ab must be one of local, smoothing, solver, c, cscan, got {which!r}")


def _ab(which: str, names: list[str], digits: list[np.ndarray], repeats: int) -> None:
    """CPU of a whole plan, wall ik + retime and the goal figure under each variant of ``which``,
    plan by plan in turn in one process (the order swapped every repeat: fairer than separate
    runs on a busy machine), the goal figures' ratio, and the duration ratio jerk-limited /
    jerk-free of each variant (the jerk-free plan under the same variant)."""
    print(
        f"A/B {which} (digits 0-9, {repeats} repeats, plan by plan in turn); CPU of a whole plan and wall ik+retime in ms"
    )
    for name in names:
        planner = Planner(get_robot(name))
        kinds = _variants(which, planner)
        planner.plan([digits[0]])
        cpu: dict[str, list[float]] = {k: [] for k in kinds}
        wall: dict[str, list[list[float]]] = {k: [] for k in kinds}
        ratio: dict[str, list[float]] = {k: [] for k in kinds}
        digest = {k: hashlib.sha256() for k in kinds}
        for stroke in digits:
            duration: dict[str, float] = {}
            for k in kinds:
                wall[k].append([])
            for r in range(repeats):
                for k in list(kinds)[:: 1 if r % 2 == 0 else -1]:
                    kinds[k]()
                    w, c, duration[k] = _timed(planner, stroke, digest[k] if r == 0 else None)
                    cpu[k].append(c)
                    wall[k][-1].append(w)
            for k, select in kinds.items():
                select()
                ratio[k].append(duration[k] / planner.plan([stroke], jerk_limit=False).trajectory.duration)
        goal = {}
        for k in kinds:
            per_digit = [statistics.median(w) for w in wall[k]]
            goal[k] = statistics.median(per_digit)
            flat = [x for w in wall[k] for x in w]
            print(
                f"{name} {k}: CPU median {1000 * statistics.median(cpu[k]):.1f}, wall ik+retime median "
                f"{1000 * statistics.median(flat):.1f}; duration ratio median / max "
                f"{np.median(ratio[k]):.4f} / {max(ratio[k]):.4f}; digest {digest[k].hexdigest()[:16]}"
            )
            print(_goal_line(name, per_digit))
        first, *others = kinds
        for k in others:
            print(
                f"  {k} / {first}: goal figure {goal[k] / goal[first]:.2f}x, CPU "
                f"{statistics.median(cpu[k]) / statistics.median(cpu[first]):.2f}x"
            )
        print(f"  (load average {os.getloadavg()[0]:.1f})")
        kinds[first]()


def _measure(
    planner: Planner, digits: list[np.ndarray], args: argparse.Namespace, dense: RetimeSettings
) -> tuple[dict[str, list[float]], list[float], list[tuple], list[dict]]:
    """Stage times (s), CPU of whole plans (s), a row of plan figures per digit and the jerk-free
    comparison per digit (see the module docstring)."""
    spec = planner.spec
    planner.plan([digits[0]])  # warm-up (imports, caches)
    times: dict[str, list[float]] = {"place": [], "ik": [], "retime": [], "total": []}
    cpu: list[float] = []
    rows: list[tuple] = []
    compare: list[dict] = []
    for stroke in digits:
        plan = None
        for _ in range(args.repeats):
            h = None if args.height_mm is None else args.height_mm / 1000.0
            c0 = time.process_time()
            plan = planner.plan([stroke], height_m=h)
            cpu.append(time.process_time() - c0)
            for k in ("place", "ik", "retime"):
                times[k].append(plan.timings[k])
            times["total"].append(plan.timings["ik"] + plan.timings["retime"])
        assert plan is not None
        fine = retime(plan.joint_path, spec, settings=dense)
        if not args.no_compare:
            compare.append(_compare(planner, stroke, plan, args.repeats))
        sat90 = check_limits(plan.trajectory, spec, threshold=0.90).saturated_fraction
        sat99 = check_limits(plan.trajectory, spec, threshold=0.99).saturated_fraction
        rows.append(
            (
                plan.pen_plan.n_waypoints,
                plan.trajectory.duration,
                plan.limits.max_velocity_ratio,
                plan.limits.max_acceleration_ratio,
                plan.limits.saturated_fraction,
                plan.jerk_free_duration / fine.duration,
                plan.joint_path.max_error_m,
                plan.joint_path.mean_error_m,
                plan.joint_path.max_axis_error_rad,
                plan.joint_path.max_joint_step_rad,
                sat90,
                sat99,
            )
        )
    return times, cpu, rows, compare


def _print_snopt(planner: Planner, stroke: np.ndarray) -> None:
    """Drake's InverseKinematics (SNOPT) at every waypoint of ``stroke``, against the tracker."""
    spec = planner.spec
    snopt = JointPathSolver(spec, IKSettings(method="snopt"))
    pen_plan = planner.place([stroke])
    ts = []
    for _ in range(3):
        t0 = time.perf_counter()
        jp = snopt.solve(pen_plan)
        ts.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    planner.solver.solve(pen_plan)
    t_tr = time.perf_counter() - t0
    k = pen_plan.n_waypoints
    print(
        f"  IK per waypoint (digit 8, {k} waypoints): tracker {1e6 * t_tr / k:.0f} us, SNOPT at every "
        f"waypoint {1e6 * statistics.median(ts) / k:.0f} us (max error {jp.max_error_m * 1e3:.1e} mm)"
    )


def _goal_line(name: str, per_digit_s: list[float]) -> str:
    """Issue 13's planning goal: the median over the digits of each digit's median ik + retime."""
    med = 1000 * statistics.median(per_digit_s)
    verdict = "PASS" if med <= GOAL_MS else "FAIL"
    return (
        f"  GOAL {name}: ik+retime one digit, median over digits 0-9 {med:.1f} ms "
        f"(worst digit {1000 * max(per_digit_s):.1f} ms); goal <= {GOAL_MS:g} ms: {verdict}"
    )


def _baseline_planner(rev: str, folder: str) -> type:
    """``rev``'s planners/ (``git archive``) as the package ``planners_baseline`` under
    ``folder`` (its own imports renamed), and its Planner class (robots/ is this tree's)."""
    module = importlib.import_module(baseline_package(rev, "planners", Path(folder)) + ".planner")
    if module.retime.__module__ != "planners_baseline.retime":
        raise SystemExit(f"bench/plan.py: {rev}'s planner uses {module.retime.__module__}, not its own retime")
    return module.Planner


def _timed(planner, stroke: np.ndarray, digest=None) -> tuple[float, float, float]:
    """Wall ik + retime and CPU of one whole plan (s) and its duration (s); its joint samples at
    100 Hz into ``digest`` (a hashlib object; None: no samples)."""
    c0 = time.process_time()
    plan = planner.plan([stroke])
    cpu = time.process_time() - c0
    if digest is not None:
        traj = plan.trajectory
        digest.update(np.hstack(traj.sample(sample_times(traj.duration, 100.0))).tobytes())
    return plan.timings["ik"] + plan.timings["retime"], cpu, plan.trajectory.duration


def _baseline(rev: str, names: list[str], digits: list[np.ndarray], repeats: int) -> None:
    """This tree's planner against ``rev``'s in one process, plan by plan in turn (the order
    swapped every repeat), per robot: the goal figure of both, CPU medians, the ratios and a
    digest of every plan's joint samples (the same digest: the same plans)."""
    with tempfile.TemporaryDirectory(prefix="plan-baseline-") as folder:
        old_planner = _baseline_planner(rev, folder)
        print(f"baseline {rev}'s planners/ against this tree, plan by plan in turn, {repeats} repeats a digit")
        for name in names:
            spec = get_robot(name)
            kinds = {"this tree": Planner(spec), rev: old_planner(spec)}
            wall: dict[str, list[list[float]]] = {k: [] for k in kinds}
            cpu: dict[str, list[float]] = {k: [] for k in kinds}
            digest = {k: hashlib.sha256() for k in kinds}
            for p in kinds.values():
                p.plan([digits[0]])
            for stroke in digits:
                for k in kinds:
                    wall[k].append([])
                for r in range(repeats):
                    for k in list(kinds)[:: 1 if r % 2 == 0 else -1]:
                        w, c, _ = _timed(kinds[k], stroke, digest[k] if r == 0 else None)
                        wall[k][-1].append(w)
                        cpu[k].append(c)
            med = {}
            for k in kinds:
                per_digit = [statistics.median(w) for w in wall[k]]
                med[k] = (statistics.median(per_digit), statistics.median(cpu[k]))
                print(
                    f"{name} {k}: CPU of a whole plan median {1000 * med[k][1]:.1f} ms; digest {digest[k].hexdigest()[:16]}"
                )
                print(_goal_line(name, per_digit))
            print(
                f"  {rev} / this tree: wall ik+retime {med[rev][0] / med['this tree'][0]:.2f}x, CPU "
                f"{med[rev][1] / med['this tree'][1]:.2f}x (load average {os.getloadavg()[0]:.1f})"
            )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--robots", default=",".join(robot_names()))
    ap.add_argument("--height-mm", type=float, default=None, help="digit height (default: each robot's)")
    ap.add_argument("--no-compare", action="store_true", help="skip the jerk-free and Ruckig comparison")
    ap.add_argument(
        "--ab",
        choices=("local", "smoothing", "solver", "c", "cscan"),
        help="only the CPU, wall time, goal figure and duration ratios with / without the local slow-down, the "
        "stroke smoothing, the structured TOPP-RA solver (against the toppra library), the compiled kernels "
        "(c: all of planners._accel's modules, as HANDWRITE_NO_C=1 switches them; cscan: planners._cscan alone; "
        "against the Python code), plan by plan in turn",
    )
    ap.add_argument("--local-ab", action="store_const", const="local", dest="ab", help="the same as --ab local")
    ap.add_argument("--baseline", metavar="REV", help="this tree against REV's planners/ (see above)")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    digits = [digit_trajectory(d, rng) for d in range(10)]
    if args.baseline:
        _baseline(args.baseline, args.robots.split(","), digits, args.repeats)
        return 0
    if args.ab:
        _ab(args.ab, args.robots.split(","), digits, args.repeats)
        return 0
    dense = RetimeSettings(grid_per_interval=4 * RetimeSettings().grid_per_interval, jerk_limit=False)
    print(f"plan one digit (301-sample s-MNIST paths, digits 0-9, {args.repeats} repeats each); times in ms")
    for name in args.robots.split(","):
        spec = get_robot(name)
        t0 = time.perf_counter()
        planner = Planner(spec)
        setup = time.perf_counter() - t0
        times, cpu, rows, compare = _measure(planner, digits, args, dense)
        r = np.array(rows)
        med = {k: 1000 * statistics.median(v) for k, v in times.items()}
        print(
            f"\n{name}: setup {1000 * setup:.0f} ms; median place {med['place']:.1f}, ik {med['ik']:.1f}, "
            f"retime {med['retime']:.1f}, ik+retime {med['total']:.1f} "
            f"(max {1000 * max(times['total']):.0f}) ms"
        )
        print(f"  waypoints median {np.median(r[:, 0]):.0f}; duration {r[:, 1].min():.2f}-{r[:, 1].max():.2f} s")
        print(f"  dense 1 kHz check: max |qd|/limit {r[:, 2].max():.4f}, max |qdd|/limit {r[:, 3].max():.4f}")
        print(
            f"  saturated (>= 95 % of a limit): min {r[:, 4].min():.3f}, median {np.median(r[:, 4]):.3f} of the time "
            f"(>= 90 %: min {r[:, 10].min():.3f}; >= 99 %: min {r[:, 11].min():.3f})"
        )
        print(
            f"  jerk-free duration / the same on a 4x denser grid: max {r[:, 5].max():.4f}, "
            f"median {np.median(r[:, 5]):.4f}"
        )
        print(
            f"  CPU time of a whole plan (place, ik, retime, check; this process): median "
            f"{1000 * statistics.median(cpu):.1f} ms"
        )
        if compare:
            _print_compare(compare)
        totals = times["total"]
        print(
            _goal_line(
                name, [statistics.median(totals[i : i + args.repeats]) for i in range(0, len(totals), args.repeats)]
            )
        )
        print(
            f"  IK tip error (Drake FK): max {r[:, 6].max() * 1e3:.2e} mm, mean {r[:, 7].mean() * 1e3:.2e} mm; "
            f"pen axis max {np.degrees(r[:, 8].max()):.1e} deg; max joint step {r[:, 9].max():.4f} rad"
        )
        _print_snopt(planner, digits[8])
    return 0


if __name__ == "__main__":
    sys.exit(main())
