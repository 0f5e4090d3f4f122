"""The whole ``handwrite`` command: wall time with and without imports, and the stage times.

    python bench/e2e.py [--image examples/digit3.png] [--robot iiwa] [--runs 5] [--repeats 10]

1. Imports: the interpreter alone (``python -c pass``) and each module the command loads, in
   the order it loads them, in a fresh process (median of ``--runs``).
2. The whole command in a subprocess, as a user runs it (``handwrite --robot R IMAGE``, with
   recording), ``--runs`` times: median wall time including the interpreter and the imports,
   and ``timing_s.total`` from report.json (the run without the imports). The same with
   ``--no-record``, and for the example number (``examples/number2026.png``).
3. In-process stage times: one :class:`handwriting.pipeline.Pipeline` (setup timed once), then
   ``--repeats`` runs of the same image (median, min and max of each stage in report.json).
   Checked: inference (preprocess + predict) <= 10 ms and planning (ik + retime) <= 150 ms
   on the median; simulation at least 4 x faster than real time; the whole command with
   recording at most 15 s wall.

The load average is printed before and after: other jobs on the machine (training runs) slow
every figure here; CPU times are printed where they differ from wall times.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

STAGES = ("imports", "setup", "preprocess", "predict", "ik", "retime", "simulate", "record", "measure", "write",
          "total")
IMPORTS = ("handwriting.cli", "handwriting.pipeline", "handwriting.images", "robots.registry", "handwriting.models",
           "planners.planner", "robots.simulate", "robots.replay")


def load() -> str:
    a, b, c = os.getloadavg()
    return f"load average {a:.2f} {b:.2f} {c:.2f} on {os.cpu_count()} CPUs"


def handwrite_cmd() -> list[str]:
    exe = Path(sys.executable).with_name("handwrite")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "handwriting.cli"]


def env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(REPO), OMP_NUM_THREADS="1")


def import_times(runs: int) -> None:
    code = (
        "import time, importlib, json\n"
        "out = {}\n"
        f"for m in {IMPORTS!r}:\n"
        "    t = time.perf_counter(); importlib.import_module(m); out[m] = time.perf_counter() - t\n"
        "print(json.dumps(out))\n"
    )
    bare, mods = [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], check=True, env=env())
        bare.append(time.perf_counter() - t0)
        p = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, env=env(),
                           cwd=REPO)
        mods.append(json.loads(p.stdout))
    print(f"interpreter start (python -c pass): median {statistics.median(bare) * 1e3:.0f} ms")
    total = 0.0
    for m in IMPORTS:
        v = statistics.median(d[m] for d in mods)
        total += v
        print(f"  import {m:22s} {v * 1e3:7.0f} ms (what is not loaded yet)")
    print(f"  all imports            {total * 1e3:7.0f} ms (median per module, summed)")


def whole_command(image: Path, robot: str, runs: int, extra: list[str], tmp: Path) -> tuple[float, float]:
    walls, totals = [], []
    for i in range(runs):
        out = tmp / f"cmd{i}"
        t0 = time.perf_counter()
        p = subprocess.run(handwrite_cmd() + ["--robot", robot, str(image), "--out", str(out)] + extra,
                           capture_output=True, text=True, env=env())
        walls.append(time.perf_counter() - t0)
        if p.returncode != 0:
            raise SystemExit(f"handwrite failed ({p.returncode}): {p.stderr.strip().splitlines()[-1]}")
        totals.append(json.loads((out / "report.json").read_text())["timing_s"]["total"])
        shutil.rmtree(out)
    w, t = statistics.median(walls), statistics.median(totals)
    print(f"  {' '.join(['handwrite', '--robot', robot, image.name] + extra):48s} wall median {w:5.2f} s "
          f"(min {min(walls):.2f}, max {max(walls):.2f}); report total {t:5.2f} s; "
          f"interpreter + imports + exit {w - t:4.2f} s")
    return w, t


def in_process(image: Path, robot: str, repeats: int, tmp: Path) -> dict[str, float]:
    import numpy as np

    from handwriting.pipeline import Pipeline, RunConfig, run

    t0 = time.perf_counter()
    c0 = time.process_time()
    pipe = Pipeline(robot)
    print(f"  setup (model, planner, simulator, warm-ups): {time.perf_counter() - t0:.2f} s wall, "
          f"{time.process_time() - c0:.2f} s CPU")
    rows, rtr, rtr_cpu = [], [], []
    for i in range(repeats):
        rep = run(RunConfig(image, robot=robot, out=tmp / f"run{i}"), pipeline=pipe).report
        rows.append(rep["timing_s"])
        sim = rep["simulation"]
        rtr.append(sim["real_time_rate"])
        rtr_cpu.append(sim["simulated_s"] / sim["cpu_s"])
    med = {}
    print(f"  stage times over {repeats} runs of {image.name} (ms): median / min / max")
    for k in STAGES:
        vals = [r.get(k, 0.0) for r in rows]
        med[k] = statistics.median(vals)
        print(f"    {k:10s} {med[k] * 1e3:8.1f} / {min(vals) * 1e3:8.1f} / {max(vals) * 1e3:8.1f}")
    med["real_time_rate"] = statistics.median(rtr)
    print(f"  simulation: {med['real_time_rate']:.1f} x real time on the wall clock, "
          f"{statistics.median(rtr_cpu):.1f} x on the CPU time of the physics (medians; motion "
          f"{rep['trajectory']['duration_s']:.2f} s)")
    # inference alone, many times: wall and CPU time (CPU time is what other jobs do not inflate)
    walls, cpus = [], []
    for _ in range(5 * repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        digits = pipe.preprocess(image)
        pipe.predict(np.stack([d.image for d in digits]))
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    med["inference_cpu"] = statistics.median(cpus)
    print(f"  inference (preprocess + predict) alone, {5 * repeats} times: median {statistics.median(walls) * 1e3:.1f} ms "
          f"wall, {med['inference_cpu'] * 1e3:.1f} ms CPU (min {min(walls) * 1e3:.1f} ms wall)")
    return med


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--image", type=Path, default=REPO / "examples" / "digit3.png")
    ap.add_argument("--number", type=Path, default=REPO / "examples" / "number2026.png")
    ap.add_argument("--robot", default="iiwa")
    ap.add_argument("--runs", type=int, default=5, help="subprocess runs per case")
    ap.add_argument("--repeats", type=int, default=10, help="in-process runs")
    args = ap.parse_args(argv)
    print(load())
    with tempfile.TemporaryDirectory(prefix="bench-e2e-") as d:
        tmp = Path(d)
        print("imports (fresh process each time):")
        import_times(args.runs)
        print("whole command in a subprocess (interpreter start, imports, setup, run, files):")
        wall, _ = whole_command(args.image, args.robot, args.runs, [], tmp)
        whole_command(args.image, args.robot, args.runs, ["--no-record"], tmp)
        whole_command(args.number, args.robot, args.runs, [], tmp)
        print("in-process:")
        med = in_process(args.image, args.robot, args.repeats, tmp)
    inference = med["preprocess"] + med["predict"]
    planning = med["ik"] + med["retime"]
    checks = [
        (f"inference (preprocess + predict) {inference * 1e3:.1f} ms <= 10 ms (report.json medians; "
         f"{med['inference_cpu'] * 1e3:.1f} ms CPU alone)", inference <= 0.010),
        (f"planning (ik + retime) {planning * 1e3:.1f} ms <= 150 ms", planning <= 0.150),
        (f"simulation {med['real_time_rate']:.1f} x real time >= 4", med["real_time_rate"] >= 4.0),
        (f"whole command with recording {wall:.2f} s <= 15 s", wall <= 15.0),
    ]
    for text, ok in checks:
        print(f"{'PASS' if ok else 'FAIL'}: {text}")
    print(load())
    return 0 if all(ok for _, ok in checks) else 1


if __name__ == "__main__":
    sys.exit(main())
