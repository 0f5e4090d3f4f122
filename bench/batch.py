"""Benchmark: ``handwrite batch`` on a local Ray, 20 generated digits (+ 1 corrupt file), --no-sim.

For ``--workers 1`` and ``--workers 2`` (each a fresh output folder, a fresh local Ray), prints:
  * the whole command's wall time and exit status, and the items' counts;
  * the items phase (from the workers being ready to the last result, batch.json ``run``) and its
    images per second; the speed-up of 2 workers over 1 (the issue's goal: at least 1.7x);
  * the overhead over the items' own stage times: workers x items phase / sum of the items'
    stage seconds (report.json ``timing_s`` without ``setup`` and ``total``) - 1 (goal: at most 10 %);
  * the rerun of the 2-worker batch (everything done is skipped, Ray is not started) and its time
    as a share of the first run's (goal: under 10 %).
Medians over ``--repeats`` runs; the machine's load average is printed first and last, since
the figures depend on what else runs.

Usage: ``python bench/batch.py [--images 20] [--repeats 1]``
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bench.timing import load_average  # noqa: E402


def make_inputs(folder: Path, n: int, seed: int = 11) -> None:
    """``n`` generated human-style digits as 160 x 160 dark-on-light PNGs and one corrupt PNG."""
    from handwriting.datasets import make_dataset

    folder.mkdir(parents=True)
    ds = make_dataset("human", per_digit=max(1, -(-n // 10)), seed=seed)
    for i, (x, lab) in enumerate(zip(ds.images[:n], ds.labels[:n])):
        img = cv2.resize((255 - np.clip(x, 0, 1) * 255).astype(np.uint8), (160, 160), interpolation=cv2.INTER_CUBIC)
        cv2.imwrite(str(folder / f"d{i:02d}_{lab}.png"), img)
    (folder / "corrupt.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"not a picture" * 8)


def run_batch(inputs: Path, out: Path, workers: int) -> dict:
    cmd = [
        sys.executable,
        "-m",
        "handwriting",
        "batch",
        "--no-sim",
        "--workers",
        str(workers),
        "--out",
        str(out),
        str(inputs),
    ]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    doc = json.loads((out / "batch.json").read_text()) if (out / "batch.json").is_file() else {}
    if "run" not in doc:
        sys.exit(f"the batch did not finish (exit {proc.returncode}): {proc.stderr.strip()[-2000:]}")
    run = doc["run"]
    stages = sum(e["stage_seconds"] or 0.0 for e in doc["items"] if e["status"] == "done" and e["seconds"] > 0)
    return {"wall": wall, "rc": proc.returncode, "run": run, "stages": stages, "out": proc.stdout.strip()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    print(load_average())
    rows: dict[int, list[dict]] = {1: [], 2: []}
    reruns = []
    with tempfile.TemporaryDirectory() as tmp:
        inputs = Path(tmp) / "in"
        make_inputs(inputs, args.images)
        for r in range(args.repeats):
            for w in (1, 2):
                out = Path(tmp) / f"out-{w}-{r}"
                res = run_batch(inputs, out, w)
                rows[w].append(res)
                print(f"workers {w}: {res['out']} (exit {res['rc']}; command {res['wall']:.1f} s)")
                if w == 2:
                    again = run_batch(inputs, out, w)
                    reruns.append(again["wall"] / res["wall"])
                    print(
                        f"  rerun: {again['out']} (exit {again['rc']}; command {again['wall']:.1f} s, "
                        f"{100 * again['wall'] / res['wall']:.1f} % of the first run)"
                    )
    med = statistics.median
    print(f"\n{'workers':>8}{'command s':>11}{'items s':>9}{'images/s':>10}{'stage s':>9}{'overhead':>10}")
    rate = {}
    for w, rs in rows.items():
        items = med(r["run"]["items_seconds"] for r in rs)
        n = rs[0]["run"]["dispatched"]
        stages = med(r["stages"] for r in rs)
        over = med(w * r["run"]["items_seconds"] / r["stages"] - 1 for r in rs)
        rate[w] = med(r["run"]["dispatched"] / r["run"]["items_seconds"] for r in rs)
        print(
            f"{w:>8}{med(r['wall'] for r in rs):>11.1f}{items:>9.1f}{rate[w]:>10.2f}{stages:>9.1f}{100 * over:>9.1f}%"
            f"   ({n} images on the workers)"
        )
    whole = med(rows[1][i]["wall"] / rows[2][i]["wall"] for i in range(args.repeats))
    print(
        f"speed-up of 2 workers over 1: {rate[2] / rate[1]:.2f}x images/s in the items phase (goal >= 1.7x); "
        f"{whole:.2f}x for the whole command (Ray start and pipeline setup included)"
    )
    print(f"rerun (all done items skipped): {100 * med(reruns):.1f} % of the first run's time (goal < 10 %)")
    print(load_average())


if __name__ == "__main__":
    main()
