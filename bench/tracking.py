"""Tracking of the whole command per robot x digit, real interface vs ideal controller (issue 12).

    python bench/tracking.py [--robots iiwa,panda,ur5e] [--digits 0-9] [--controllers real,ideal]
                             [--no-jerk-limit] [--json FILE]

Each digit is the end-to-end tests' page (``tests/handwriting/test_pipeline.py``: the
``number_page`` generator's human hand, one digit, seed ``7000 + digit``), run through
``handwriting.pipeline.run`` (network, refinement, plan, simulation, measures) exactly as
``handwrite --robot R [--controller C] IMAGE`` does, without the recording. Per run it prints
the report's tip rms / max, ink DTW, pen-down and pen-up contact, strokes, the largest torque
over its limit, the saturated fraction and the simulation's real-time rate (wall and CPU); per
robot and controller the medians and the worst values. ``--no-jerk-limit`` is passed on to the
command when it has that flag (helper A's jerk-limited retiming, issue 11).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from PIL import Image  # noqa: E402

from handwriting.pipeline import Pipeline, RunConfig, run  # noqa: E402
from tests.handwriting.test_pipeline import person_digit  # noqa: E402  (the end-to-end tests' page)


def _digits(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(x) for x in text.split(",")]


def _row(rep: dict) -> dict:
    tk, pen, sim = rep["tracking"], rep["pen"], rep["simulation"]
    cpu_rate = sim["simulated_s"] / sim["cpu_s"] if sim["cpu_s"] else float("inf")
    return {
        "tip_rms_mm": tk["tip_rms_mm"],
        "tip_max_mm": tk["tip_max_mm"],
        "ink_dtw_mm": tk["ink_dtw_mm"],
        "down": pen["down_contact_fraction"],
        "up": pen["up_contact_fraction"],
        "strokes": f"{pen['strokes_drawn']}/{pen['strokes_planned']}",
        "torque_ratio": tk["max_torque_ratio"],
        "saturated": tk["saturated_fraction"],
        "rt_wall": sim["real_time_rate"],
        "rt_cpu": cpu_rate,
        "duration_s": rep["trajectory"]["duration_s"],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default="iiwa,panda,ur5e")
    ap.add_argument("--digits", default="0-9")
    ap.add_argument("--controllers", default="real,ideal")
    ap.add_argument("--no-jerk-limit", action="store_true")
    ap.add_argument("--json", type=Path, default=None, help="also write every row to this JSON file")
    args = ap.parse_args(argv)
    extra = {"jerk_limit": False} if args.no_jerk_limit else {}
    if extra and "jerk_limit" not in RunConfig.__dataclass_fields__:
        print("this version of the command has no jerk limit to turn off", file=sys.stderr)
        return 2
    rows: dict = {}
    tmp = Path(tempfile.mkdtemp(prefix="bench-tracking-"))
    for robot in args.robots.split(","):
        pipe = Pipeline(robot)
        for controller in args.controllers.split(","):
            print(
                f"\n{robot} / {controller}\ndigit  dur_s  tip_rms  tip_max  ink_dtw  down     up       strokes  "
                f"tau_ratio  saturated  rt_wall  rt_cpu"
            )
            got = []
            for d in _digits(args.digits):
                f = tmp / f"digit{d}.png"
                Image.fromarray(person_digit(d)[0]).save(f)
                cfg = RunConfig(
                    f,
                    robot=robot,
                    out=tmp / f"out-{robot}-{controller}-{d}",
                    record=False,
                    controller=controller,
                    **extra,
                )
                if "force" in RunConfig.__dataclass_fields__:  # a digit: no refusal check needed
                    cfg = dataclasses.replace(cfg, force=True)
                rep = run(cfg, pipeline=pipe).report
                r = _row(rep)
                got.append(r)
                rows[f"{robot}/{controller}/{d}"] = r
                print(
                    f"{d:5d}  {r['duration_s']:5.2f}  {r['tip_rms_mm']:7.4f}  {r['tip_max_mm']:7.4f}  "
                    f"{r['ink_dtw_mm']:7.4f}  {r['down']:.5f}  {r['up']:.5f}  {r['strokes']:7s}  "
                    f"{r['torque_ratio']:9.3f}  {r['saturated']:9.4f}  {r['rt_wall']:6.2f}x  {r['rt_cpu']:5.2f}x",
                    flush=True,
                )
            med = statistics.median
            print(
                f"median tip rms {med(r['tip_rms_mm'] for r in got):.4f} mm, max {med(r['tip_max_mm'] for r in got):.4f}"
                f" mm, ink DTW {med(r['ink_dtw_mm'] for r in got):.4f} mm, real-time {med(r['rt_wall'] for r in got):.2f}x"
                f" wall / {med(r['rt_cpu'] for r in got):.2f}x CPU"
            )
            print(
                f"worst  tip rms {max(r['tip_rms_mm'] for r in got):.4f} mm, max {max(r['tip_max_mm'] for r in got):.4f}"
                f" mm, ink DTW {max(r['ink_dtw_mm'] for r in got):.4f} mm, down {min(r['down'] for r in got):.5f},"
                f" up {max(r['up'] for r in got):.5f}, torque ratio {max(r['torque_ratio'] for r in got):.3f}"
            )
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
