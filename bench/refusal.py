"""Refusing non-digits: both error rates of the product's refusal, on sets built here (seeded).

    python bench/refusal.py [--per-set 2000] [--split report|tune] [--head FILE] [--cache PATH]
    python bench/refusal.py --train handwriting/weights/refusal.npz [--train-per-set 2500] [--target 0.004]
        [--extra-per-set 2000] [--epochs 100] [--seeds 0,1,2,3 | --members A.npz,B.npz,...]
        [--tune-sets mnist,examples,photo]

Every picture goes the product's way: :func:`handwriting.segment.preprocess_digits` (which
refuses blobs, tangles, leaning lines, flat marks), the shipped model's path for each digit
(human style), then :func:`handwriting.refuse.check_digits`. Printed: for each set the pictures
and the fraction refused; then

* real digits wrongly refused (goal at most 0.5 %), over MNIST test images, the examples and
  photographed-looking digits;
* non-digits wrongly accepted (goal at most 5 %), over noise, shapes, scribbles and letters.

The sets (the recipe; docs/results.md repeats it):

* ``mnist``: MNIST *test* images (``/work/shared/data/mnist``, 28 x 28), as they are. The
  10,000 are shuffled with seed 17 and cut in two halves: ``tune`` (the first) and ``report``.
* ``examples``: the pictures in ``examples/`` (digits and the number 2026), in both splits.
* ``photo``: MNIST test digits of the split, 6 x enlarged (bicubic), dark ink (grey 20-90) on
  light paper (200-250) with blue ruled lines every 40-60 px, a light gradient (up to 35 %
  darker across the page), sensor noise (sigma 2-6), slight blur, saved as JPEG (quality
  40-90) and read back.
* ``synthetic``: one generated digit on a page (``examples/make_examples.py`` ``number_page``:
  the package's digit generator in a person's or the paper's hand, 60-240 px tall, slanted up
  to 12 deg), the kind of picture the tests write.
* ``noise``: mid-grey Gaussian noise (sigma 10-60 grey levels), salt-and-pepper (1-20 %),
  blurred noise (clouds, sigma 2-8 px) and uniform noise, 100-400 px pages.
* ``shapes``: one to three random outlined or filled circles, ellipses, rectangles and
  triangles (stroke 2-10 px, or filled) on a 200-400 px page; the first is a rectangle or a
  triangle (a lone circle or ellipse is a 0), triangles have corners 120 +- 23 deg apart
  around their centre (a thin sliver is a 1).
* ``scribbles``: a random smooth curve (a closed or open Catmull-Rom spline through 8-14
  random points: more turns than any digit), stroke 3-10 px, sometimes two of them.
* ``letters``: Hershey letters (``cv2.putText``, all eight Hershey fonts, scale 3-6,
  thickness 2-8, slanted by up to 15 deg), the letters that are not also digits: without
  ``O o D I l i j L S s Z z B b g q G T t J y A`` (each reads as a 0, 1, 2, 4, 5, 6, 7, 8 or
  9 in some hand; ``A`` as a 4).

The split's seed picks every random choice: ``train`` uses seed 0 (and MNIST *training*
images outside the evaluation ranges instead of test images), ``tune`` seed 1, ``report``
seed 2. The head (:class:`handwriting.refuse.RefusalHead`) is trained on ``train`` and its
threshold tuned on ``tune`` with ``--train FILE``; the rates are reported with
``--split report``.
"""

from __future__ import annotations

import argparse
import io
import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from handwriting.errors import ImageError  # noqa: E402
from handwriting.refuse import CROP, RefusalHead, head_features, ink_fits, load_head  # noqa: E402
from handwriting.segment import preprocess_digits  # noqa: E402

MNIST = Path(os.environ.get("HANDWRITE_MNIST", "/work/shared/data/mnist"))
REAL_SETS = ("mnist", "examples", "photo", "synthetic")
FAKE_SETS = ("noise", "shapes", "scribbles", "letters")
SPLIT_SEED = {"tune": 1, "report": 2}
LETTERS = "".join(
    c for c in "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz" if c not in "OoDIlijLSsZzBbgqGTtJyA"
)
FONTS = (
    cv2.FONT_HERSHEY_SIMPLEX,
    cv2.FONT_HERSHEY_PLAIN,
    cv2.FONT_HERSHEY_DUPLEX,
    cv2.FONT_HERSHEY_COMPLEX,
    cv2.FONT_HERSHEY_TRIPLEX,
    cv2.FONT_HERSHEY_COMPLEX_SMALL,
    cv2.FONT_HERSHEY_SCRIPT_SIMPLEX,
    cv2.FONT_HERSHEY_SCRIPT_COMPLEX,
)


# ---- the sets ---------------------------------------------------------------------------------


def mnist_split(split: str, n: int) -> np.ndarray:
    """(n, 28, 28) uint8 MNIST test images of the split (white on black)."""
    from handwriting.mnist import load_mnist

    images, _, _ = load_mnist(MNIST, "test")
    order = np.random.default_rng(17).permutation(len(images))
    half = order[: len(order) // 2] if split == "tune" else order[len(order) // 2 :]
    return images[half[:n]]


def example_pictures() -> list[Path]:
    """The examples/ pictures (their files: one holds its ink in the alpha channel)."""
    return [
        p
        for p in sorted((REPO / "examples").glob("*"))
        if p.suffix.lower() in (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
    ]


def _jpeg(img: np.ndarray, quality: int) -> np.ndarray:
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="JPEG", quality=int(quality))
    buf.seek(0)
    return np.asarray(Image.open(buf).convert("L"))


def photo(digit: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """An MNIST digit (28 x 28, white on black) as a photographed page (see the module notes)."""
    s = 6
    d = cv2.resize(digit.astype(np.float32) / 255.0, (28 * s, 28 * s), interpolation=cv2.INTER_CUBIC).clip(0, 1)
    pad = int(rng.integers(20, 80))
    d = np.pad(d, pad)
    h, w = d.shape
    paper = rng.uniform(200, 250)
    page = np.full((h, w), paper, np.float32)
    gap = int(rng.integers(40, 61))
    off = int(rng.integers(0, gap))
    for y in range(off, h, gap):  # ruled lines (light blue reads light grey)
        page[y : y + 2] -= rng.uniform(25, 60)
    ink = rng.uniform(20, 90)
    page = page * (1 - d) + ink * d
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    ang = rng.uniform(0, 2 * math.pi)
    ramp = ((xx - w / 2) * math.cos(ang) + (yy - h / 2) * math.sin(ang)) / max(h, w) + 0.5
    page *= 1.0 - rng.uniform(0, 0.35) * ramp
    page += rng.normal(0, rng.uniform(2, 6), page.shape)
    page = cv2.GaussianBlur(page, (0, 0), rng.uniform(0.5, 1.5))
    return _jpeg(page.clip(0, 255).astype(np.uint8), int(rng.integers(40, 91)))


def noise(rng: np.random.Generator) -> np.ndarray:
    h, w = (int(v) for v in rng.integers(100, 401, 2))
    kind = int(rng.integers(0, 4))
    if kind == 0:
        img = rng.normal(128, rng.uniform(10, 60), (h, w))
    elif kind == 1:
        img = np.full((h, w), rng.uniform(180, 255))
        m = rng.random((h, w)) < rng.uniform(0.01, 0.2)
        img[m] = rng.choice([0.0, 255.0], size=int(m.sum()))
    elif kind == 2:
        img = cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), rng.uniform(2, 8))
        img = 128 + 100 * img / max(float(np.abs(img).max()), 1e-6)
    else:
        img = rng.uniform(0, 255, (h, w))
    return np.clip(img, 0, 255).astype(np.uint8)


def shapes(rng: np.random.Generator) -> np.ndarray:
    n = int(rng.integers(200, 401))
    img = np.full((n, n), 255, np.uint8)
    count = int(rng.integers(1, 4))
    for j in range(count):
        t = int(rng.integers(2, 11)) if rng.random() < 0.8 else -1
        c = (int(rng.integers(n // 5, 4 * n // 5)), int(rng.integers(n // 5, 4 * n // 5)))
        r = int(rng.integers(n // 10, n // 3))
        # a lone round outline is a 0: a single shape is a rectangle or a triangle
        kind = int(rng.integers(0, 4)) if count > 1 and j > 0 else int(rng.integers(2, 4))
        if kind == 0:
            cv2.circle(img, c, r, 0, t, cv2.LINE_AA)
        elif kind == 1:
            cv2.ellipse(
                img, c, (r, int(r * rng.uniform(0.3, 0.9))), float(rng.uniform(0, 180)), 0, 360, 0, t, cv2.LINE_AA
            )
        elif kind == 2:
            cv2.rectangle(img, (c[0] - r, c[1] - int(r * rng.uniform(0.4, 1.0))), (c[0] + r, c[1] + r), 0, t)
        else:  # a proper triangle: a thin sliver would be a 1
            ang = rng.uniform(0, 2 * math.pi) + np.array([0.0, 2.1, 4.2]) + rng.uniform(-0.4, 0.4, 3)
            pts = (np.asarray(c) + r * np.column_stack([np.cos(ang), np.sin(ang)])).astype(np.int32)
            if t < 0:
                cv2.fillPoly(img, [pts], 0)
            else:
                cv2.polylines(img, [pts], True, 0, t, cv2.LINE_AA)
    return img


def _spline(pts: np.ndarray, closed: bool, n: int = 400) -> np.ndarray:
    """A Catmull-Rom curve through ``pts`` (K, 2)."""
    p = np.vstack([pts[-1:], pts, pts[:2]]) if closed else np.vstack([pts[:1], pts, pts[-1:]])
    out = []
    for i in range(1, len(p) - 2):
        t = np.linspace(0, 1, max(n // len(pts), 4), endpoint=False)[:, None]
        p0, p1, p2, p3 = p[i - 1], p[i], p[i + 1], p[i + 2]
        out.append(
            0.5
            * (2 * p1 + (-p0 + p2) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t**2 + (-p0 + 3 * p1 - 3 * p2 + p3) * t**3)
        )
    return np.concatenate(out)


def scribbles(rng: np.random.Generator) -> np.ndarray:
    n = int(rng.integers(200, 401))
    img = np.full((n, n), 255, np.uint8)
    for _ in range(1 if rng.random() < 0.7 else 2):
        k = int(rng.integers(8, 15))
        pts = rng.uniform(0.15 * n, 0.85 * n, (k, 2))
        curve = _spline(pts, closed=bool(rng.random() < 0.3))
        cv2.polylines(img, [curve.astype(np.int32)], False, 0, int(rng.integers(3, 11)), cv2.LINE_AA)
    return img


def letters(rng: np.random.Generator) -> np.ndarray:
    ch = LETTERS[int(rng.integers(0, len(LETTERS)))]
    font = FONTS[int(rng.integers(0, len(FONTS)))]
    scale, thick = float(rng.uniform(3, 6)), int(rng.integers(2, 9))
    (tw, th), base = cv2.getTextSize(ch, font, scale, thick)
    h, w = th + base + 80, tw + 80
    img = np.full((h, w), 255, np.uint8)
    cv2.putText(img, ch, (40, 40 + th), font, scale, 0, thick, cv2.LINE_AA)
    shear = math.tan(math.radians(rng.uniform(-15, 15)))
    A = np.array([[1, -shear, shear * h / 2], [0, 1, 0]], np.float32)
    return cv2.warpAffine(img, A, (w, h), borderValue=255)


def marks(rng: np.random.Generator) -> np.ndarray:
    """One or two other outlines (training only, never in the tune or report sets): a polygon of
    5-8 jittered corners, a five-pointed star, a rotated rectangle or a grid (#), stroke 2-10
    px or filled, on a 200-400 px page."""
    n = int(rng.integers(200, 401))
    img = np.full((n, n), 255, np.uint8)
    for _ in range(1 if rng.random() < 0.7 else 2):
        t = int(rng.integers(2, 11)) if rng.random() < 0.8 else -1
        c = rng.uniform(0.3 * n, 0.7 * n, 2)
        r = float(rng.uniform(n / 8, n / 3))
        kind = int(rng.integers(0, 4))
        if kind == 3:  # a grid: two lines each way, slightly rotated
            a = rng.uniform(-0.3, 0.3)
            rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
            for u in (-r / 3, r / 3):
                for seg in (np.array([[u, -r], [u, r]]), np.array([[-r, u], [r, u]])):
                    q = (c + seg @ rot.T).astype(np.int32)
                    cv2.line(img, tuple(int(v) for v in q[0]), tuple(int(v) for v in q[1]), 0, max(t, 3), cv2.LINE_AA)
            continue
        if kind == 0:  # a polygon
            k = int(rng.integers(5, 9))
            ang = np.sort(rng.uniform(0, 2 * math.pi, k))
            rad = r * rng.uniform(0.7, 1.0, k)
        elif kind == 1:  # a star
            ang = rng.uniform(0, 2 * math.pi) + np.arange(10) * math.pi / 5
            rad = r * np.where(np.arange(10) % 2 == 0, 1.0, rng.uniform(0.35, 0.55))
        else:  # a rotated rectangle
            a, e = rng.uniform(0, math.pi), rng.uniform(0.4, 1.0)
            ang = a + np.array([0.0, math.pi - 2 * math.atan(e), math.pi, 2 * math.pi - 2 * math.atan(e)])
            rad = np.full(4, r)
        pts = (c + rad[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])).astype(np.int32)
        if t < 0:
            cv2.fillPoly(img, [pts], 0)
        else:
            cv2.polylines(img, [pts], True, 0, t, cv2.LINE_AA)
    return img


def synthetic(rng: np.random.Generator) -> np.ndarray:
    """One generated digit on a page (``examples/make_examples.py`` ``number_page``: the
    package's digit generator, a person's or the paper's hand, 60-240 px tall, slanted up to
    12 deg): the kind of picture the tests and examples write."""
    from examples.make_examples import number_page

    img, _ = number_page(
        [int(rng.integers(0, 10))],
        int(rng.integers(0, 2**31)),
        height_px=float(rng.uniform(60, 240)),
        angles=[float(rng.uniform(-12, 12))],
        hand="human" if rng.random() < 0.6 else "paper",
    )
    return img


def build_sets(split: str, per_set: int) -> dict[str, list[np.ndarray]]:
    """Every set of the split, ``per_set`` pictures each (the examples: all of them)."""
    rng = np.random.default_rng(SPLIT_SEED[split])
    digits = mnist_split(split, per_set)
    sets: dict[str, list[np.ndarray]] = {
        "mnist": list(digits),
        "examples": example_pictures(),
        "photo": [photo(d, rng) for d in mnist_split(split, 2 * per_set)[per_set : 2 * per_set]],
    }
    for name, make in (("noise", noise), ("shapes", shapes), ("scribbles", scribbles), ("letters", letters)):
        sets[name] = [make(rng) for _ in range(per_set)]
    sets["synthetic"] = [synthetic(rng) for _ in range(per_set)]
    return sets


# ---- scoring, training, tuning ----------------------------------------------------------------


def score(pictures: list, model) -> tuple[list[str | None], np.ndarray, np.ndarray]:
    """The product's first steps on each picture: the segmenter's refusal (an error name, or
    None), and for every digit found its picture's index (D,) and its head features (D, 1604)."""
    seg: list[str | None] = []
    owners, inputs = [], []
    for i, pic in enumerate(pictures):
        try:
            digits = preprocess_digits(pic)
        except ImageError as exc:
            seg.append(type(exc).__name__)
            continue
        seg.append(None)
        for d in digits:
            owners.append(i)
            inputs.append(d.image)
    if not inputs:
        return seg, np.zeros(0, int), np.zeros((0, 1604), np.float32)
    x = np.stack(inputs).astype(np.float32)
    paths = model.predict_trajectories(x, "human" if model.styles else None)
    return seg, np.asarray(owners), head_features(x, ink_fits(x, paths))


def picture_scores(seg: list[str | None], owners: np.ndarray, prob: np.ndarray) -> np.ndarray:
    """(N,) each picture's lowest digit probability (-1 when the segmenter refused it)."""
    out = np.full(len(seg), np.inf)
    np.minimum.at(out, owners, prob)
    out[[w is not None for w in seg]] = -1.0
    return out


def build_train(per_set: int) -> dict[str, list]:
    """The training split (seed 0): MNIST *training* images outside the evaluation ranges
    (:data:`handwriting.mnist.EXCLUDED_TRAIN_RANGES`), photographed versions of others, and
    the four non-digit generators."""
    from handwriting.mnist import load_mnist

    rng = np.random.default_rng(0)
    images, _, _ = load_mnist(MNIST, "train", exclude_eval=True)
    order = rng.permutation(len(images))
    sets: dict[str, list] = {
        "mnist": list(images[order[:per_set]]),
        "photo": [photo(d, rng) for d in images[order[per_set : 2 * per_set]]],
    }
    for name, make in (("noise", noise), ("shapes", shapes), ("scribbles", scribbles), ("letters", letters)):
        sets[name] = [make(rng) for _ in range(per_set)]
    sets["synthetic"] = [synthetic(rng) for _ in range(per_set)]
    return sets


def _extra_sets() -> tuple:
    return (("shapes2", shapes), ("letters2", letters), ("marks", marks))


def build_extra(per_set: int) -> dict[str, list]:
    """More non-digit pictures for training (seed 3, never a tune or report seed): shapes and
    letters from their generators, and :func:`marks` (polygons, stars, rotated rectangles,
    grids), ``per_set`` each."""
    rng = np.random.default_rng(3)
    return {name: [make(rng) for _ in range(per_set)] for name, make in _extra_sets()}


def training_rows(results: dict) -> tuple[np.ndarray, np.ndarray]:
    """Head features and labels (1: a digit) of the scored training sets. Every digit of a real
    picture is a digit; of a non-digit picture cut into several pieces only its worst-fitting
    piece (the largest sum of the four figures) counts as no digit, since refusing one piece
    refuses the picture (noise is often cut into pieces that each look like a 1)."""
    rows, labels = [], []
    for name, (_seg, owners, feats) in results.items():
        if name in REAL_SETS:
            rows.append(feats)
            labels.append(np.ones(len(feats)))
            continue
        fit = feats[:, 1600:].sum(axis=1)
        keep = [idx[np.argmax(fit[idx])] for o in np.unique(owners) for idx in [np.flatnonzero(owners == o)]]
        rows.append(feats[keep])
        labels.append(np.zeros(len(keep)))
    return np.concatenate(rows), np.concatenate(labels)


def train_head(feats: np.ndarray, labels: np.ndarray, seed: int = 0, epochs: int = 40) -> RefusalHead:
    """The :class:`RefusalHead` network trained with Adam on the logistic loss (classes weighted
    equally), torch on one thread; returned with NumPy weights (threshold 0.5 until tuned)."""
    import torch
    from torch import nn

    torch.manual_seed(seed)
    torch.set_num_threads(1)

    class Net(nn.Module):
        def __init__(self):
            super().__init__()
            self.c1, self.c2 = nn.Conv2d(1, 6, 5), nn.Conv2d(6, 12, 5)
            self.f1, self.f2 = nn.Linear(300 + 4, 32), nn.Linear(32, 1)

        def forward(self, f):
            x = f[:, :1600].reshape(-1, 1, 40, 40)[:, :, CROP, CROP]
            h = torch.relu(nn.functional.max_pool2d(self.c1(x), 2))
            h = torch.relu(nn.functional.max_pool2d(self.c2(h), 2)).flatten(1)
            return self.f2(torch.relu(self.f1(torch.cat([h, f[:, 1600:]], 1))))[:, 0]

    net = Net()
    opt = torch.optim.Adam(net.parameters(), lr=2e-3, weight_decay=1e-5)
    x = torch.from_numpy(feats.astype(np.float32))
    y = torch.from_numpy(labels.astype(np.float32))
    pos = float(labels.mean())
    w = torch.where(y > 0.5, torch.tensor(0.5 / pos), torch.tensor(0.5 / (1 - pos)))
    g = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        perm = torch.randperm(len(x), generator=g)
        for k in range(0, len(x), 128):
            i = perm[k : k + 128]
            loss = nn.functional.binary_cross_entropy_with_logits(net(x[i]), y[i], weight=w[i])
            opt.zero_grad()
            loss.backward()
            opt.step()
    t = {k: v.detach().numpy().copy() for k, v in net.state_dict().items()}
    params = {
        "c1w": t["c1.weight"],
        "c1b": t["c1.bias"],
        "c2w": t["c2.weight"],
        "c2b": t["c2.bias"],
        "f1w": t["f1.weight"].T.copy(),
        "f1b": t["f1.bias"],
        "f2w": t["f2.weight"].T.copy(),
        "f2b": t["f2.bias"],
    }
    return RefusalHead(params, 0.5)


def tune_threshold(real_scores: np.ndarray, target: float) -> float:
    """The highest threshold that refuses at most ``target`` of the real pictures (those the
    segmenter already refused count as refused)."""
    s = np.sort(real_scores)
    k = int(math.floor(target * len(s)))  # this many may be refused
    return float(s[k]) if k < len(s) else float(s[-1])


def _scored(split: str, per_set: int, model, cache: Path | None) -> dict:
    path = None if cache is None else cache.with_name(f"{cache.stem}-{split}-{per_set}.npz")
    results = np.load(path, allow_pickle=True)["results"].item() if path is not None and path.exists() else {}
    if split == "extra":
        wanted = {name for name, _ in _extra_sets()}
    else:
        wanted = set(REAL_SETS + FAKE_SETS) - ({"examples"} if split == "train" else set())
    if set(results) >= wanted:
        return results
    builders = {"train": build_train, "extra": build_extra}
    sets = builders[split](per_set) if split in builders else build_sets(split, per_set)
    results.update({name: score(pics, model) for name, pics in sets.items() if name not in results})
    if path is not None:
        np.savez(path, results=np.array(results, dtype=object))
    return results


def _rates(results: dict, head: RefusalHead) -> None:
    wrong_real = total_real = wrong_fake = total_fake = listed_wrong = listed_total = 0
    for name in REAL_SETS + FAKE_SETS:
        seg, owners, feats = results[name]
        sc = picture_scores(seg, owners, head.probability(feats) if len(feats) else np.zeros(0))
        r = sc < head.threshold
        by_seg = sum(w is not None for w in seg)
        print(
            f"  {name:10s} {len(seg):5d} pictures: refused {100 * r.mean():6.2f} % "
            f"({by_seg} by the segmenter, {int(r.sum()) - by_seg} by the head)"
        )
        if name in REAL_SETS:
            wrong_real, total_real = wrong_real + int(r.sum()), total_real + len(r)
            if name != "synthetic":
                listed_wrong, listed_total = listed_wrong + int(r.sum()), listed_total + len(r)
        else:
            wrong_fake, total_fake = wrong_fake + int((~r).sum()), total_fake + len(r)
    print(
        f"real digits wrongly refused: {wrong_real}/{total_real} = {100 * wrong_real / total_real:.2f} % (goal <= 0.5 %)"
    )
    print(
        f"  without the generated digits (the issue's list: MNIST, examples, photographed): "
        f"{listed_wrong}/{listed_total} = {100 * listed_wrong / max(listed_total, 1):.2f} %"
    )
    print(
        f"non-digits wrongly accepted: {wrong_fake}/{total_fake} = {100 * wrong_fake / total_fake:.2f} % (goal <= 5 %)"
    )


def stack_heads(heads: list[RefusalHead]) -> dict[str, np.ndarray]:
    """The members' parameters stacked along a first axis (one network: its own parameters)."""
    if len(heads) == 1:
        return dict(heads[0].params)
    return {k: np.stack([h.params[k] for h in heads]) for k in heads[0].params}


def _train(args: argparse.Namespace, model, t0: float) -> None:
    """``--train``: one network per seed on the train split (and the extra non-digits), their
    mean logit's threshold tuned on the tune split; written to ``args.train``."""
    import json

    tr = _scored("train", args.train_per_set, model, args.cache)
    feats, labels = training_rows(tr)
    if args.extra_per_set:
        ex = _scored("extra", args.extra_per_set, model, args.cache)
        f2, l2 = training_rows(ex)
        feats, labels = np.concatenate([feats, f2]), np.concatenate([labels, l2])
    seeds = [int(v) for v in args.seeds.split(",")]
    if args.members:  # networks trained before (one --train run per seed, e.g. in parallel)
        members = [load_head(Path(f)) for f in args.members.split(",")]
        seeds = [json.loads(h.info)["seed"] for h in members]
    else:
        members = [train_head(feats, labels, seed=sd, epochs=args.epochs) for sd in seeds]
    head = RefusalHead(stack_heads(members), 0.5)
    tu = _scored("tune", args.per_set, model, args.cache)
    tune_sets = args.tune_sets.split(",")
    real = np.concatenate([picture_scores(tu[n][0], tu[n][1], head.probability(tu[n][2])) for n in tune_sets])
    thr = tune_threshold(real, args.target)
    info = {
        "trained_on": {n: len(tr[n][0]) for n in tr},
        "extra": args.extra_per_set,
        "train_digits": int(len(labels)),
        "tuned_on": {n: len(tu[n][0]) for n in tu},
        "target": args.target,
        "tune_sets": tune_sets,
        "epochs": args.epochs,
        "seed": seeds[0],
        "seeds": seeds,
        "command": "python bench/refusal.py " + " ".join(sys.argv[1:]),
    }
    head = RefusalHead(head.params, thr, json.dumps(info))
    head.save(args.train)
    print(
        f"trained in {time.perf_counter() - t0:.0f} s on {len(labels)} digits; threshold {thr:.4g}; wrote {args.train}"
    )
    print("tune split:")
    _rates(tu, head)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--per-set", type=int, default=2000)
    ap.add_argument("--split", choices=("tune", "report"), default="report")
    ap.add_argument(
        "--train",
        type=Path,
        default=None,
        metavar="HEAD.npz",
        help="train a head on the train split (--train-per-set per set), tune its threshold on "
        "the tune split, write it here",
    )
    ap.add_argument("--train-per-set", type=int, default=2500)
    ap.add_argument("--target", type=float, default=0.004, help="real pictures the tuned threshold may refuse")
    ap.add_argument(
        "--tune-sets",
        default=",".join(REAL_SETS),
        help="the real sets whose pictures --target counts (e.g. mnist,examples,photo)",
    )
    ap.add_argument("--epochs", type=int, default=40, help="training epochs of the head")
    ap.add_argument("--seeds", default="0", help="comma-separated seeds: one network each, their logits averaged")
    ap.add_argument(
        "--members",
        default="",
        help="with --train: stack these head files (each from --train with one seed) instead of training",
    )
    ap.add_argument(
        "--extra-per-set", type=int, default=0, help="also train on this many extra non-digits per kind (seed 3)"
    )
    ap.add_argument("--head", type=Path, default=None, help="head file (default: the shipped one)")
    ap.add_argument("--cache", type=Path, default=None, help="keep the scored sets beside this path")
    args = ap.parse_args()

    from handwriting.models import load_model

    model = load_model()
    t0 = time.perf_counter()
    if args.train is not None:
        _train(args, model, t0)
        return
    head = load_head(args.head) if args.head is not None else load_head()
    results = _scored(args.split, args.per_set, model, args.cache)
    print(
        f"split {args.split}, {args.per_set} per set (scored in {time.perf_counter() - t0:.0f} s); "
        f"threshold {head.threshold:.4g}, {head.members} network(s)"
    )
    _rates(results, head)


if __name__ == "__main__":
    main()
