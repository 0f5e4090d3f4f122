"""Finding the ink of a grey work image, whatever its polarity, and its medial axis.

:func:`find_ink` (polarity, the paper's level by a large median twice, the ink's threshold,
connected components, specks dropped) gives an :class:`Ink`: the soft ink strength, its
components and the ones that make the digit, its stroke width and boxes. The medial axis
(:func:`medial_ridge` of a distance transform) gives the stroke width (:func:`stroke_width`), the pen
path's box, and the points a pen drew along (:func:`medial_axis_points`, on a network input).
:func:`ink_mask` is the kept ink of any image at its own size.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from handwriting.errors import BlankImageError
from handwriting.image_files import _median, decode, to_grey
from handwriting.image_settings import DEFAULT_SETTINGS, ImageSource, Polarity, PreprocessSettings

__all__ = ["Ink", "find_ink", "ink_mask", "mask_box", "medial_ridge", "stroke_width", "medial_axis_points"]

_SQUARE3 = np.ones((3, 3), np.uint8)  # the 3 x 3 structuring element (dilations)


@dataclass
class Ink:
    ink: np.ndarray  # float32 (h, w): ink strength above the paper (>= 0), specks not removed
    level: float  # the ink's full strength on ``ink``'s scale
    threshold: float  # ink where ``ink > threshold``
    labels: np.ndarray  # int32 (h, w): connected components of the thresholded ink (0: paper)
    keep_lut: np.ndarray | None  # bool (n,): the components that make the digit (None: all)
    polarity: Polarity
    width: float = 0.0  # stroke width of the kept ink, work pixels
    bbox: tuple[int, int, int, int] = (0, 0, 0, 0)  # (x0, y0, x1, y1) of the kept ink, work px (exclusive end)
    axis_box: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # of the medial axis' pixel centres
    region: np.ndarray | None = None  # bool (h, w): only ink here (one of touching digits that were cut apart)
    area: int = 0  # kept ink pixels

    def keep(self, y0: int, y1: int, x0: int, x1: int) -> np.ndarray:
        """Kept ink (bool) in a window."""
        lab = self.labels[y0:y1, x0:x1]
        out = lab > 0 if self.keep_lut is None else self.keep_lut[lab]
        if self.region is not None:
            out &= self.region[y0:y1, x0:x1]
        return out

    def soft(self, y0: int, y1: int, x0: int, x1: int) -> np.ndarray:
        """Ink strength in [0, 1] (1 at the ink's core) in a window; other components removed."""
        soft = self.ink[y0:y1, x0:x1] * np.float32(1.0 / self.level)
        _at_most_one(soft)
        if self.keep_lut is not None or self.region is not None:
            near = cv2.dilate(self.keep(y0, y1, x0, x1).astype(np.uint8), _SQUARE3)
            soft *= near
        return soft

    def select(self, keep_lut: np.ndarray | None, region: np.ndarray | None = None) -> Ink:
        """The same ink restricted to the components in ``keep_lut`` (and to ``region``), measured."""
        out = Ink(self.ink, self.level, self.threshold, self.labels, keep_lut, self.polarity, region=region)
        h, w = self.labels.shape
        keep = out.keep(0, h, 0, w)
        x0, y0, x1, y1 = mask_box(keep)
        out.bbox = (x0, y0, x1, y1)
        out.area = int(np.count_nonzero(keep[y0:y1, x0:x1]))
        out.width, (rx0, ry0, rx1, ry1) = _medial(keep[y0:y1, x0:x1])
        out.axis_box = (x0 + rx0, y0 + ry0, x0 + rx1, y0 + ry1)
        return out


def _at_most_one(a: np.ndarray) -> np.ndarray:
    """``np.minimum(a, 1, out=a)`` for finite float32 ``a``, by OpenCV's truncation (~4x faster)."""
    cv2.threshold(a, 1.0, 1.0, cv2.THRESH_TRUNC, dst=a)
    return a


def mask_box(mask: np.ndarray) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1), exclusive ends, of the True pixels of a bool (h, w) array (at least one)."""
    x, y, bw, bh = cv2.boundingRect(mask.view(np.uint8))
    if bw == 0:
        raise ValueError("no ink to box")
    return x, y, x + bw, y + bh


def _odd(n: float) -> int:
    k = max(3, int(round(n)))
    return k if k % 2 else k + 1


def _border(a: np.ndarray) -> np.ndarray:
    h, w = a.shape
    b = max(1, round(0.03 * min(h, w)))
    return np.concatenate([a[:b].ravel(), a[-b:].ravel(), a[b:-b, :b].ravel(), a[b:-b, -b:].ravel()])


def _shrink(a: np.ndarray, limit: int = 96) -> np.ndarray:
    """Area-average by powers of two until the longer side is at most ``limit``."""
    while max(a.shape) > limit and min(a.shape) >= 8:
        h, w = a.shape
        a = cv2.resize(a[: h // 2 * 2, : w // 2 * 2], (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    return a


def _median_background(small: np.ndarray, exclude: np.ndarray | None = None, frac: float = 0.6) -> np.ndarray:
    """The paper's level, slowly varying (uneven light): a median filter over ``frac`` of the image.

    The median ignores the ink as long as ink covers less than half of the window, which holds
    for thin handwriting and follows lighting gradients. Pixels in ``exclude`` (ink found
    earlier) are replaced by a 0 / 1 checkerboard, which leaves the median of the remaining
    pixels: so the boldest digits do not pull the paper level up.
    """
    k = min(_odd(frac * max(small.shape)), 255)
    u8 = cv2.convertScaleAbs(small, alpha=255.0)
    if exclude is not None:
        u8[exclude] = _checkerboard(small.shape)[exclude]
    return _median_blur(u8, k).astype(np.float32) * np.float32(1.0 / 255.0)


@functools.lru_cache(maxsize=8)
def _checkerboard(shape: tuple[int, int]) -> np.ndarray:
    """uint8 (h, w): 0 where row + column is even, else 255 (read-only, cached per shape)."""
    yy, xx = np.indices(shape)
    board = np.where((yy + xx) % 2 == 0, 0, 255).astype(np.uint8)
    board.flags.writeable = False
    return board


def _median_blur(u8: np.ndarray, k: int) -> np.ndarray:
    """``cv2.medianBlur(u8, k)`` bit for bit, skipping the filter where it is known in advance.

    The median of a window in which one level fills more than half of the pixels is that level.
    Clean pages (a scan, a drawn or synthetic page) have one paper level that does so in every
    window: counting it per window (a box filter over the same replicated border as the
    median's) is several times cheaper than the median itself. Otherwise (noisy photos, a
    small digit that fills much of its window) the filter runs.
    """
    level = int(u8[0, 0])  # on a clean page a corner is paper
    same = np.equal(u8, level).view(np.uint8)
    h, w = u8.shape
    y0, x0 = (h - k) // 2, (w - k) // 2
    if y0 >= 0 and x0 >= 0 and int(same[y0 : y0 + k, x0 : x0 + k].sum()) <= k * k // 2:
        return cv2.medianBlur(u8, k)  # not even the middle window (inside the image) qualifies
    count = cv2.boxFilter(same, cv2.CV_32S, (k, k), normalize=False, borderType=cv2.BORDER_REPLICATE)
    if int(count.min()) > k * k // 2:  # more than half of every window's k * k pixels
        return np.full_like(u8, level)
    return cv2.medianBlur(u8, k)


def medial_ridge(dt: np.ndarray, tol: float = 0.5, prune: float = 0.4) -> tuple[np.ndarray, float]:
    """Medial-axis pixels of a distance transform: within ``tol`` of their 3 x 3 maximum.

    Returns the ridge mask and the median distance on it (about half the stroke width + 0.5).
    Ridge pixels closer to the edge than ``prune`` times that median (noise spurs) are dropped.
    """
    mx = cv2.dilate(dt, _SQUARE3)
    ridge = (dt > 0) & (dt >= mx - tol)
    vals = dt[ridge]
    if vals.size == 0:
        return ridge, 0.0
    med = _median(vals)
    return ridge & (dt >= prune * med), med


def medial_axis_points(
    image: np.ndarray, *, threshold: float = 0.5, upsample: int = 4, grid_px: float = 0.5
) -> np.ndarray:
    """Points along the medial axis of the ink of a network input (where a pen drew it).

    Parameters
    ----------
    image : np.ndarray, shape (H, W), float in [0, 1]
        White ink on black (the output of :func:`handwriting.images.preprocess`).
    threshold : float
        Ink where the (bilinearly upsampled) image is at least this bright.
    upsample : int >= 1
        The medial axis is found on a grid this many times finer than the image.
    grid_px : float > 0
        At most one point per ``grid_px`` x ``grid_px`` cell (image pixels), the first in
        row-major order, so that thick and thin strokes give points at similar spacing.

    Returns
    -------
    np.ndarray, shape (K, 2), float32
        (x, y) in image pixels (pixel (r, c) has its centre at (c + 0.5, r + 0.5)); K = 0 when
        there is no ink. On the synthetic human digits the true pen path lies 0.33 px from these
        points on average, and they lie 0.23 px from the path.
    """
    x = np.asarray(image, dtype=np.float32)
    if x.ndim != 2:
        raise ValueError(f"medial_axis_points needs a 2-D image, got shape {x.shape}")
    if upsample < 1 or grid_px <= 0:
        raise ValueError(f"upsample must be >= 1 and grid_px > 0, got {upsample}, {grid_px}")
    h, w = x.shape
    up = cv2.resize(x, (w * upsample, h * upsample), interpolation=cv2.INTER_LINEAR) if upsample > 1 else x
    mask = up >= threshold
    if not mask.any():
        return np.zeros((0, 2), dtype=np.float32)
    r, c = np.nonzero(_mask_ridge(mask)[0])
    pts = np.stack([(c + 0.5) / upsample, (r + 0.5) / upsample], axis=1)
    _, first = np.unique(np.floor(pts / grid_px).astype(np.int64), axis=0, return_index=True)
    return pts[np.sort(first)].astype(np.float32)


def _width_from_dt(med_ridge: float) -> float:
    """Stroke width (pixels) from the median distance-transform value on the medial axis.

    On a binary stroke of width w the medial pixels lie about w / 2 + 1/2 from the nearest
    background pixel centre.
    """
    return max(1.0, 2.0 * med_ridge - 1.0)


def stroke_width(mask: np.ndarray) -> float:
    """Estimate the stroke width of binary ink.

    Parameters
    ----------
    mask : np.ndarray, shape (H, W), bool
        Ink pixels.

    Returns
    -------
    float
        Typical stroke width in pixels (from the median distance-transform value along the
        ink's medial axis); 0.0 when there is no ink.
    """
    m = np.asarray(mask, dtype=bool)
    if not m.any():
        return 0.0
    return _medial(m)[0]


def _mask_ridge(mask: np.ndarray) -> tuple[np.ndarray, float]:
    """:func:`medial_ridge` of the distance transform of binary ``mask`` (zero-padded, so ink at the
    border ends there): the ridge mask, same shape as ``mask``, and its median distance."""
    padded = cv2.copyMakeBorder(mask.view(np.uint8), 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
    dt = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_5)
    ridge, med = medial_ridge(dt)
    return ridge[1:-1, 1:-1], med


def _medial(mask: np.ndarray) -> tuple[float, tuple[float, float, float, float]]:
    """Stroke width and the box (x0, y0, x1, y1) of the medial axis' pixel centres of ``mask``."""
    ridge, med = _mask_ridge(mask)
    x0, y0, x1, y1 = mask_box(ridge)
    box = (x0 + 0.5, y0 + 0.5, x1 - 0.5, y1 - 0.5)
    return _width_from_dt(med), box


def find_ink(g: np.ndarray, s: PreprocessSettings, name: str) -> Ink:
    """The ink of grey work image ``g`` (see the module notes).

    Its temporaries are fresh arrays: glibc hands the blocks freed by one step to the next, so
    the working set stays small (a pool of per-thread buffers, tried, was 5-8 % slower beside the
    network; see docs/results.md, issue 13, I2)."""
    h, w = g.shape
    sigma = 0.8 if max(h, w) >= 96 else 0.5
    gs = cv2.GaussianBlur(g, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
    small = _shrink(gs)

    # Polarity: which way does the ink stand out from the (median-estimated) paper?
    r = small - _median_background(small)
    light, dark = float(r.max()), float(-r.min())
    if abs(light - dark) <= 0.25 * max(light, dark):
        is_light = float(np.median(_border(small))) < 0.5  # a dark page: light ink
    else:
        is_light = light > dark
    if not is_light:
        r = -r
    # The paper's level again, without the ink found so far (bold digits cover much of the
    # median's window); then the ink's strength above it (ink = high).
    f = small if is_light else 1.0 - small
    paper = f - r
    found = r > max(0.5 * float(r.max()), 0.5 * s.min_contrast)
    if found.any():
        rough = cv2.dilate(found.astype(np.uint8), _SQUARE3)
        k = min(_odd(0.5 * max(f.shape)), 255)
        share = cv2.blur(rough.astype(np.float32), (k, k), borderType=cv2.BORDER_REPLICATE)
        again = _median_background(f, rough.astype(bool), frac=0.5)
        # Only where the window still holds enough paper, and only ever lowering the estimate.
        paper = np.where(share < 0.5, np.minimum(paper, again), paper)
    if not is_light:
        paper = 1.0 - paper
    bg = cv2.resize(paper, (w, h), interpolation=cv2.INTER_LINEAR) if paper.shape != gs.shape else paper
    # (written over ``bg``, a fresh array: an image-sized block fewer to allocate)
    ink = cv2.subtract(gs, bg, dst=bg) if is_light else cv2.subtract(bg, gs, dst=bg)
    cv2.threshold(ink, 0.0, 0.0, cv2.THRESH_TOZERO, dst=ink)
    level = float(ink.max())
    if level < s.min_contrast:
        raise BlankImageError(
            f"image {name} is blank: no ink stands out from the paper (contrast {level:.2f}, needs {s.min_contrast:g})"
        )
    u8 = cv2.convertScaleAbs(ink, alpha=255.0 / level)
    otsu, _ = cv2.threshold(u8, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    t8 = int(np.clip(otsu, 0.3 * 255, 0.6 * 255))
    _, mask = cv2.threshold(u8, t8, 1, cv2.THRESH_BINARY, dst=u8)

    # (connectedComponents + bincount is several times faster than ...WithStats here)
    n, labels = cv2.connectedComponents(mask, connectivity=8, ltype=cv2.CV_32S)
    if n <= 1:
        raise BlankImageError(f"image {name} holds no ink")
    areas = np.bincount(labels[mask.view(bool)], minlength=n)[1:]  # the ink's labels only: 5x faster, same counts
    biggest = 1 + int(np.argmax(areas))
    bx0, by0, bx1, by1 = mask_box(labels == biggest)
    bw, bh = bx1 - bx0, by1 - by0
    if max(bw, bh) < max(3.0, 0.02 * max(h, w)):
        raise BlankImageError(f"image {name} holds only specks of ink (largest {bw} x {bh} px of {w} x {h}), no digit")
    kept = areas >= max(2.0, s.speck_fraction * float(areas[biggest - 1]))
    out = Ink(ink, level, t8 / 255.0 * level, labels, None, "light-on-dark" if is_light else "dark-on-light")
    return out.select(None if kept.all() else np.concatenate([[False], kept]))


def ink_mask(image: ImageSource, *, settings: PreprocessSettings | None = None) -> np.ndarray:
    """The ink of an image, whatever its polarity, at the image's own size.

    Parameters
    ----------
    image : str, os.PathLike, np.ndarray or PIL.Image.Image
        See :func:`handwriting.image_files.read_image`.
    settings : PreprocessSettings, optional
        ``min_contrast`` and ``speck_fraction`` apply (no downscaling here).

    Returns
    -------
    np.ndarray, shape (H, W), bool
        True on ink (specks dropped): dark strokes on light paper or light strokes on dark.

    Raises
    ------
    BlankImageError
        No ink stands out from the paper; and every error of :func:`handwriting.image_files.read_image`.
    """
    s = settings or DEFAULT_SETTINGS
    dec = decode(image, s, None)
    grey, _ = to_grey(dec, s, None)
    ink = find_ink(grey, s, dec.name)
    h, w = grey.shape
    return ink.keep(0, h, 0, w)
