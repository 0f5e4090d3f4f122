"""Refusing pictures that hold no digit (noise, shapes, a doodle, a letter): :func:`check_digits`.

The segmenter (:mod:`handwriting.segment`) already refuses ink that cannot be a digit by its
shape alone (a solid blob, a tangle, a leaning straight line, a flat mark). What is left may
still be no digit: a circle and a rectangle, a scribble, a letter, mid-grey noise that the ink
finder turns into strokes. The network always writes *some* digit, so the test here is whether
the digit it writes is the ink that is there. The network writes a digit in one stroke, and on
real digits its path runs along the ink's medial axis (the shipped model: 0.77 px mean ink
distance on real MNIST digits); on ink that is no digit, it writes the nearest digit it knows,
which leaves ink uncovered and runs where there is none.

For each digit (its 40 x 40 network input ``x`` and predicted path, both in network pixels):

* ``to_ink``: mean distance from the path (resampled to equal arc-length steps) to the nearest
  point of the ink's medial axis (:func:`handwriting.images.medial_axis_points`);
* ``to_path``: mean distance from the medial-axis points to the nearest path point;
* ``uncovered``: the fraction of the medial-axis points farther than ``cover_px`` from the
  path (ink the pen would never draw);
* ``gap``: the 95th percentile of the medial-axis points' distances to the path (a part of the
  ink, such as a second shape, left far from the path).

These figures alone overlap too much (a letter's ink is often as close to some digit's path as
a sloppy MNIST digit's), so the decision is a small learned head (:class:`RefusalHead`: six
two-convolution networks trained with different seeds, their logits averaged, run in NumPy;
``handwriting/weights/refusal.npz``, 271 kB) that reads the 40 x 40 network input and the four
figures and gives the probability that the ink is a digit.
A digit is refused below the head's threshold. The head was trained on the ``train`` split of
the sets of ``bench/refusal.py`` (real digits: MNIST *training* images outside the evaluation
ranges, photographed-looking and generated digits; non-digits: noise, random shapes,
scribbles, Hershey letters, and extra shapes, letters, polygons, stars and grids), its
threshold tuned on the ``tune`` split and the error rates measured on the ``report`` split
(other seeds, MNIST *test* images): docs/results.md ("Refusing non-digits", issue 17).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from handwriting.errors import NotADigitError

__all__ = [
    "RefuseSettings",
    "DEFAULT_REFUSE",
    "InkFit",
    "ink_fit",
    "ink_fits",
    "why_not_a_digit",
    "check_digits",
    "RefusalHead",
    "load_head",
    "HEAD_FILE",
    "head_features",
]

HEAD_FILE = Path(__file__).resolve().parent / "weights" / "refusal.npz"
CROP = slice(4, 36)  # the head reads the central 32 x 32 pixels of the 40 x 40 input


@dataclass(frozen=True)
class RefuseSettings:
    """Thresholds of :func:`why_not_a_digit` (network pixels; the 40 x 40 input's digit is 22.86 px
    high).

    Attributes
    ----------
    max_to_ink_px : float
        Largest mean distance from the predicted path to the ink's medial axis.
    max_to_path_px : float
        Largest mean distance from the ink's medial axis to the predicted path.
    max_uncovered : float
        Largest fraction of the medial axis farther than ``cover_px`` from the path.
    max_gap_px : float
        Largest 95th percentile of the medial axis' distances to the path.
    cover_px : float
        A medial-axis point this close to the path is drawn by the pen (the pen is 2 px wide).
    """

    max_to_ink_px: float = 2.6
    max_to_path_px: float = 2.6
    max_uncovered: float = 0.30
    max_gap_px: float = 6.0
    cover_px: float = 2.0


DEFAULT_REFUSE = RefuseSettings()


@dataclass(frozen=True)
class InkFit:
    """How well a predicted path fits a digit's ink (network pixels; see the module notes)."""

    to_ink: float
    to_path: float
    uncovered: float
    gap: float

    def to_dict(self) -> dict[str, float]:
        return {"to_ink_px": self.to_ink, "to_path_px": self.to_path, "uncovered": self.uncovered, "gap_px": self.gap}


def ink_fit(x: np.ndarray, path: np.ndarray, cover_px: float = DEFAULT_REFUSE.cover_px) -> InkFit:
    """The fit of one predicted ``path`` (T, 2) to the ink of the network input ``x`` (40, 40),
    both in network pixels. Ink without a medial axis (none) fits nothing: every figure inf."""
    from common.polyline import resample_arclength
    from handwriting.ink import medial_axis_points
    from handwriting.refine import squared_distances

    ink = medial_axis_points(np.asarray(x, np.float32)).astype(np.float64)
    if len(ink) < 2:
        return InkFit(np.inf, np.inf, 1.0, np.inf)
    d2 = squared_distances(resample_arclength(np.asarray(path, np.float64), 301), ink)  # (301, K)
    to_ink = np.sqrt(d2.min(axis=1))
    to_path = np.sqrt(d2.min(axis=0))
    return InkFit(
        float(to_ink.mean()),
        float(to_path.mean()),
        float(np.mean(to_path > cover_px)),
        float(np.percentile(to_path, 95)),
    )


def ink_fits(inputs: np.ndarray, paths: np.ndarray, cover_px: float = DEFAULT_REFUSE.cover_px) -> list[InkFit]:
    """:func:`ink_fit` of each input (N, 40, 40) and its path (N, T, 2)."""
    return [ink_fit(x, p, cover_px) for x, p in zip(inputs, paths)]


def head_features(inputs: np.ndarray, fits: list[InkFit]) -> np.ndarray:
    """(N, 1604) float32: the flattened network inputs and the four ink-fit figures (clipped to
    [0, 20] px, divided by 5; ``uncovered`` as it is)."""
    x = np.asarray(inputs, np.float32).reshape(len(inputs), -1)
    f = np.array([[fi.to_ink, fi.to_path, fi.uncovered, fi.gap] for fi in fits], np.float64).reshape(-1, 4)
    f = np.nan_to_num(f, nan=20.0, posinf=20.0)
    f = np.clip(f, 0.0, 20.0) / np.array([5.0, 5.0, 1.0, 5.0])
    return np.concatenate([x, f.astype(np.float32)], axis=1)


def _conv_pool_relu(x: np.ndarray, w: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M, C, H, W) -> each of M networks' valid convolution with ``w`` (M, O, C, k, k) and
    ``b`` (M, O), 2 x 2 max-pool, ReLU: (N, M, O, (H - k + 1) // 2, (W - k + 1) // 2). A first
    layer's input may have M = 1 (every network reads it)."""
    k = w.shape[-1]
    win = np.lib.stride_tricks.sliding_window_view(x, (k, k), axis=(3, 4))  # (N, M|1, C, H', W', k, k)
    if x.shape[1] == 1:
        y = np.einsum("nchwij,mocij->nmohw", win[:, 0], w, optimize=True)
    else:
        y = np.einsum("nmchwij,mocij->nmohw", win, w, optimize=True)
    y = y + b[None, :, :, None, None]
    n, m, o, hh, ww = y.shape
    y = y[..., : hh // 2 * 2, : ww // 2 * 2].reshape(n, m, o, hh // 2, 2, ww // 2, 2).max(axis=(4, 6))
    return np.maximum(y, 0.0)


@dataclass(frozen=True)
class RefusalHead:
    """A small convolutional network: the 40 x 40 network input and the four ink-fit figures ->
    the probability that the ink is a digit (NumPy, no torch).

    On the input's central 32 x 32 pixels (the digit is 23 px high, centred): conv 1 -> 6
    (5 x 5), max-pool, ReLU; conv 6 -> 12 (5 x 5), max-pool, ReLU (300 features); with the 4
    figures (:func:`head_features`) -> 32, ReLU -> 1, logistic. Several such networks (trained
    with different seeds) may be stacked: the logistic of their mean logit.

    Attributes
    ----------
    params : dict of np.ndarray
        ``c1w`` (6, 1, 5, 5), ``c1b``, ``c2w`` (12, 6, 5, 5), ``c2b``, ``f1w`` (304, 32), ``f1b``,
        ``f2w`` (32, 1), ``f2b``; for M stacked networks each with a first axis of M.
    threshold : float
        A digit whose probability is below this is refused (tuned, see the module notes).
    info : str
        How it was trained and tuned (a JSON text).
    """

    params: dict
    threshold: float
    info: str = "{}"

    @property
    def members(self) -> int:
        """How many networks the head averages (1 for a single network)."""
        return 1 if self.params["c1w"].ndim == 4 else int(self.params["c1w"].shape[0])

    def logit(self, features: np.ndarray) -> np.ndarray:
        """(N,) the members' mean logit for :func:`head_features` rows (N, 1604)."""
        p = {k: v[None] if self.members == 1 else v for k, v in self.params.items()}  # (M, ...)
        f = np.asarray(features, np.float32)
        n, m = len(f), self.members
        x = f[:, None, :1600].reshape(n, 1, 1, 40, 40)[..., CROP, CROP]
        h = _conv_pool_relu(_conv_pool_relu(x, p["c1w"], p["c1b"]), p["c2w"], p["c2b"]).reshape(n, m, -1)
        h = np.concatenate([h, np.broadcast_to(f[:, None, 1600:], (n, m, 4))], axis=2)  # (N, M, 304)
        h = np.maximum(np.einsum("nmk,mkj->nmj", h, p["f1w"]) + p["f1b"][None], 0.0)
        z = np.einsum("nmk,mkj->nmj", h, p["f2w"])[..., 0] + p["f2b"][None, :, 0]
        return z.astype(np.float64).mean(axis=1)

    def probability(self, features: np.ndarray) -> np.ndarray:
        """(N,) probabilities for :func:`head_features` rows (N, 1604): the logistic of the
        members' mean logit."""
        return 1.0 / (1.0 + np.exp(-np.clip(self.logit(features), -50, 50)))

    def save(self, path: Path) -> None:
        arrays: dict[str, np.ndarray] = {k: np.asarray(v, np.float32) for k, v in self.params.items()}
        arrays["threshold"] = np.array(self.threshold, np.float64)
        arrays["info"] = np.array(self.info)
        np.savez_compressed(path, **arrays)  # type: ignore[arg-type]


@lru_cache(maxsize=4)
def load_head(path: Path = HEAD_FILE) -> RefusalHead:
    """The refusal head of ``path`` (default: the shipped one)."""
    from handwriting.errors import ModelError

    try:
        z = np.load(path)
        params = {k: z[k].astype(np.float32) for k in ("c1w", "c1b", "c2w", "c2b", "f1w", "f1b", "f2w", "f2b")}
        return RefusalHead(params, float(z["threshold"]), str(z["info"]))
    except (OSError, KeyError, ValueError) as exc:
        raise ModelError(f"cannot read the refusal head {str(path)!r}: {exc}") from None


def why_not_a_digit(fit: InkFit, settings: RefuseSettings = DEFAULT_REFUSE) -> str | None:
    """Why the ink is no digit (the first threshold it exceeds, in words), or None."""
    s = settings
    checks = (  # (figure, its limit, the words: {v} the figure, {lim} the limit)
        (
            100 * fit.uncovered,
            100 * s.max_uncovered,
            "no digit the network knows covers it: {v:.0f} % of its strokes lie away from "
            "the closest digit's path (a digit: at most {lim:.0f} %)",
        ),
        (
            fit.gap,
            s.max_gap_px,
            "part of it lies {v:.1f} px from the closest digit's path (a digit: at most {lim:g} px of a 23 px digit)",
        ),
        (
            fit.to_path,
            s.max_to_path_px,
            "its strokes lie {v:.1f} px from the closest digit's path on average (a digit: at most {lim:g} px)",
        ),
        (
            fit.to_ink,
            s.max_to_ink_px,
            "the closest digit's path runs {v:.1f} px from its strokes on average (a digit: at most {lim:g} px)",
        ),
    )
    for value, limit, words in checks:
        if value > limit:
            return words.format(v=value, lim=limit)
    return None


def describe(x: np.ndarray) -> str:
    """A few words for what the ink of a network input looks like instead of a digit."""
    import cv2

    mask = (np.asarray(x) >= 0.5).astype(np.uint8)
    n, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    pieces = int(np.count_nonzero(stats[1:, cv2.CC_STAT_AREA] >= 4))
    if pieces >= 6:
        return "scattered specks (noise or texture)"
    contours, hier = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    holes = 0 if hier is None else int(np.count_nonzero(hier[0][:, 3] >= 0))
    if pieces >= 2:
        return f"{pieces} separate shapes"
    if holes >= 1:
        return "a closed shape" if holes == 1 else f"a shape with {holes} loops"
    return "a stroke that is no digit (a letter or a doodle)"


def check_digits(
    inputs: np.ndarray,
    paths: np.ndarray,
    boxes: list[tuple[float, float, float, float]],
    name: str,
    settings: RefuseSettings = DEFAULT_REFUSE,
    head_path: Path | None = None,
) -> list[InkFit]:
    """Refuse the picture unless every digit's ink fits its predicted path.

    Parameters
    ----------
    inputs : (N, 40, 40) network inputs; paths : (N, T, 2) their predicted paths (network px).
    boxes : each digit's ink box in the input image (x0, y0, x1, y1), for the message.
    name : the image's name, for the message.
    head_path : a refusal head file (default: the shipped one).

    Returns
    -------
    list of InkFit, one per digit (when all fit).

    Raises
    ------
    NotADigitError
        One line naming the ink that is no digit, what it looks like and the figure that refused it.
    """
    fits = ink_fits(inputs, paths, settings.cover_px)
    head = load_head(head_path) if head_path is not None else load_head()
    prob = head.probability(head_features(inputs, fits))
    for i, fit in enumerate(fits):
        if prob[i] < head.threshold:
            why = why_not_a_digit(fit, settings) or "its strokes do not read as one of the digits the network knows"
            why = f"{why}; digit score {prob[i]:.2g}, needs {head.threshold:.2g}"
            x0, y0, x1, y1 = boxes[i]
            where = "the ink" if len(fits) == 1 else f"the ink at x = {x0:.0f}-{x1:.0f}, y = {y0:.0f}-{y1:.0f} px"
            raise NotADigitError(
                f"image {name} holds no digit: {where} looks like {describe(inputs[i])}, not a digit ({why}); "
                f"--force writes it anyway"
            )
    return fits
