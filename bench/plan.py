"""Benchmark of planning one digit: per-stage wall times and the plan's quality, per robot.

    python bench/plan.py [--repeats 5] [--robots iiwa,panda,ur5e] [--height-mm 40]

For each robot: the one-off setup (plant, IK program) once, then for each digit 0-9 (the
s-MNIST generator's 301-sample pen paths, seed 0) ``repeats`` plans; it prints the medians of
the stages (place = strokes to waypoints, ik = place + joint path, retime = TOPP-RA + dense
check, total = ik + retime), and over the ten digits: waypoints, duration, the dense (1 kHz)
velocity / acceleration ratios, the fraction of time a limit is saturated (>= 95 % of it), the
duration ratio against the same plan retimed on a 4 x denser TOPP-RA grid, and the IK errors.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from handwriting.digits import digit_trajectory  # noqa: E402
from planners.ik import IKSettings, JointPathSolver  # noqa: E402
from planners.planner import Planner  # noqa: E402
from planners.retime import RetimeSettings, retime  # noqa: E402
from planners.trajectory import check_limits  # noqa: E402
from robots.registry import get_robot, robot_names  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--robots", default=",".join(robot_names()))
    ap.add_argument("--height-mm", type=float, default=None, help="digit height (default: each robot's)")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    digits = [digit_trajectory(d, rng) for d in range(10)]
    dense = RetimeSettings(grid_per_interval=4 * RetimeSettings().grid_per_interval)
    print(f"plan one digit (301-sample s-MNIST paths, digits 0-9, {args.repeats} repeats each); times in ms")
    for name in args.robots.split(","):
        spec = get_robot(name)
        t0 = time.perf_counter()
        planner = Planner(spec)
        setup = time.perf_counter() - t0
        planner.plan([digits[0]])  # warm-up (imports, caches)
        times: dict[str, list[float]] = {"place": [], "ik": [], "retime": [], "total": []}
        rows = []
        for stroke in digits:
            plan = None
            for _ in range(args.repeats):
                h = None if args.height_mm is None else args.height_mm / 1000.0
                plan = planner.plan([stroke], height_m=h)
                for k in ("place", "ik", "retime"):
                    times[k].append(plan.timings[k])
                times["total"].append(plan.timings["ik"] + plan.timings["retime"])
            assert plan is not None
            fine = retime(plan.joint_path, spec, settings=dense)
            sat90 = check_limits(plan.trajectory, spec, threshold=0.90).saturated_fraction
            sat99 = check_limits(plan.trajectory, spec, threshold=0.99).saturated_fraction
            rows.append((plan.pen_plan.n_waypoints, plan.trajectory.duration, plan.limits.max_velocity_ratio,
                         plan.limits.max_acceleration_ratio, plan.limits.saturated_fraction,
                         plan.trajectory.duration / fine.duration, plan.joint_path.max_error_m,
                         plan.joint_path.mean_error_m, plan.joint_path.max_axis_error_rad,
                         plan.joint_path.max_joint_step_rad, sat90, sat99))
        r = np.array(rows)
        med = {k: 1000 * statistics.median(v) for k, v in times.items()}
        print(f"\n{name}: setup {1000 * setup:.0f} ms; median place {med['place']:.1f}, ik {med['ik']:.1f}, "
              f"retime {med['retime']:.1f}, ik+retime {med['total']:.1f} "
              f"(max {1000 * max(times['total']):.0f}) ms")
        print(f"  waypoints median {np.median(r[:, 0]):.0f}; duration {r[:, 1].min():.2f}-{r[:, 1].max():.2f} s")
        print(f"  dense 1 kHz check: max |qd|/limit {r[:, 2].max():.4f}, max |qdd|/limit {r[:, 3].max():.4f}")
        print(f"  saturated (>= 95 % of a limit): min {r[:, 4].min():.3f}, median {np.median(r[:, 4]):.3f} of the time "
              f"(>= 90 %: min {r[:, 10].min():.3f}; >= 99 %: min {r[:, 11].min():.3f})")
        print(f"  duration / duration on a 4x denser grid: max {r[:, 5].max():.4f}, median {np.median(r[:, 5]):.4f}")
        print(f"  IK tip error (Drake FK): max {r[:, 6].max() * 1e3:.2e} mm, mean {r[:, 7].mean() * 1e3:.2e} mm; "
              f"pen axis max {np.degrees(r[:, 8].max()):.1e} deg; max joint step {r[:, 9].max():.4f} rad")
        # Drake's InverseKinematics (SNOPT) at every waypoint, for comparison with the tracker.
        snopt = JointPathSolver(spec, IKSettings(method="snopt"))
        pen_plan = planner.place([digits[8]])
        ts = []
        for _ in range(3):
            t0 = time.perf_counter()
            jp = snopt.solve(pen_plan)
            ts.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        planner.solver.solve(pen_plan)
        t_tr = time.perf_counter() - t0
        k = pen_plan.n_waypoints
        print(f"  IK per waypoint (digit 8, {k} waypoints): tracker {1e6 * t_tr / k:.0f} us, SNOPT at every "
              f"waypoint {1e6 * statistics.median(ts) / k:.0f} us (max error {jp.max_error_m * 1e3:.1e} mm)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
