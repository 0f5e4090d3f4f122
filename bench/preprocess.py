"""Latency of ``handwriting.preprocess`` on images people make (median over repeated runs).

    python bench/preprocess.py [--repeat N]

Prints the median, 90th percentile and minimum per case. Arrays measure the preprocessing itself; files add reading and decoding (a big JPEG is decoded
at reduced scale). The goal: well under 5 ms for a photo-sized array, since one image's
inference including preprocessing must take at most 10 ms.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.timing import times_ms  # noqa: E402
from handwriting import images as I  # noqa: E402


def digit_photo(h: int, w: int, seed: int = 0) -> np.ndarray:
    """A '3' written with a pen, photographed: uneven light, paper texture, noise (RGB uint8)."""
    rng = np.random.default_rng(seed)
    t1 = np.deg2rad(np.linspace(160, -90, 150))
    t2 = np.deg2rad(np.linspace(90, -160, 151))
    unit = np.vstack([np.c_[np.cos(t1), 1 + np.sin(t1)], np.c_[np.cos(t2), -1 + np.sin(t2)]])
    k = 0.45 * h / 4
    path = unit * [k, -k] + [0.55 * w, 0.5 * h]
    ink = np.zeros((h, w), np.uint8)
    pts = np.round((path - 0.5) * 16).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(ink, [pts], False, 255, thickness=max(2, h // 60), lineType=cv2.LINE_AA, shift=4)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32) / max(h, w)
    page = 0.92 - 0.3 * xx - 0.1 * yy
    grey = page * (1 - 0.7 * ink.astype(np.float32) / 255) + rng.normal(0, 0.02, (h, w)).astype(np.float32)
    rgb = np.clip(np.dstack([grey * 1.02, grey, grey * 0.95]), 0, 1)
    return (rgb * 255).astype(np.uint8)


def median_ms(fn, repeat: int) -> tuple[float, float, float]:
    a = np.array(times_ms(fn, repeat, warmup=1))
    return float(np.median(a)), float(np.quantile(a, 0.9)), float(a.min())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=100, help="runs per case (default 100)")
    args = ap.parse_args(argv)
    print(f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads; {os.cpu_count()} CPUs; repeat {args.repeat}")
    mnist_like = cv2.resize(
        255 - cv2.cvtColor(digit_photo(280, 280), cv2.COLOR_RGB2GRAY), (28, 28), interpolation=cv2.INTER_AREA
    )
    arrays = {
        "array 28 x 28 grey (MNIST-like)": mnist_like,
        "array 600 x 600 RGB (drawn)": digit_photo(600, 600),
        "array 1280 x 960 RGB (photo)": digit_photo(960, 1280),
        "array 4032 x 3024 RGB (12 MP photo)": digit_photo(3024, 4032),
    }
    rows = []
    for name, arr in arrays.items():
        rows.append((name, *median_ms(lambda a=arr: I.preprocess(a), args.repeat)))
    example = Path(__file__).resolve().parents[1] / "examples" / "digit3.png"
    with tempfile.TemporaryDirectory() as tmp:
        files = {}
        if example.exists():
            files["file examples/digit3.png (400 x 400 grey PNG)"] = example
        for (h, w), q in (((960, 1280), 90), ((3024, 4032), 90)):
            p = Path(tmp) / f"photo_{w}x{h}.jpg"
            Image.fromarray(arrays[f"array {w} x {h} RGB ({'photo' if w == 1280 else '12 MP photo'})"]).save(
                p, quality=q
            )
            files[f"file {w} x {h} JPEG (read + preprocess)"] = p
        for name, p in files.items():
            rows.append((name, *median_ms(lambda p=p: I.preprocess(p), max(10, args.repeat // 4))))
    width = max(len(r[0]) for r in rows)
    print(f"{'case'.ljust(width)}  median ms    p90 ms    min ms")
    for name, med, p90, best in rows:
        print(f"{name.ljust(width)}  {med:9.2f}  {p90:8.2f}  {best:8.2f}")
    print("(min: the least-disturbed run; on a shared machine the median includes other work)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
