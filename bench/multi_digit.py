"""Writing whole numbers: how planning grows with the number of digits.

    python bench/multi_digit.py [--robot iiwa] [--digits 1,4,8] [--repeats 5] [--height-mm 20] [--simulate]

For each count n, an image of n generated digits (``examples/make_examples.py``,
``number_page``: 120 px digits, gaps of 0.3 digit heights) goes through one reused
:class:`handwriting.pipeline.Pipeline` ``--repeats`` times; printed are the medians of
preprocess (finding and preparing the digits), predict, ik and retime from report.json, the
planning time per digit, and its ratio to the single digit's. The digits are written
``--height-mm`` tall (20 mm: 8 digits fit the writing area without scaling down, so every
count writes digits of the same size and the same path length per digit: linear growth means a
constant time per digit). With ``--simulate`` the simulation time and its real-time rate too.

Issue 13's goal, printed with PASS/FAIL for every count n > 1 (the counts must include 1): the
extra planning (ik + retime) per extra digit, ``(planning(n) - planning(1)) / (n - 1)``, at
most 20 ms.

(Not ``bench/numbers.py``: a script's folder comes first on Python's import path, and a
``numbers.py`` there would stand in for the standard library's ``numbers`` module in every
bench script.)
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from PIL import Image  # noqa: E402

from bench.timing import load_average  # noqa: E402
from examples.make_examples import number_page  # noqa: E402
from handwriting.pipeline import Pipeline, RunConfig, run  # noqa: E402

DIGITS = (2, 0, 2, 6, 1, 9, 8, 4, 5, 3, 7, 0)
EXTRA_GOAL_MS = 20.0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", default="iiwa")
    ap.add_argument("--digits", default="1,4,8", help="comma-separated digit counts (at most 12)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--height-mm", type=float, default=20.0)
    ap.add_argument("--simulate", action="store_true")
    args = ap.parse_args(argv)
    counts = [int(c) for c in args.digits.split(",")]
    print(
        f"{load_average()}; robot {args.robot}, digits {args.height_mm:g} mm tall, {args.repeats} runs each (medians)"
    )
    t0 = time.perf_counter()
    pipe = Pipeline(args.robot, simulate=args.simulate)
    print(f"setup {time.perf_counter() - t0:.2f} s")
    base = None
    planning: dict[int, float] = {}
    print(
        f"{'digits':>6s} {'preprocess':>10s} {'predict':>8s} {'ik':>8s} {'retime':>8s} {'planning':>9s} "
        f"{'per digit':>9s} {'ratio':>6s} {'waypoints':>9s} {'motion':>7s}"
        + (f" {'simulate':>8s} {'x real':>6s}" if args.simulate else "")
        + "  (ms, s of motion)"
    )
    with tempfile.TemporaryDirectory(prefix="bench-numbers-") as d:
        tmp = Path(d)
        for n in counts:
            img, _ = number_page(list(DIGITS[:n]), 2026, height_px=120, gaps=[0.3] * (n - 1))
            f = tmp / f"n{n}.png"
            Image.fromarray(img).save(f)
            reps = []
            for i in range(args.repeats):
                cfg = RunConfig(
                    f,
                    robot=args.robot,
                    out=tmp / f"o{n}-{i}",
                    simulate=args.simulate,
                    record=False,
                    height_mm=args.height_mm,
                )
                reps.append(run(cfg, pipeline=pipe).report)
            if len(reps[0]["digits"]) != n or reps[0]["scaled_down"]:
                raise SystemExit(f"{n} digits: found {len(reps[0]['digits'])}, scaled down {reps[0]['scaled_down']}")
            med = {
                k: statistics.median(r["timing_s"][k] for r in reps)
                for k in ("preprocess", "predict", "ik", "retime", "simulate")
            }
            plan = statistics.median(r["timing_s"]["ik"] + r["timing_s"]["retime"] for r in reps)
            planning[n] = plan
            per = plan / n
            base = per if base is None else base
            line = (
                f"{n:6d} {med['preprocess'] * 1e3:10.1f} {med['predict'] * 1e3:8.1f} {med['ik'] * 1e3:8.1f} "
                f"{med['retime'] * 1e3:8.1f} {plan * 1e3:9.1f} {per * 1e3:9.1f} {per / base:6.2f} "
                f"{reps[0]['planning']['waypoints']:9d} {reps[0]['trajectory']['duration_s']:7.2f}"
            )
            if args.simulate:
                rtr = statistics.median(r["simulation"]["real_time_rate"] for r in reps)
                line += f" {med['simulate'] * 1e3:8.0f} {rtr:6.1f}"
            print(line)
    extra_counts = [n for n in counts if n > 1]
    if extra_counts and 1 not in planning:
        print("GOAL extra planning per digit: needs the count 1 in --digits")
        extra_counts = []
    for n in extra_counts:
        extra = 1000 * (planning[n] - planning[1]) / (n - 1)
        verdict = "PASS" if extra <= EXTRA_GOAL_MS else "FAIL"
        print(
            f"GOAL {args.robot} {n} digits: extra planning (ik+retime) per extra digit {extra:.1f} ms; "
            f"goal <= {EXTRA_GOAL_MS:g} ms: {verdict}"
        )
    print(load_average())
    return 0


if __name__ == "__main__":
    sys.exit(main())
