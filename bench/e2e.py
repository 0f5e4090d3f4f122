"""The whole ``handwrite`` command as a user runs it, its stages, and the speed goals (issue 13).

    python bench/e2e.py [--image examples/digit3.png] [--robot iiwa] [--runs 5] [--repeats 10] [--baseline REV] [--commands-only]

1. Imports, each in a fresh interpreter (median of ``--runs``): the interpreter alone, the
   modules a run loads (in load order, each counting what is not loaded yet), and the old way
   beside the new one where there is one: ``import torch`` (the old run path's network) and
   toppra imported plainly (which pulls matplotlib.pyplot in) against ``planners._toppra``; what
   a ``--no-sim`` run no longer imports (``LEFT_OUT_IMPORTS``), each after the run's own imports,
   and the ROS 2 bag's type store the old way (ROS 2 Humble's) and the new way.
2. The whole command in a subprocess, the console script as installed (``handwrite --robot R
   IMAGE --out DIR``), ``--runs`` times, and the same with ``--no-sim``: median wall time
   (interpreter, imports, setup, run, files, exit) and the stage times of report.json; with
   ``--baseline REV`` also the tree at git revision REV against this one, alternately, both
   commands (with ``--commands-only`` nothing but these commands: no 1., 3. or 4.).
3. In one process: :class:`handwriting.pipeline.Pipeline` set up once, then ``--repeats`` runs
   of the same image; median of each stage, and the wall time of a run against the sum of its
   stages (the second and later runs must pay no setup).
4. Image to network path (preprocess, network, roll-out; one thread) for a 28 x 28 array and a
   480 px PNG, the NumPy network (:mod:`handwriting.inference`) beside the torch one, and the
   ratio.

Goals (quiet 2-core machine): whole command <= 2.5 s, with --no-sim <= 1.5 s; image to path
<= 1.0 ms (28 x 28) and <= 3 ms (480 px PNG); planning (ik + retime) <= 40 ms; simulation >= 8 x
real time; record <= 100 ms; measure <= 50 ms; a later run <= 1.5 x the sum of its stages.
Each is printed PASS or FAIL with the load average before and after: other work on the machine
slows every figure (medians resist it, minimums show the unloaded cost; the command's CPU time,
user + sys, is what it costs alone, as it runs on one thread but for short bursts).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.timing import baseline_tree, load_average, times_ms  # noqa: E402
from handwriting.stages import TIMED_STAGES  # noqa: E402

STAGES = (*TIMED_STAGES, "write")  # report.json's timing_s keys but "total"
RUN_IMPORTS = (
    "numpy",
    "handwriting.cli",
    "handwriting.pipeline",
    "handwriting.segment",
    "handwriting.inference",
    "robots.registry",
    "planners.planner",
    "robots.simulate",
    "robots.replay",
)
OLD_NEW_IMPORTS = (
    ("network: torch (old)", "import torch"),
    ("network: handwriting.inference (new)", "import handwriting.inference"),
    ("toppra plainly, with matplotlib (old)", "import toppra, toppra.algorithm, toppra.constraint"),
    ("toppra via planners._toppra (new)", "from planners._toppra import toppra"),
)
# What a --no-sim run imported before issue 13's whole-command stop and no longer does: each
# timed in a fresh interpreter after the modules the run does import (its marginal cost).
LEFT_OUT_IMPORTS = (
    ("scipy.ndimage (segment's find_objects)", "import scipy.ndimage"),
    ("robots.simulate (replay's helpers)", "import robots.simulate"),
    ("Drake's IK (the SNOPT fallback)", "import pydrake.multibody.inverse_kinematics"),
    ("toppra (the 'toppra' solver only)", "from planners._toppra import toppra"),
    ("xml.sax.saxutils (path.svg's quoteattr)", "import xml.sax.saxutils"),
)
ON_THE_RUN_PATH = "import " + ", ".join(
    ("handwriting.cli", "handwriting.pipeline", "handwriting.segment", "handwriting.inference", "planners.planner")
    + ("planners.export", "robots.replay", "rosbags.rosbag2", "rosbags.typesys")
)


def env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(REPO), OMP_NUM_THREADS="1")


def handwrite_cmd() -> list[str]:
    exe = Path(sys.executable).with_name("handwrite")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "handwriting.cli"]


def _fresh(code: str, setup: str = "") -> float:
    """Wall time of ``code`` in a fresh interpreter after ``setup`` (untimed), less the
    interpreter's own start (s)."""
    t = setup + "\nimport time; t0 = time.perf_counter()\n" + code + "\nprint(time.perf_counter() - t0)"
    p = subprocess.run([sys.executable, "-c", t], check=True, capture_output=True, text=True, env=env(), cwd=REPO)
    return float(p.stdout.strip().splitlines()[-1])


def import_times(runs: int) -> None:
    bare = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], check=True, env=env())
        bare.append(time.perf_counter() - t0)
    print(f"  interpreter start (python -c pass): median {statistics.median(bare) * 1e3:.0f} ms")
    code = (
        "import time, importlib, json\nout = {}\n"
        f"for m in {RUN_IMPORTS!r}:\n"
        "    t = time.perf_counter(); importlib.import_module(m); out[m] = time.perf_counter() - t\n"
        "import sys\nout['heavy'] = sorted(m for m in ('torch', 'matplotlib', 'pydrake.all') if m in sys.modules)\n"
        "print(json.dumps(out))\n"
    )
    rows = []
    for _ in range(runs):
        p = subprocess.run(
            [sys.executable, "-c", code], check=True, capture_output=True, text=True, env=env(), cwd=REPO
        )
        rows.append(json.loads(p.stdout))
    total = 0.0
    for m in RUN_IMPORTS:
        v = statistics.median(r[m] for r in rows)
        total += v
        print(f"  import {m:24s} {v * 1e3:7.0f} ms (what is not loaded yet)")
    print(
        f"  the run's imports        {total * 1e3:7.0f} ms; loaded of torch / matplotlib / pydrake.all: "
        f"{rows[-1]['heavy'] or 'none'}"
    )
    print("  old way and new way, each alone in a fresh interpreter (median):")
    med = {}
    for name, stmt in OLD_NEW_IMPORTS:
        med[name] = statistics.median(_fresh(stmt) for _ in range(runs))
        print(f"    {name:40s} {med[name] * 1e3:7.0f} ms")
    names = [n for n, _ in OLD_NEW_IMPORTS]
    print(
        f"    ratio torch / NumPy network import: {med[names[0]] / med[names[1]]:.0f}x; "
        f"plain toppra / planners._toppra: {med[names[2]] / med[names[3]]:.2f}x"
    )


def left_out_imports(runs: int) -> None:
    """LEFT_OUT_IMPORTS, and the bag's type store the old way (the whole ROS 2 Humble store)
    and the new way (the empty store plus the bag's types), each in a fresh interpreter."""
    print("  no longer on a --no-sim run's path, each after the run's own imports (median, fresh interpreters):")
    for name, stmt in LEFT_OUT_IMPORTS:
        v = statistics.median(_fresh(stmt, setup=ON_THE_RUN_PATH) for _ in range(runs))
        print(f"    {name:40s} {v * 1e3:7.1f} ms")
    every = "\n".join(stmt for _, stmt in LEFT_OUT_IMPORTS)
    v = statistics.median(_fresh(every, setup=ON_THE_RUN_PATH) for _ in range(runs))
    print(f"    {'all of them, one after the other':40s} {v * 1e3:7.1f} ms (what they share counted once)")
    store = "from planners.export import _typestore"
    old = statistics.median(_fresh("_typestore(humble=True)", setup=f"{ON_THE_RUN_PATH}; {store}") for _ in range(runs))
    new = statistics.median(_fresh("_typestore()", setup=f"{ON_THE_RUN_PATH}; {store}") for _ in range(runs))
    print(
        f"    the bag's type store: ROS 2 Humble's (old) {old * 1e3:.1f} ms, the bag's types (new) {new * 1e3:.1f} ms"
    )


def whole_command(image: Path, robot: str, runs: int, extra: list[str], tmp: Path) -> tuple[float, dict[str, float]]:
    walls, cpus, reps = [], [], []
    for i in range(runs):
        out = tmp / f"cmd{i}"
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        p = subprocess.run(
            handwrite_cmd() + ["--robot", robot, str(image), "--out", str(out)] + extra,
            capture_output=True,
            text=True,
            env=env(),
            cwd=tmp,
        )
        walls.append(time.perf_counter() - t0)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
        if p.returncode != 0:
            raise SystemExit(f"handwrite failed ({p.returncode}): {(p.stderr.strip().splitlines() or ['?'])[-1]}")
        reps.append(json.loads((out / "report.json").read_text())["timing_s"])
        shutil.rmtree(out)
    w = statistics.median(walls)
    med = {k: statistics.median(r.get(k, 0.0) for r in reps) for k in STAGES + ("total",)}
    label = " ".join(["handwrite", "--robot", robot, image.name] + extra)
    print(
        f"  {label:46s} wall median {w:5.2f} s (min {min(walls):.2f}, max {max(walls):.2f}); "
        f"CPU (user + sys) median {statistics.median(cpus):.2f} s; report total {med['total']:.2f} s; "
        f"interpreter + imports + exit {w - med['total']:.2f} s"
    )
    print("    stages (median ms): " + ", ".join(f"{k} {med[k] * 1e3:.0f}" for k in STAGES if med[k] > 0))
    return w, med


def against_baseline(rev: str, old: Path, image: Path, robot: str, runs: int, tmp: Path, extra: list[str]) -> None:
    """The whole command (with the options ``extra``) of the tree ``old`` (git revision ``rev``,
    :func:`bench.timing.baseline_tree`) and of this tree, alternately, ``runs`` times each:
    median wall and CPU time and the ratio."""
    trees = {f"baseline {rev}": old, "this tree": REPO}
    res: dict[str, list[tuple[float, float]]] = {k: [] for k in trees}
    for i in range(runs):
        for name, root in trees.items():
            out = tmp / f"base{i}{len(res[name])}{name[:4]}{len(extra)}"
            argv = ["handwrite", "--robot", robot, str(image), "--out", str(out), *extra]
            code = (
                f"import sys; sys.argv = {argv!r}; "
                "import handwriting.cli as c; f = getattr(c, 'console_main', None); sys.exit(f() if f else c.main())"
            )
            r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
            p = subprocess.run(
                [sys.executable, "-c", code],
                capture_output=True,
                text=True,
                cwd=root,
                env=dict(env(), PYTHONPATH=str(root)),
            )
            w, r1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN)
            if p.returncode != 0:
                raise SystemExit(f"{name}: handwrite failed ({p.returncode}): {p.stderr.strip()[-300:]}")
            res[name].append((w, r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime))
    med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v)) for k, v in res.items()}
    print(f"  handwrite --robot {robot} {image.name} {' '.join(extra)}")
    for k, (w, c) in med.items():
        print(f"  {k:24s} wall median {w:5.2f} s, CPU median {c:5.2f} s")
    (wo, co), (wn, cn) = med[f"baseline {rev}"], med["this tree"]
    print(
        f"  ratio baseline / this tree: wall {wo / wn:.2f}x, CPU {co / cn:.2f}x (the baseline lacks what other "
        f"work added since, e.g. jerk-limited retiming, exports, real controllers)"
    )


def in_process(image: Path, robot: str, repeats: int, tmp: Path) -> dict[str, float]:
    from handwriting.pipeline import Pipeline, RunConfig, run

    t0, c0 = time.perf_counter(), time.process_time()
    pipe = Pipeline(robot)
    print(
        f"  setup (model, planner, simulator, warm-ups): {time.perf_counter() - t0:.2f} s wall, "
        f"{time.process_time() - c0:.2f} s CPU"
    )
    rows, walls, rtr = [], [], []
    for i in range(repeats):
        t0 = time.perf_counter()
        rep = run(RunConfig(image, robot=robot, out=tmp / f"run{i}"), pipeline=pipe).report
        walls.append(time.perf_counter() - t0)
        rows.append(rep["timing_s"])
        rtr.append(rep["simulation"]["real_time_rate"])
    med = {}
    print(f"  {repeats} runs of {image.name} with the same Pipeline (ms): median / min / max")
    for k in STAGES:
        vals = [r.get(k, 0.0) for r in rows]
        med[k] = statistics.median(vals)
        print(f"    {k:10s} {med[k] * 1e3:8.1f} / {min(vals) * 1e3:8.1f} / {max(vals) * 1e3:8.1f}")
    sums = [sum(r.get(k, 0.0) for k in STAGES) for r in rows]
    over = [w / s for w, s in zip(walls[1:], sums[1:])]
    med["overhead"] = statistics.median(over)
    med["real_time_rate"] = statistics.median(rtr)
    print(
        f"  a run's wall time / the sum of its stages (runs 2..{repeats}): median {med['overhead']:.2f}x "
        f"(wall median {statistics.median(walls[1:]) * 1e3:.0f} ms)"
    )
    print(f"  simulation: {med['real_time_rate']:.1f} x real time (median)")
    return med


def _median_ms(fn, repeat: int) -> tuple[float, float]:
    ts = times_ms(fn, repeat)
    return statistics.median(ts), min(ts)


def image_to_path(repeat: int, tmp: Path) -> dict[str, float]:
    """Preprocess + network + roll-out, NumPy network and torch network, one thread."""
    import cv2
    import torch

    import handwriting
    from bench.preprocess import goal_inputs
    from handwriting.models import load_model as load_torch_model
    from handwriting.pipeline import _single_threaded

    _single_threaded()
    torch.set_num_threads(1)
    cv2.setNumThreads(1)  # preprocessing on one thread too, as the goal says (OpenCV's default: every core)
    fast, slow = handwriting.load_model(), load_torch_model()
    out = {}
    for name, src in zip(("28 x 28 array", "480 px PNG"), goal_inputs(tmp).values()):
        x = handwriting.preprocess(src)[None]
        pre = _median_ms(lambda src=src: handwriting.preprocess(src), repeat)
        new = _median_ms(lambda x=x: fast.predict_trajectories(x), repeat)
        old = _median_ms(lambda x=x: slow.predict_trajectories(x), repeat)
        both = _median_ms(lambda src=src: fast.predict_trajectories(handwriting.preprocess(src)[None]), repeat)
        both_old = _median_ms(lambda src=src: slow.predict_trajectories(handwriting.preprocess(src)[None]), repeat)
        out[name] = both[0]
        print(
            f"  {name:14s}: image -> path {both[0]:.2f} ms median (min {both[1]:.2f}); with torch {both_old[0]:.2f} ms; "
            f"preprocess {pre[0]:.2f} ms, network + roll-out NumPy {new[0]:.3f} ms (min {new[1]:.3f}) vs torch "
            f"{old[0]:.3f} ms: {old[0] / new[0]:.1f}x"
        )
    return out


def stage_checks(med: dict[str, float], i2p: dict[str, float]) -> list[tuple[str, bool]]:
    """The goals of the stages (in-process medians ``med``, image-to-path medians ``i2p``)."""
    planning = med["ik"] + med["retime"]
    return [
        (f"image to path, 28 x 28 array {i2p['28 x 28 array']:.2f} ms <= 1.0 ms", i2p["28 x 28 array"] <= 1.0),
        (f"image to path, 480 px PNG {i2p['480 px PNG']:.2f} ms <= 3.0 ms", i2p["480 px PNG"] <= 3.0),
        (f"planning (ik + retime) {planning * 1e3:.0f} ms <= 40 ms", planning <= 0.040),
        (f"simulation {med['real_time_rate']:.1f} x real time >= 8", med["real_time_rate"] >= 8.0),
        (f"record {med['record'] * 1e3:.0f} ms <= 100 ms", med["record"] <= 0.100),
        (f"measure {med['measure'] * 1e3:.0f} ms <= 50 ms", med["measure"] <= 0.050),
        (f"a later run {med['overhead']:.2f} x the sum of its stages <= 1.5", med["overhead"] <= 1.5),
    ]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--image", type=Path, default=REPO / "examples" / "digit3.png")
    ap.add_argument("--robot", default="iiwa")
    ap.add_argument("--runs", type=int, default=5, help="subprocess runs per case")
    ap.add_argument("--repeats", type=int, default=10, help="in-process runs")
    ap.add_argument("--repeat", type=int, default=200, help="image-to-path timings per case")
    ap.add_argument(
        "--baseline",
        default=None,
        metavar="REV",
        help="also time the whole command of git revision REV (or a folder with that tree) against "
        "this tree, with and without --no-sim (e.g. 1de2c6c, before issue 13's changes)",
    )
    ap.add_argument(
        "--commands-only",
        action="store_true",
        help="only the whole commands (and --baseline): no import table, in-process runs or image-to-path timings",
    )
    args = ap.parse_args(argv)
    image = args.image.resolve()
    print(load_average())
    with tempfile.TemporaryDirectory(prefix="bench-e2e-") as d:
        tmp = Path(d)
        if not args.commands_only:
            print("imports (fresh interpreter each time):")
            import_times(args.runs)
            left_out_imports(args.runs)
        print("whole command in a subprocess (interpreter start, imports, setup, run, files):")
        wall, cmd = whole_command(image, args.robot, args.runs, [], tmp)
        wall_nosim, _ = whole_command(image, args.robot, args.runs, ["--no-sim"], tmp)
        if args.baseline:
            print(f"the whole command, {args.baseline} against this tree (alternating):")
            old = baseline_tree(args.baseline, tmp / "baseline")
            for extra in ([], ["--no-sim"]):
                against_baseline(args.baseline, old, image, args.robot, args.runs, tmp, extra)
        checks = [
            (f"whole command {wall:.2f} s <= 2.5 s", wall <= 2.5),
            (f"whole command --no-sim {wall_nosim:.2f} s <= 1.5 s", wall_nosim <= 1.5),
        ]
        if not args.commands_only:
            print("in one process:")
            med = in_process(image, args.robot, args.repeats, tmp)
            print("image to network path (one thread):")
            checks += stage_checks(med, image_to_path(args.repeat, tmp))
    print("goals (medians):")
    for text, ok in checks:
        print(f"  {'PASS' if ok else 'FAIL'}: {text}")
    print(load_average())
    return 0 if all(ok for _, ok in checks) else 1


if __name__ == "__main__":
    sys.exit(main())
