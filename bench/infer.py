"""Benchmark: inference latency of the shipped model, and the speed of the evaluation's DTW.

Prints
  * the median latency of one image end to end: ``handwriting.preprocess(PNG file)`` then
    ``model.predict_trajectories`` (DMP roll-out included), and of each part alone, over
    ``--repeat`` runs after 5 warm-up runs, with 1 torch thread and with ``--threads``
    (goal: at most 10 ms per image on this CPU);
  * the throughput of batched prediction (images per second, batch 1000);
  * the time of the paper's DTW measure over 5 x 3,000 pairs of 301-point paths (the size of
    ``handwrite evaluate``; goal: well under a minute);
  * the time to load the model file.

Usage: ``python bench/infer.py [--model PATH] [--repeat 200] [--threads 2] [--dtw-pairs 15000]``
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch


def _median_ms(fn, repeat: int) -> float:
    for _ in range(5):
        fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, default=None)
    ap.add_argument("--repeat", type=int, default=200)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--dtw-pairs", type=int, default=15000)
    args = ap.parse_args()

    import handwriting
    from handwriting.datasets import make_dataset
    from handwriting.evaluate import paper_measure
    from handwriting.models import default_model_path

    t0 = time.perf_counter()
    model = handwriting.load_model(args.model)
    t_load = time.perf_counter() - t0
    styles = f", styles {'/'.join(model.styles)}, timed in the default style {model.default_style!r}" if model.styles else ""
    size = Path(args.model or default_model_path()).stat().st_size
    print(f"model: {args.model or 'shipped'} ({model.arch}, {model.n_parameters:,} parameters{styles}; file "
          f"{size / 2**20:.2f} MiB), loaded in {t_load * 1e3:.0f} ms")

    ds = make_dataset("s-mnist", per_digit=1, seed=5)
    img8 = (np.clip(ds.images[3], 0, 1) * 255).astype(np.uint8)
    with tempfile.TemporaryDirectory() as tmp:
        from PIL import Image

        inputs: list[tuple[str, object]] = [("28 x 28 uint8 array (MNIST-like)", img8[6:34, 6:34].copy())]
        for scale in (5, 12):
            png = Path(tmp) / f"digit{scale}.png"
            Image.fromarray(np.kron(255 - img8, np.ones((scale, scale), np.uint8))).save(png)  # dark on light
            inputs.append((f"{40 * scale} x {40 * scale} PNG file", png))
        for threads in sorted({1, args.threads}):
            torch.set_num_threads(threads)
            for name, src in inputs:
                x1 = handwriting.preprocess(src)[None]
                pre = _median_ms(lambda: handwriting.preprocess(src), args.repeat)
                pred = _median_ms(lambda: model.predict_trajectories(x1), args.repeat)
                both = _median_ms(lambda: model.predict_trajectories(handwriting.preprocess(src)[None]), args.repeat)
                print(f"{threads} thread(s), {name:<34}: image -> 301-point path {both:6.2f} ms median "
                      f"(preprocess {pre:.2f} ms, predict + roll-out {pred:.2f} ms)")
    torch.set_num_threads(args.threads)
    xb = np.repeat(np.asarray(ds.images, np.float32), 100, axis=0)
    t0 = time.perf_counter()
    model.predict_trajectories(xb)
    dt = time.perf_counter() - t0
    print(f"batched: {len(xb)} images in {dt * 1e3:.0f} ms ({len(xb) / dt:,.0f} images/s, {args.threads} threads)")

    rng = np.random.default_rng(0)
    a = np.cumsum(rng.normal(size=(args.dtw_pairs, 301, 2)), axis=1)
    b = a + rng.normal(scale=0.5, size=a.shape)
    t0 = time.perf_counter()
    paper_measure(a, b)
    dt = time.perf_counter() - t0
    print(f"DTW (paper's measure), {args.dtw_pairs} pairs of 301 x 301: {dt:.1f} s ({dt / args.dtw_pairs * 1e3:.2f} ms per pair)")


if __name__ == "__main__":
    main()
