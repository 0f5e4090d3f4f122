"""Benchmark: inference latency of the shipped model, and the speed of the evaluation's DTW.

Prints
  * the median latency of one image end to end: ``handwriting.preprocess(PNG file)`` then
    ``model.predict_trajectories`` (DMP roll-out included), and of each part alone, over
    ``--repeat`` runs after 5 warm-up runs, for the NumPy network the run path uses
    (``handwriting.load_model()``, :mod:`handwriting.inference`, one BLAS thread) and the torch
    network it replaced (:func:`handwriting.models.load_model`) with 1 torch thread and with
    ``--threads``, and the ratio (goal: image to path at most 1 ms for a 28 x 28 array, 3 ms
    for a 480 px PNG);
  * the throughput of batched prediction (images per second, batch 1000);
  * the time of the paper's DTW measure over 5 x 3,000 pairs of 301-point paths (the size of
    ``handwrite evaluate``; goal: well under a minute);
  * the time to load the model (NumPy weights, and the torch file).

Usage: ``python bench/infer.py [--model PATH] [--repeat 200] [--threads 2] [--dtw-pairs 15000]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.timing import times_ms  # noqa: E402


def _median_ms(fn, repeat: int) -> float:
    return statistics.median(times_ms(fn, repeat))


def _load(model_path: Path | None) -> tuple[object, object]:
    """The NumPy model and the torch model, each load timed; prints what the model is."""
    import handwriting
    from handwriting.models import default_model_path, load_model as load_torch_model

    t0 = time.perf_counter()
    fast = handwriting.load_model(model_path)
    t_fast = time.perf_counter() - t0
    t0 = time.perf_counter()
    model = load_torch_model(model_path)
    t_load = time.perf_counter() - t0
    styles = (
        f", styles {'/'.join(model.styles)}, timed in the default style {model.default_style!r}" if model.styles else ""
    )
    size = Path(model_path or default_model_path()).stat().st_size
    print(
        f"model: {model_path or 'shipped'} ({model.arch}, {model.n_parameters:,} parameters{styles}; file "
        f"{size / 2**20:.2f} MiB), loaded in {t_load * 1e3:.0f} ms (torch), {t_fast * 1e3:.0f} ms (NumPy weights)"
    )
    return fast, model


def _latency(fast, model, img8: np.ndarray, repeat: int, threads: int) -> None:
    """One image end to end and each part alone: a 28 x 28 array and two PNG files."""
    from PIL import Image

    import handwriting

    with tempfile.TemporaryDirectory() as tmp:
        inputs: list[tuple[str, object]] = [("28 x 28 uint8 array (MNIST-like)", img8[6:34, 6:34].copy())]
        for scale in (5, 12):
            png = Path(tmp) / f"digit{scale}.png"
            Image.fromarray(np.kron(255 - img8, np.ones((scale, scale), np.uint8))).save(png)  # dark on light
            inputs.append((f"{40 * scale} x {40 * scale} PNG file", png))
        for name, src in inputs:
            x1 = handwriting.preprocess(src)[None]
            pre = _median_ms(lambda src=src: handwriting.preprocess(src), repeat)
            pred = _median_ms(lambda x1=x1: fast.predict_trajectories(x1), repeat)
            both = _median_ms(lambda src=src: fast.predict_trajectories(handwriting.preprocess(src)[None]), repeat)
            print(
                f"NumPy, 1 thread, {name:<34}: image -> 301-point path {both:6.2f} ms median "
                f"(preprocess {pre:.2f} ms, predict + roll-out {pred:.3f} ms)"
            )
            for n in sorted({1, threads}):
                torch.set_num_threads(n)
                old = _median_ms(lambda x1=x1: model.predict_trajectories(x1), repeat)
                print(f"  torch, {n} thread(s): predict + roll-out {old:.3f} ms ({old / pred:.1f}x the NumPy time)")


def _batched(fast, model, images: np.ndarray, threads: int) -> None:
    """Throughput of one batch of 100 copies of ``images`` through each network."""
    torch.set_num_threads(threads)
    xb = np.repeat(np.asarray(images, np.float32), 100, axis=0)
    for label, m in (("torch", model), ("NumPy (1 BLAS thread)", fast)):
        t0 = time.perf_counter()
        m.predict_trajectories(xb)
        dt = time.perf_counter() - t0
        print(
            f"batched, {label}: {len(xb)} images in {dt * 1e3:.0f} ms ({len(xb) / dt:,.0f} images/s"
            + (f", {threads} threads)" if m is model else ")")
        )


def _dtw(pairs: int) -> None:
    """The paper's DTW measure over ``pairs`` random pairs of 301-point paths."""
    from handwriting.evaluate import paper_measure

    rng = np.random.default_rng(0)
    a = np.cumsum(rng.normal(size=(pairs, 301, 2)), axis=1)
    b = a + rng.normal(scale=0.5, size=a.shape)
    t0 = time.perf_counter()
    paper_measure(a, b)
    dt = time.perf_counter() - t0
    print(f"DTW (paper's measure), {pairs} pairs of 301 x 301: {dt:.1f} s ({dt / pairs * 1e3:.2f} ms per pair)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, default=None)
    ap.add_argument("--repeat", type=int, default=200)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--dtw-pairs", type=int, default=15000)
    args = ap.parse_args()

    from handwriting.datasets import make_dataset
    from handwriting.pipeline import _single_threaded

    _single_threaded()
    cv2.setNumThreads(1)  # the image-to-path goal is one thread (OpenCV's default: every core)
    fast, model = _load(args.model)
    ds = make_dataset("s-mnist", per_digit=1, seed=5)
    img8 = (np.clip(ds.images[3], 0, 1) * 255).astype(np.uint8)
    _latency(fast, model, img8, args.repeat, args.threads)
    _batched(fast, model, ds.images, args.threads)
    _dtw(args.dtw_pairs)


if __name__ == "__main__":
    main()
