"""Latency of ``handwriting.preprocess`` on images people make (median over repeated runs).

    python bench/preprocess.py [--repeat N] [--threads N] [--no-ab] [--calls]

Prints the median, 90th percentile and minimum per case, with OpenCV held to ``--threads``
threads (default 1: the image-to-path goal is one thread), the process's CPU time per call and
its page faults per call. Arrays measure the preprocessing itself; files add reading and
decoding (a big JPEG is decoded at reduced scale). The goal (issue 13): image to network path
at most 1.0 ms for a 28 x 28 array and 3 ms for a 480 px PNG, network and roll-out included
(~0.5 ms), so preprocessing must take about 0.5 ms and 2.5 ms.

With the A/B (default), each case also runs "old": the plain computations that preprocessing's
exact short cuts replace (``cv2.medianBlur`` always, ``np.median``, boxes from ``any``, the
re-stroke on the whole canvas, NumPy's block mean, minimum and maximum over ``axis=(1, 3)``,
``np.minimum`` for the soft ink's cap at 1: :func:`reference_steps`), alternating with "new" in
rounds, and prints both medians and old / new. Both give the same bits
(``tests/handwriting/test_preprocess_exact.py``).

``--calls``: the goal's two inputs the way the goal runs them (the NumPy network loaded,
preprocessing and the network in turn): each stage's median and each OpenCV call's.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import resource
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.timing import times_ms  # noqa: E402
from handwriting import image_files as F, images as I, ink as K  # noqa: E402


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


def _box_any(mask: np.ndarray) -> tuple[int, int, int, int]:
    cols, rows = np.flatnonzero(mask.any(axis=0)), np.flatnonzero(mask.any(axis=1))
    return int(cols[0]), int(rows[0]), int(cols[-1] + 1), int(rows[-1] + 1)


def _blocks(a: np.ndarray, k: int) -> np.ndarray:
    return a.reshape(a.shape[0] // k, k, a.shape[1] // k, k)


def _plain_median(v: np.ndarray) -> float:
    return float(np.median(v))


def _plain_block_mean(a: np.ndarray, k: int) -> np.ndarray:
    return _blocks(a, k).mean(axis=(1, 3))


def _plain_block_min_max(a: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    return _blocks(a, k).min(axis=(1, 3)), _blocks(a, k).max(axis=(1, 3))


def _plain_at_most_one(a: np.ndarray) -> np.ndarray:
    return np.minimum(a, np.float32(1.0), out=a)


@contextlib.contextmanager
def reference_steps() -> Iterator[None]:
    """Preprocessing with the plain computations its exact short cuts replace (the old way).

    Each short cut is swapped out under every module's name for it; a name a module no longer
    has is an error (else the "old way" would silently be the new one)."""
    plain = {
        (K, "_median_blur"): cv2.medianBlur,
        (F, "_median"): _plain_median,
        (K, "_median"): _plain_median,
        (K, "mask_box"): _box_any,
        (I, "mask_box"): _box_any,
        (I, "_restroke"): I._restroke_full,
        (F, "block_mean"): _plain_block_mean,
        (I, "block_mean"): _plain_block_mean,
        (F, "_block_min_max"): _plain_block_min_max,
        (K, "_at_most_one"): _plain_at_most_one,
    }
    before = {(mod, name): getattr(mod, name) for mod, name in plain}  # AttributeError if renamed
    for (mod, name), fn in plain.items():
        setattr(mod, name, fn)
    try:
        yield
    finally:
        for (mod, name), fn in before.items():
            setattr(mod, name, fn)


def cpu_and_faults(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    """CPU time (user + sys, ms) and minor page faults per call."""
    r0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.process_time()
    for _ in range(repeat):
        fn()
    r1, t1 = resource.getrusage(resource.RUSAGE_SELF), time.process_time()
    return (t1 - t0) * 1e3 / repeat, (r1.ru_minflt - r0.ru_minflt) / repeat


def ab_ms(fn: Callable[[], object], repeat: int, rounds: int = 5) -> tuple[float, float]:
    """Median ms of ``fn`` the old way (:func:`reference_steps`) and the new way, in alternating rounds."""
    old: list[float] = []
    new: list[float] = []
    for _ in range(rounds):
        with reference_steps():
            old += times_ms(fn, max(2, repeat // rounds), warmup=1)
        new += times_ms(fn, max(2, repeat // rounds), warmup=1)
    return float(np.median(old)), float(np.median(new))


def goal_inputs(tmp: Path) -> dict[str, object]:
    """bench/e2e.py's image-to-path inputs: an s-MNIST digit's 28 x 28 array, and the same digit
    as a 480 x 480 grey PNG (written to ``tmp``)."""
    from handwriting.datasets import make_dataset

    img8 = (np.clip(make_dataset("s-mnist", per_digit=1, seed=5).images[3], 0, 1) * 255).astype(np.uint8)
    png = tmp / "digit480.png"
    Image.fromarray(np.kron(255 - img8, np.ones((12, 12), np.uint8))).save(png)
    return {"e2e's 28 x 28 array": img8[6:34, 6:34].copy(), "e2e's 480 px PNG (read + preprocess)": png}


def cases(tmp: Path) -> dict[str, object]:
    """The benched inputs by name: arrays, then files written to ``tmp``."""
    mnist_like = cv2.resize(
        255 - cv2.cvtColor(digit_photo(280, 280), cv2.COLOR_RGB2GRAY), (28, 28), interpolation=cv2.INTER_AREA
    )
    arrays = {
        "array 28 x 28 grey (MNIST-like)": mnist_like,
        "array 600 x 600 RGB (drawn)": digit_photo(600, 600),
        "array 1280 x 960 RGB (photo)": digit_photo(960, 1280),
        "array 4032 x 3024 RGB (12 MP photo)": digit_photo(3024, 4032),
    }
    out: dict[str, object] = {}
    out.update(goal_inputs(tmp))
    out.update(arrays)
    example = Path(__file__).resolve().parents[1] / "examples" / "digit3.png"
    if example.exists():
        out["file examples/digit3.png (400 x 400 grey PNG)"] = example
    for (h, w), label in (((960, 1280), "photo"), ((3024, 4032), "12 MP photo")):
        p = tmp / f"photo_{w}x{h}.jpg"
        Image.fromarray(arrays[f"array {w} x {h} RGB ({label})"]).save(p, quality=90)
        out[f"file {w} x {h} JPEG (read + preprocess)"] = p
    return out


_TIMED_CV2 = (
    "GaussianBlur", "blur", "boxFilter", "boundingRect", "connectedComponents", "convertScaleAbs", "copyMakeBorder",
    "dilate", "distanceTransform", "medianBlur", "resize", "subtract", "threshold", "warpAffine",
)  # fmt: skip


@contextlib.contextmanager
def timed_cv2_calls(times: dict[str, list[float]]) -> Iterator[None]:
    """Every call of the OpenCV functions preprocessing uses, timed (perf_counter, s) into
    ``times`` under "name input-shape dtype" (the modules look ``cv2.name`` up at each call)."""
    saved = {name: getattr(cv2, name) for name in _TIMED_CV2}

    def timed(name: str, fn: Callable) -> Callable:
        def call(*args, **kwargs):
            t0 = time.perf_counter()
            out = fn(*args, **kwargs)
            a, rest = args[0], [v for v in args[1:4] if isinstance(v, (int, float, tuple))]
            times.setdefault(f"{name} {a.shape} {a.dtype} {rest}", []).append(time.perf_counter() - t0)
            return out

        return call

    for name, fn in saved.items():
        setattr(cv2, name, timed(name, fn))
    try:
        yield
    finally:
        for name, fn in saved.items():
            setattr(cv2, name, fn)


def profile_calls(tmp: Path, repeat: int, top: int = 14) -> None:
    """The goal's two inputs as the goal runs them (the NumPy network loaded, preprocess and
    network in turn): median time of each stage (the network with its roll-out) and of each
    OpenCV call (with its scalar arguments)."""
    from handwriting.inference import load_model
    from handwriting.pipeline import _single_threaded

    _single_threaded()
    model = load_model()
    s = F.DEFAULT_SETTINGS
    for name, src in goal_inputs(tmp).items():
        stages: dict[str, list[float]] = {k: [] for k in ("decode", "to_grey", "find_ink", "render", "network")}
        calls: dict[str, list[float]] = {}
        for i in range(repeat + 10):
            t = [time.perf_counter()]
            dec = F.decode(src, s, s.work_size)
            t.append(time.perf_counter())
            with timed_cv2_calls(calls if i >= 10 else {}):
                grey, to_input = F.to_grey(dec, s, s.work_size)
                t.append(time.perf_counter())
                ink = K.find_ink(grey, s, dec.name)
                t.append(time.perf_counter())
                x = I.render(ink, s, to_input, dec.input_size, dec.name).image
                t.append(time.perf_counter())
            model.predict_trajectories(x[None])
            t.append(time.perf_counter())
            for k, t0, t1 in zip(stages, t, t[1:]):
                stages[k].append(t1 - t0)
        print(f"{name}: " + ", ".join(f"{k} {np.median(v[10:]) * 1e3:.3f}" for k, v in stages.items()) + " ms")
        for key, ts in sorted(calls.items(), key=lambda kv: -sum(kv[1]))[:top]:
            print(f"  {np.median(ts) * 1e6:7.1f} us x {len(ts) // repeat}  cv2.{key}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=100, help="runs per case (default 100; files a quarter)")
    ap.add_argument("--threads", type=int, default=1, help="OpenCV threads (default 1)")
    ap.add_argument("--no-ab", action="store_true", help="skip the old-way runs")
    ap.add_argument(
        "--calls", action="store_true", help="only the goal's two inputs beside the network: each stage and OpenCV call"
    )
    args = ap.parse_args(argv)
    cv2.setNumThreads(args.threads)
    print(
        f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads; {os.cpu_count()} CPUs; repeat {args.repeat}; "
        f"load average {' '.join(f'{v:.2f}' for v in os.getloadavg())}"
    )
    if args.calls:
        with tempfile.TemporaryDirectory() as tmp:
            profile_calls(Path(tmp), args.repeat)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        rows = []
        for name, src in cases(Path(tmp)).items():
            n = args.repeat if isinstance(src, np.ndarray) else max(10, args.repeat // 4)
            fn = lambda src=src: I.preprocess(src)  # noqa: E731
            med, p90, best = median_ms(fn, n)
            cpu, faults = cpu_and_faults(fn, max(5, n // 4))
            old, new = (np.nan, np.nan) if args.no_ab else ab_ms(fn, n)
            rows.append((name, med, p90, best, cpu, faults, old, new))
    width = max(len(r[0]) for r in rows)
    print(f"{'case'.ljust(width)}  median ms    p90 ms    min ms    CPU ms  faults   old ms   new ms  old/new")
    for name, med, p90, best, cpu, faults, old, new in rows:
        print(
            f"{name.ljust(width)}  {med:9.2f}  {p90:8.2f}  {best:8.2f}  {cpu:8.2f}  {faults:6.0f}  "
            f"{old:7.2f}  {new:7.2f}  {old / new:6.2f}x"
        )
    print("(min: the least-disturbed run; on a shared machine the median includes other work)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
