"""Benchmark of the dense jerk check: the compiled kernel (planners._cjerk) against the NumPy code.

    python bench/dense_check.py [--robots iiwa,panda,ur5e] [--repeats 7] [--plan-repeats 3]

For each robot: every ``planners.retime.jerk_check`` call of the shipped plans of the digits 0-9
(bench/plan.py's s-MNIST paths, seed 0) is captured, then replayed ``repeats`` times through
both paths in turn (the order swapped every round), CPU time per round; it prints the median CPU
of a check and of a plan's checks for each path and their ratio, and whether every field of
every check is the same bytes both ways. Then the whole plan (ik + retime, the other compiled
kernels as built) with the kernel and without it, plan by plan in turn, ``plan-repeats`` each:
the CPU and wall medians, their ratio and a digest of every plan's joint samples (the same
digest: the same plans).
"""

from __future__ import annotations

import argparse
import hashlib
import math
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bench.timing import load_average  # noqa: E402
from handwriting.digits import digit_trajectory  # noqa: E402
from planners import _accel, retime  # noqa: E402
from planners.planner import Planner  # noqa: E402
from planners.trajectory import sample_times  # noqa: E402
from robots.registry import get_robot  # noqa: E402

_FIELDS = ("rv", "ra", "rj", "law_dominated", "s", "sd", "stretch")


def _captured(planner: Planner, digits: list[np.ndarray]) -> list[tuple]:
    """The arguments of every dense check of the digits' plans."""
    calls: list[tuple] = []
    real = retime.jerk_check

    def spy(*args):
        calls.append(args)
        return real(*args)

    retime.jerk_check = spy  # type: ignore[assignment]
    try:
        for stroke in digits:
            planner.plan([stroke])
    finally:
        retime.jerk_check = real
    return calls


def _same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _replay(calls: list[tuple], kernels: dict, repeats: int) -> dict[str, list[float]]:
    """CPU seconds of one pass over ``calls`` under each kernel setting, ``repeats`` rounds."""
    cpu: dict[str, list[float]] = {k: [] for k in kernels}
    for r in range(repeats):
        for k in list(kernels)[:: 1 if r % 2 == 0 else -1]:
            _accel.cjerk = kernels[k]
            t0 = time.process_time()
            for args in calls:
                retime.jerk_check(*args)
            cpu[k].append(time.process_time() - t0)
    return cpu


def _checks(name: str, calls: list[tuple], kernels: dict, repeats: int, n_plans: int) -> None:
    same = 0
    for args in calls:
        out = {}
        for k, mod in kernels.items():
            _accel.cjerk = mod
            out[k] = retime.jerk_check(*args)
        a, b = out.values()
        same += all(_same(getattr(a, f), getattr(b, f)) for f in _FIELDS)
    cpu = _replay(calls, kernels, repeats)
    med = {k: statistics.median(v) for k, v in cpu.items()}
    samples = [_samples(*args) for args in calls]
    print(f"{name}: {len(calls)} checks in {n_plans} plans (median {np.median(samples):.0f} samples each)")
    for k, v in med.items():
        print(f"  {k}: CPU {1e6 * v / len(calls):.1f} us a check, {1e3 * v / n_plans:.2f} ms a plan")
    (first, a), (second, b) = med.items()
    print(f"  {first} / {second}: {a / b:.2f}x; every field the same bytes: {same}/{len(calls)} checks")


def _samples(piece, v_max, a_max, j_max, rate_hz, *_) -> int:
    """The sample count of a check (jerk_check's: the rate, the law's knots, the breakpoints)."""
    return max(math.ceil(piece.duration * rate_hz) + 1, 2) + len(piece.t) + len(piece.path.x)


def _plans(name: str, planner: Planner, digits: list[np.ndarray], kernels: dict, repeats: int) -> None:
    cpu: dict[str, list[float]] = {k: [] for k in kernels}
    wall: dict[str, list[float]] = {k: [] for k in kernels}
    digest = {k: hashlib.sha256() for k in kernels}
    for stroke in digits:
        for r in range(repeats):
            for k in list(kernels)[:: 1 if r % 2 == 0 else -1]:
                _accel.cjerk = kernels[k]
                t0, c0 = time.perf_counter(), time.process_time()
                traj = planner.plan([stroke]).trajectory
                wall[k].append(time.perf_counter() - t0)
                cpu[k].append(time.process_time() - c0)
                if r == 0:
                    digest[k].update(np.hstack(traj.sample(sample_times(traj.duration, 100.0))).tobytes())
    for k in kernels:
        print(
            f"  whole plan, {k}: CPU median {1e3 * statistics.median(cpu[k]):.1f} ms, wall median "
            f"{1e3 * statistics.median(wall[k]):.1f} ms; digest {digest[k].hexdigest()[:16]}"
        )
    a, b = kernels
    print(
        f"  whole plan {a} / {b}: CPU {statistics.median(cpu[a]) / statistics.median(cpu[b]):.3f}x, "
        f"wall {statistics.median(wall[a]) / statistics.median(wall[b]):.3f}x ({load_average()})"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robots", default="iiwa,panda,ur5e")
    ap.add_argument("--repeats", type=int, default=7, help="replays of the captured checks per path")
    ap.add_argument("--plan-repeats", type=int, default=3, help="plans of each digit per path (0: none)")
    args = ap.parse_args(argv)
    compiled = _accel.cjerk
    if compiled is None:
        raise SystemExit("bench/dense_check.py: needs planners._cjerk (built by pip install; HANDWRITE_NO_C unset)")
    kernels = {"NumPy (planners.dense_check.check_ratios)": None, "compiled (planners._cjerk)": compiled}
    rng = np.random.default_rng(0)
    digits = [digit_trajectory(d, rng) for d in range(10)]
    print(f"dense jerk checks of the digits 0-9, {args.repeats} replays per path, alternating ({load_average()})")
    for name in args.robots.split(","):
        planner = Planner(get_robot(name))
        planner.plan([digits[0]])  # warm-up
        _checks(name, _captured(planner, digits), kernels, args.repeats, len(digits))
        if args.plan_repeats > 0:
            _plans(name, planner, digits, kernels, args.plan_repeats)
    _accel.cjerk = compiled
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
