"""Preprocessing's faster steps against the plain computations they replace: the same bits."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from handwriting import image_files as F, images as I, ink as K


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def strokes(rng: np.random.Generator, size: int, n: int, margin: int) -> np.ndarray:
    """A bool (size, size) mask of ``n`` random thick polylines (some run off the edge)."""
    img = np.zeros((size, size), np.uint8)
    for _ in range(n):
        pts = rng.uniform(-margin, size + margin, (int(rng.integers(2, 6)), 2)).astype(np.int32)
        cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, 1, thickness=int(rng.integers(1, 12)))
    return img.astype(bool)


def test_median_is_numpys(rng):
    for n in [1, 2, 3, 4, 5, 100, 101, 999, 1000]:
        for v in (rng.random(n, dtype=np.float32) * 7, (rng.integers(0, 9, n) * 1.4).astype(np.float32)):
            assert F._median(v) == float(np.median(v)), n


def test_median_blur_is_opencvs(rng):
    """Clean pages (one level fills every window: the filter is skipped) and noisy ones."""
    skipped = 0
    for trial in range(60):
        h, w = (int(v) for v in rng.integers(8, 97, 2))
        k = K._odd(rng.uniform(0.3, 0.9) * max(h, w))
        page = np.full((h, w), int(rng.integers(0, 256)), np.uint8)
        ink = strokes(rng, max(h, w), int(rng.integers(1, 4)), 0)[:h, :w]
        page[ink] = rng.integers(0, 256, int(ink.sum()))
        if trial % 3 == 0:  # texture: no level holds a majority
            page = np.clip(page + rng.normal(0, 3, (h, w)), 0, 255).astype(np.uint8)
        ref = cv2.medianBlur(page, k)
        skipped += bool(np.all(ref == ref.flat[0])) and trial % 3 != 0
        np.testing.assert_array_equal(K._median_blur(page, k), ref)
    assert skipped > 10  # the short cut was taken


@pytest.mark.parametrize("k", [1, 2, 3, 4, 7, 8, 9, 16, 17])
def test_block_mean_min_max_are_numpys(rng, k):
    for rows, cols in ((10, 10), (2, 31), (40, 40), (7, 3)):
        a = np.clip(np.float32(4.3) - rng.random((rows * k, cols * k), dtype=np.float32) * 6, 0, 1)
        a[rng.random(a.shape) < 0.3] = 0
        blocks = a.reshape(rows, k, cols, k)
        ref = blocks.mean(axis=(1, 3))
        out = F.block_mean(a, k)
        assert out.dtype == ref.dtype
        np.testing.assert_array_equal(out, ref)
        lo, hi = F._block_min_max(a, k)
        np.testing.assert_array_equal(lo, blocks.min(axis=(1, 3)))
        np.testing.assert_array_equal(hi, blocks.max(axis=(1, 3)))


@pytest.mark.parametrize("radius", [4.0, 1.5, 6.0])
def test_restroke_on_the_ink_is_restroke_of_the_canvas(rng, radius):
    """Strokes anywhere on the canvas (at its edges too), thin and thick, one or several."""
    for trial in range(25):
        mask = strokes(rng, 160, 1 + trial % 3, 20 if trial % 2 else 0)
        if not mask.any():
            continue
        np.testing.assert_array_equal(I._restroke(mask, radius, 4), I._restroke_full(mask, radius, 4))


def test_preprocessing_is_the_plain_computations_bit_for_bit():
    """Whole images through preprocess_details and preprocess_digits, against the same run with
    the plain computations (bench/preprocess.py's ``reference_steps``): small arrays, the
    examples (scans, photographs, a number) and photos larger than the work size."""
    from pathlib import Path

    from bench.preprocess import digit_photo, reference_steps
    from handwriting.datasets import make_dataset
    from handwriting.segment import preprocess_digits

    digits = np.concatenate([make_dataset(v, per_digit=1, seed=3).images for v in ("s-mnist", "human")])
    examples = sorted(Path(__file__).resolve().parents[2].glob("examples/**/*.[pj][np]g"))
    sources = [(np.clip(d, 0, 1) * 255).astype(np.uint8)[6:34, 6:34] for d in digits[::2]]
    sources += examples[:8] + [digit_photo(600, 600), digit_photo(960, 1280), digit_photo(100, 300)]
    assert len(examples) >= 8

    def run() -> list:
        out = []
        for src in sources:
            for d in [I.preprocess_details(src), *preprocess_digits(src)]:
                out.append((d.image, d.transform, d.polarity, d.stroke_width_px, d.ink_bbox))
        return out

    new = run()
    with reference_steps():
        old = run()
    assert len(new) == len(old)
    for a, b in zip(new, old):
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
        assert a[2:] == b[2:]


def test_preprocessing_in_threads_is_preprocessing_one_after_the_other():
    """Images preprocessed in two threads at once give what they give one after the other, and
    an Ink stays as it was when the next image is read."""
    from concurrent.futures import ThreadPoolExecutor

    from handwriting.datasets import make_dataset
    from handwriting.image_files import decode, to_grey
    from handwriting.image_settings import DEFAULT_SETTINGS as s

    images = [(np.clip(d, 0, 1) * 255).astype(np.uint8) for d in make_dataset("human", per_digit=1, seed=5).images]
    grey = [to_grey(decode(im, s, s.work_size), s, s.work_size)[0] for im in images[:2]]
    first = K.find_ink(grey[0], s, "a")
    kept = first.ink.copy(), first.labels.copy()
    K.find_ink(grey[1], s, "b")
    np.testing.assert_array_equal(first.ink, kept[0])
    np.testing.assert_array_equal(first.labels, kept[1])

    alone = [I.preprocess(im) for im in images]
    with ThreadPoolExecutor(2) as pool:
        together = list(pool.map(I.preprocess, images * 3))
    for i, out in enumerate(together):
        np.testing.assert_array_equal(out, alone[i % len(images)])


def test_soft_ink_is_the_plain_minimum():
    """Ink.soft's truncation (cv2.threshold) against np.minimum, with and without other
    components removed, on inks of MNIST-like digits and a photo."""
    from bench.preprocess import digit_photo
    from handwriting.datasets import make_dataset
    from handwriting.image_files import decode, to_grey
    from handwriting.image_settings import DEFAULT_SETTINGS as s

    images = [(np.clip(d, 0, 1) * 255).astype(np.uint8) for d in make_dataset("human", per_digit=1, seed=2).images]
    for im in images[:4] + [digit_photo(300, 400)]:
        ink = K.find_ink(to_grey(decode(im, s, s.work_size), s, s.work_size)[0], s, "x")
        h, w = ink.labels.shape
        for lut in (None, np.arange(ink.labels.max() + 1) == 1):
            part = ink.select(lut)
            want = np.minimum(part.ink * np.float32(1.0 / part.level), np.float32(1.0))
            if lut is not None:
                want *= cv2.dilate(part.keep(0, h, 0, w).astype(np.uint8), K._SQUARE3)
            got = part.soft(0, h, 0, w)
            assert got.max() == 1.0 and got.dtype == np.float32
            np.testing.assert_array_equal(got, want)
