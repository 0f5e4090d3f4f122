"""Synthetic single-stroke digits (s-MNIST): shapes, timing, rasterising, affine jitter.

Pure array functions; the dataset files are built on top of them in :mod:`handwriting.datasets`.

The generator follows the authors' MATLAB ``digit_generator`` (see ``REFERENCE.md``,
"Synthetic digits"):

1. :func:`control_points`: a digit 0-9 as a chain of points along line segments and
   elliptic arcs, in *digit units* (height 4, width 2, **y up**), centred on the bounding box
   of its points. Every shape parameter is varied by ``U``, a uniform draw in [-1, 1].
2. :func:`interpolate_stroke`: shape-preserving (pchip) interpolation over the normalised chord
   length, sampled with a minimum-jerk timing at 301 instants (tau = 3 s, dt = 0.01 s).
3. :func:`units_to_pixels`: ``x = 20 + u_x * 40 / 7``, ``y = 20 - u_y * 40 / 7`` in the 40 x 40
   image frame (x right, y down, pixel (r, c) centred at (c + 0.5, r + 0.5)).
4. :func:`render_trajectories`: a pixel is ink (1) when its centre lies within ``width`` px of
   the polyline through the samples (the stroke is ``2 * width`` px across); background 0.
5. :func:`gaussian_filter` (MATLAB ``imgaussfilt``: kernel radius ``ceil(2 sigma)``, replicate
   border), optional :func:`salt_and_pepper` on the foreground pixels (the paper's text).
6. One :func:`random_affine` about the image centre, applied to the image
   (:func:`warp_images`, bilinear, zero fill; MATLAB ``imwarp``) and to the trajectory
   (:func:`apply_affine`) alike.

Randomness: every sample draws from its own :class:`numpy.random.SeedSequence`; its children
0, 1, 2 feed the shape, the style (width jitter and affine) and the salt-and-pepper noise, so
switching an option off never changes the other draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import cv2
import numpy as np

from handwriting.errors import DatasetError

__all__ = [
    "IMAGE_SIZE",
    "N_SAMPLES",
    "HEIGHT",
    "WIDTH",
    "PX_PER_UNIT",
    "DigitStyle",
    "control_points",
    "minimum_jerk",
    "chord_parameter",
    "interpolate_stroke",
    "interpolate_strokes",
    "units_to_pixels",
    "digit_trajectory",
    "random_affine",
    "apply_affine",
    "apply_affine_batch",
    "warp_images",
    "render_trajectories",
    "render_trajectory",
    "render_variable_width",
    "gaussian_filter",
    "salt_and_pepper",
    "child_seed",
    "digit_samples",
    "digit_sample",
]

IMAGE_SIZE = 40
"""Side of the square image in pixels."""
N_SAMPLES = 301
"""Samples per trajectory (tau = 3 s at dt = 0.01 s)."""
HEIGHT = 4.0
"""Nominal digit height in digit units."""
WIDTH = 2.0
"""Nominal digit width in digit units."""
PX_PER_UNIT = IMAGE_SIZE / 7.0
"""Pixels per digit unit (about 5.7)."""

_DEG = math.pi / 180.0


# --------------------------------------------------------------------------------------------
# Style
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DigitStyle:
    """Options of the image generator (defaults: the authors' code).

    Attributes
    ----------
    width : float
        Ink radius in px: a pixel is ink when its centre is within ``width`` of the path
        (the stroke is ``2 * width`` px across). Authors: 1.0.
    width_jitter : float
        Per-sample width ``width + width_jitter * U`` (the first generator version: 0.5).
        Must be below ``width``. Authors: 0.
    sigma : float
        Standard deviation in px of the Gaussian filter after rasterising (0: none).
        Authors: 0.1 (practically no blur); their first version: 0.5.
    salt_pepper : float
        Fraction of foreground pixels (value >= 0.5 after the filter) set to 0 or 1 at random,
        half each (the paper's text; absent from the authors' code). Default 0.
    affine : bool
        Apply one random affine transform to image and trajectory alike (default on).
    antialias : bool
        Ink with a 1 px linear coverage ramp at the stroke edge instead of a hard 0/1 edge.
    """

    width: float = 1.0
    width_jitter: float = 0.0
    sigma: float = 0.1
    salt_pepper: float = 0.0
    affine: bool = True
    antialias: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.width) and 0.0 < self.width <= 10.0):
            raise DatasetError(f"DigitStyle.width must be in (0, 10] px, got {self.width!r}")
        if not (math.isfinite(self.width_jitter) and 0.0 <= self.width_jitter < self.width):
            raise DatasetError(
                f"DigitStyle.width_jitter must be in [0, width={self.width}), got {self.width_jitter!r}"
            )
        if not (math.isfinite(self.sigma) and 0.0 <= self.sigma <= 10.0):
            raise DatasetError(f"DigitStyle.sigma must be in [0, 10] px, got {self.sigma!r}")
        if not (math.isfinite(self.salt_pepper) and 0.0 <= self.salt_pepper <= 1.0):
            raise DatasetError(f"DigitStyle.salt_pepper must be in [0, 1], got {self.salt_pepper!r}")


# --------------------------------------------------------------------------------------------
# Shapes (digit units, y up)
# --------------------------------------------------------------------------------------------


class _Pen:
    """Accumulates control points: lines as two halves, elliptic arcs as ``d`` points."""

    def __init__(self) -> None:
        self.pts: list[tuple[float, float]] = [(0.0, 0.0)]

    @property
    def here(self) -> tuple[float, float]:
        return self.pts[-1]

    def line(self, length: float, angle: float) -> None:
        """A line of ``length`` at ``angle`` (rad, counter-clockwise from +x), midpoint included."""
        dx, dy = 0.5 * length * math.cos(angle), 0.5 * length * math.sin(angle)
        for _ in range(2):
            x, y = self.here
            self.pts.append((x + dx, y + dy))

    def arc(self, rx: float, ry: float, start: float, sweep: float, d: int,
            centre_offset: tuple[float, float] | None = None) -> None:
        """Points at angles ``start - sweep * i / d``, i = 1..d, on an ellipse (rx, ry).

        A positive ``sweep`` turns clockwise. The centre is ``here - (rx cos start, ry sin start)``
        (the arc starts at the current point) unless ``centre_offset`` (relative to the current
        point) is given.
        """
        x0, y0 = self.here
        if centre_offset is None:
            cx, cy = x0 - rx * math.cos(start), y0 - ry * math.sin(start)
        else:
            cx, cy = x0 + centre_offset[0], y0 + centre_offset[1]
        for i in range(1, d + 1):
            a = start - sweep * i / d
            self.pts.append((cx + rx * math.cos(a), cy + ry * math.sin(a)))

    def array(self) -> np.ndarray:
        return np.asarray(self.pts, dtype=np.float64)


def _digit0(u) -> np.ndarray:
    rx = WIDTH / 2 + 0.2 * u()
    ry = HEIGHT / 2 + 0.1 * u()
    th = np.linspace(0.0, 2.0 * math.pi, 17)
    return np.stack([rx * np.cos(th), ry * np.sin(th)], axis=1)


def _digit1(u) -> np.ndarray:
    stem = HEIGHT + 0.3 * u()
    lead = HEIGHT / 2 + 0.1 * u()
    a_stem = -90 * _DEG + 5 * _DEG * u()
    a_lead = 58 * _DEG + 10 * _DEG * u()
    pen = _Pen()
    pen.line(lead, a_lead)
    pen.line(stem, a_stem)
    return pen.array()


def _digit2(u) -> np.ndarray:
    rx = WIDTH / 2 + 0.1 * u()
    ry = WIDTH / 2 + 0.1 * u()
    base = WIDTH + 0.3 * u()
    hyp = math.hypot(HEIGHT - ry, rx)
    diag = min(HEIGHT - ry + 0.1 * u(), hyp)
    # Direction of the diagonal: leaves the arc tangentially toward the bottom left.
    a_diag = -(1.5 * math.pi - math.atan((HEIGHT - ry) / rx) - math.asin(diag / hyp))
    start = 160 * _DEG + 10 * _DEG * u()
    sweep = math.pi - (a_diag + math.pi / 2) - (math.pi - start)
    a_base = 5 * _DEG * u()
    pen = _Pen()
    pen.arc(rx, ry, start, sweep, 9)
    pen.line(diag, a_diag)
    pen.line(base, a_base)
    return pen.array()


def _digit3(u) -> np.ndarray:
    start1 = 160 * _DEG + 10 * _DEG * u()
    sweep1 = 250 * _DEG + 20 * _DEG * u()
    r1x = WIDTH / 2 + 0.1 * u()
    r1y = WIDTH / 2 + 0.1 * u()
    start2 = 90 * _DEG + 10 * _DEG * u()
    sweep2 = 250 * _DEG + 0.1 * u()  # the authors' code varies it by 0.1 rad (about 5.7 deg)
    r2x = WIDTH / 2 + 0.1 * u()
    r2y = WIDTH / 2 + 0.1 * u()
    pen = _Pen()
    pen.arc(r1x, r1y, start1, sweep1, 8)
    pen.arc(r2x, r2y, start2, sweep2, 8)
    return pen.array()


def _digit4(u) -> np.ndarray:
    bar = WIDTH + 0.1 * u()
    a_bar = 180 * _DEG + 5 * _DEG * u()
    a_diag = math.atan(HEIGHT / WIDTH) + 3 * _DEG * u()
    diag = (2.0 / 3.0) * HEIGHT / abs(math.sin(a_diag)) + 0.1 * u()
    a_stem = -90 * _DEG + 3 * _DEG * u()
    stem = HEIGHT + 0.3 * u()
    pen = _Pen()
    pen.line(bar, a_bar)
    pen.line(diag, a_diag)
    pen.line(stem, a_stem)
    return pen.array()


def _digit5(u) -> np.ndarray:
    top = WIDTH + 0.1 * u()
    rx = WIDTH / 2 + 0.1 * u()
    ry = WIDTH / 2 + 0.1 * u()
    down = HEIGHT - 2 * ry + 0.1 * u()
    short = rx + 0.1 * u()
    a_top = -180 * _DEG + 10 * _DEG * u()
    a_down = -90 * _DEG + 5 * _DEG * u()
    a_short = 5 * _DEG * u()
    sweep = 240 * _DEG + 12 * _DEG * u()
    pen = _Pen()
    pen.line(top, a_top)
    pen.line(down, a_down)
    pen.line(short, a_short)
    pen.arc(rx, ry, 90 * _DEG, sweep, 9)
    return pen.array()


def _digit6(u) -> np.ndarray:
    r1x = WIDTH / 2 + 0.1 * u()
    r1y = HEIGHT / 2 + 0.1 * u()
    r2x = WIDTH / 2 + 0.1 * u()
    r2y = WIDTH / 2 + 0.1 * u()
    start = 50 * _DEG + 10 * _DEG * u()
    end = 180 * _DEG + 10 * _DEG * u()
    pen = _Pen()
    pen.arc(r1x, r1y, start, -(end - start), 8)  # counter-clockwise: the back of the 6
    # The loop (authors' geometry): centre (r2x, -r2y) from the end of the back, a full
    # counter-clockwise turn from 180 deg, so the pen first runs on down the left side.
    pen.arc(r2x, r2y, math.pi, -2.0 * math.pi, 16, centre_offset=(r2x, -r2y))
    return pen.array()


def _digit7(u) -> np.ndarray:
    top = WIDTH + 0.1 * u()
    a_diag = -90 * _DEG - math.atan(WIDTH / HEIGHT) + 5 * _DEG * u()
    a_top = 10 * _DEG * u()
    diag = HEIGHT / abs(math.sin(a_diag)) + 0.2 * u()
    pen = _Pen()
    pen.line(top, a_top)
    pen.line(diag, a_diag)
    return pen.array()


def _digit8(u) -> np.ndarray:
    r1x = WIDTH / 2 + 0.1 * u()
    r1y = HEIGHT / 4 + 0.1 * u()
    r2x = WIDTH / 2 + 0.1 * u()
    r2y = HEIGHT / 4 + 0.1 * u()
    c1x = 0.1 * u()
    c2x = 0.1 * u()
    k = np.arange(17) * (2.0 * math.pi / 16)
    th1 = -0.5 * math.pi + k  # from the waist counter-clockwise round the upper loop
    th2 = 0.5 * math.pi - k  # then clockwise round the lower loop
    upper = np.stack([c1x + r1x * np.cos(th1), r1y + r1y * np.sin(th1)], axis=1)
    lower = np.stack([c2x + r2x * np.cos(th2), -r2y + r2y * np.sin(th2)], axis=1)
    # The authors' code also keeps the lower loop's first point (c2x, 0), a hair from the upper
    # loop's last point (c1x, 0). When c2x < c1x that tiny step runs backwards: a hook with
    # two stops at the waist that no 25-basis DMP follows (up to 1.4 px off, against 0.4 px
    # without it). Both loops share the upper loop's waist point instead.
    return np.concatenate([upper, lower[1:]])


def _digit9(u) -> np.ndarray:
    r1x = WIDTH / 2 + 0.1 * u()
    r1y = WIDTH / 2 + 0.1 * u()
    r2x = WIDTH / 2 + 0.1 * u()
    r2y = HEIGHT / 2 + 0.1 * u()
    sweep = 130 * _DEG + 10 * _DEG * u()
    pen = _Pen()
    pen.arc(r1x, r1y, 0.0, 2.0 * math.pi, 16)  # the head: clockwise from its rightmost point
    # The tail (authors' geometry): centre (-r2x, -r1y) from the rightmost point, so the pen
    # runs down the right side before it curls to the left.
    pen.arc(r2x, r2y, 0.0, sweep, 9, centre_offset=(-r2x, -r1y))
    return pen.array()


_SHAPES = (_digit0, _digit1, _digit2, _digit3, _digit4, _digit5, _digit6, _digit7, _digit8, _digit9)


def _check_digit(digit) -> int:
    if isinstance(digit, (bool, np.bool_)) or not isinstance(digit, (int, np.integer)) or not 0 <= digit <= 9:
        raise DatasetError(f"digit must be an integer 0-9, got {digit!r}")
    return int(digit)


def control_points(digit: int, rng: np.random.Generator) -> np.ndarray:
    """Control points of one random instance of ``digit``.

    Parameters
    ----------
    digit : int
        0-9.
    rng : numpy.random.Generator
        Source of the uniform draws (a fixed number per digit, in a fixed order).

    Returns
    -------
    (K, 2) float64 array in digit units (y up), centred on the bounding box of the points;
    the pen visits them in order. K is fixed per digit (17, 5, 14, 17, 7, 16, 25, 5, 33, 26).
    """
    d = _check_digit(digit)
    pts = _SHAPES[d](lambda: float(rng.uniform(-1.0, 1.0)))
    return pts - 0.5 * (pts.min(axis=0) + pts.max(axis=0))


# --------------------------------------------------------------------------------------------
# Timing and interpolation
# --------------------------------------------------------------------------------------------


def minimum_jerk(n_samples: int = N_SAMPLES) -> np.ndarray:
    """Minimum-jerk progress ``s = 10 t^3 - 15 t^4 + 6 t^5`` at ``n_samples`` equal time steps.

    Returns
    -------
    (n_samples,) array rising from 0 to 1 with zero velocity and acceleration at both ends
    (read-only; cached).
    """
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) or n_samples < 2:
        raise DatasetError(f"n_samples must be an integer >= 2, got {n_samples!r}")
    return _minimum_jerk(int(n_samples))


@lru_cache(maxsize=8)
def _minimum_jerk(n: int) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)
    s = t**3 * (10.0 + t * (-15.0 + 6.0 * t))
    s.setflags(write=False)
    return s


def chord_parameter(points: np.ndarray) -> np.ndarray:
    """Cumulative chord length of ``points`` (K, 2), normalised to run from 0 to 1: (K,)."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    q = np.concatenate([[0.0], np.cumsum(seg)])
    if q[-1] <= 0.0:
        raise DatasetError("a stroke needs at least two distinct points")
    return q / q[-1]


def _pchip_slopes(h: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Fritsch-Carlson derivatives at the knots, batched: h, m (B, K-1, D) -> (B, K, D).

    Interior: weighted harmonic mean of the neighbouring secants (0 at a change of sign or a
    flat secant); ends: the shape-preserving three-point formula (as MATLAB's and SciPy's pchip).
    """
    b, k1, dim = m.shape
    if k1 == 1:
        return np.concatenate([m, m], axis=1)
    d = np.zeros((b, k1 + 1, dim))
    m0, m1 = m[:, :-1], m[:, 1:]
    h0, h1 = h[:, :-1], h[:, 1:]
    w1 = 2.0 * h1 + h0
    w2 = h1 + 2.0 * h0
    flat = (np.sign(m0) != np.sign(m1)) | (m0 == 0) | (m1 == 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        whmean = (w1 / m0 + w2 / m1) / (w1 + w2)
        d[:, 1:-1] = np.where(flat, 0.0, 1.0 / whmean)

    def edge(ha, hb, ma, mb):
        e = ((2.0 * ha + hb) * ma - ha * mb) / (ha + hb)
        e = np.where(np.sign(e) != np.sign(ma), 0.0, e)
        return np.where((np.sign(ma) != np.sign(mb)) & (np.abs(e) > 3.0 * np.abs(ma)), 3.0 * ma, e)

    d[:, 0] = edge(h[:, 0], h[:, 1], m[:, 0], m[:, 1])
    d[:, -1] = edge(h[:, -1], h[:, -2], m[:, -1], m[:, -2])
    return d


def _pchip_eval(q: np.ndarray, y: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Piecewise cubic Hermite interpolation, batched: knots q (B, K), values y (B, K, D),
    evaluated at s (T,) -> (B, T, D)."""
    bsz, k, dim = y.shape
    h = np.diff(q, axis=1)[..., None]  # (B, K-1, 1)
    m = np.diff(y, axis=1) / h
    d = _pchip_slopes(np.broadcast_to(h, m.shape), m)  # (B, K, D), per unit of q
    # Per interval: start, 1 / length, and the cubic in the local coordinate t in [0, 1].
    y0, y1, d0, d1 = y[:, :-1], y[:, 1:], h * d[:, :-1], h * d[:, 1:]
    coef = np.concatenate(
        [q[:, :-1, None], 1.0 / h, y0, d0, 3.0 * (y1 - y0) - 2.0 * d0 - d1, 2.0 * (y0 - y1) + d0 + d1], axis=2
    ).reshape(bsz * (k - 1), 2 + 4 * dim)
    idx = np.minimum((s[None, :, None] >= q[:, None, 1:]).sum(axis=-1), k - 2)  # (B, T)
    c = coef[idx + (k - 1) * np.arange(bsz)[:, None]]  # (B, T, 2 + 4 D)
    t = ((s[None, :] - c[..., 0]) * c[..., 1])[..., None]
    c0, c1, c2, c3 = (c[..., 2 + j * dim : 2 + (j + 1) * dim] for j in range(4))
    return c0 + t * (c1 + t * (c2 + t * c3))


def interpolate_strokes(points: Sequence[np.ndarray], n_samples: int = N_SAMPLES) -> np.ndarray:
    """Pchip through each set of control points over its normalised chord length, sampled at
    minimum-jerk progress (vectorised over strokes with the same number of points).

    Parameters
    ----------
    points : B arrays of shape (K_i, 2)
        Control points in visiting order (any units). Consecutive duplicates are dropped.
    n_samples : int
        Number of equally timed samples.

    Returns
    -------
    (B, n_samples, 2) float64 array in the units of the points; each stroke's first and last
    samples are its first and last points.
    """
    s = minimum_jerk(n_samples)
    out = np.empty((len(points), len(s), 2))
    groups: dict[int, list[np.ndarray]] = {}
    where: dict[int, list[int]] = {}
    for i, pts in enumerate(points):
        p = np.asarray(pts, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2:
            raise DatasetError(f"expected (K >= 2, 2) control points, got shape {p.shape}")
        groups.setdefault(len(p), []).append(p)
        where.setdefault(len(p), []).append(i)
    for k, plist in groups.items():
        pts = np.stack(plist)  # (G, K, 2)
        idx = np.asarray(where[k])
        if not np.all(np.isfinite(pts)):
            raise DatasetError("control points must be finite")
        seg = np.linalg.norm(np.diff(pts, axis=1), axis=2)  # (G, K-1)
        dup = (seg <= 1e-12).any(axis=1)
        for j in np.nonzero(dup)[0]:  # rare: drop consecutive duplicates, one stroke at a time
            p = pts[j][np.concatenate([[True], seg[j] > 1e-12])]
            if len(p) < 2:
                raise DatasetError("a stroke needs at least two distinct points")
            out[idx[j]] = interpolate_strokes([p], n_samples)[0]
        ok = ~dup
        if ok.any():
            pts, seg = pts[ok], seg[ok]
            q = np.concatenate([np.zeros((len(pts), 1)), np.cumsum(seg, axis=1)], axis=1)
            q /= q[:, -1:]
            res = _pchip_eval(q, pts, s)
            res[:, 0], res[:, -1] = pts[:, 0], pts[:, -1]
            out[idx[ok]] = res
    return out


def interpolate_stroke(points: np.ndarray, n_samples: int = N_SAMPLES) -> np.ndarray:
    """One stroke: (K, 2) control points -> (n_samples, 2); see :func:`interpolate_strokes`."""
    return interpolate_strokes([points], n_samples)[0]


def units_to_pixels(points: np.ndarray, size: int = IMAGE_SIZE) -> np.ndarray:
    """Digit units (y up, centred) to image pixels (x right, y down): (..., 2) -> (..., 2).

    ``x = size/2 + u_x * size / 7``, ``y = size/2 - u_y * size / 7``.
    """
    p = np.asarray(points, dtype=np.float64)
    scale = size / 7.0
    return np.stack([size / 2 + p[..., 0] * scale, size / 2 - p[..., 1] * scale], axis=-1)


def digit_trajectory(digit: int, rng: np.random.Generator, *, n_samples: int = N_SAMPLES) -> np.ndarray:
    """One random instance of ``digit`` as a timed pen path in image pixels (no affine).

    Returns
    -------
    (n_samples, 2) float64 array, pixel coordinates (x right, y down) in the 40 x 40 frame,
    sampled at ``t_k = k * 3 s / (n_samples - 1)``.
    """
    return units_to_pixels(interpolate_stroke(control_points(digit, rng), n_samples))


# --------------------------------------------------------------------------------------------
# Affine jitter
# --------------------------------------------------------------------------------------------


def random_affine(rng: np.random.Generator, *, size: int = IMAGE_SIZE) -> np.ndarray:
    """A random affine map of image pixels about the image centre (the authors' ranges).

    Rotation ``U * 8`` deg, translation ``U * 3`` px in x and in y, scale ``1 + 0.1 U`` per axis,
    shear ``0.1 U`` (``y += shear * x``); applied in the order shear, scale, rotation,
    translation. Six uniform draws, in that order: angle, tx, ty, sx, sy, shear.

    Returns
    -------
    (2, 3) float64 array ``A``: a pixel point ``p`` (x, y) maps to ``A[:, :2] @ p + A[:, 2]``.
    """
    theta, tx, ty, sx, sy, sh = rng.uniform(-1.0, 1.0, size=6)
    theta *= 8.0 * _DEG
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    scale = np.diag([1.0 + 0.1 * sx, 1.0 + 0.1 * sy])
    shear = np.array([[1.0, 0.0], [0.1 * sh, 1.0]])
    lin = rot @ scale @ shear
    centre = np.array([size / 2.0, size / 2.0])
    t = centre + 3.0 * np.array([tx, ty]) - lin @ centre
    return np.concatenate([lin, t[:, None]], axis=1)


def apply_affine(A: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Map points ``pts`` (..., 2) through the (2, 3) affine ``A``: ``A[:, :2] @ p + A[:, 2]``."""
    A = np.asarray(A, dtype=np.float64)
    if A.shape != (2, 3):
        raise DatasetError(f"expected a (2, 3) affine matrix, got shape {A.shape}")
    p = np.asarray(pts, dtype=np.float64)
    return p @ A[:, :2].T + A[:, 2]


def warp_images(images: np.ndarray, A: np.ndarray) -> np.ndarray:
    """Warp images so that content at pixel point ``p`` moves to ``apply_affine(A, p)``.

    Bilinear interpolation, zero outside the source (MATLAB ``imwarp`` defaults).

    Parameters
    ----------
    images : (H, W) or (B, H, W) array
    A : (2, 3) or (B, 2, 3) array, in this module's pixel convention (centres at c + 0.5).

    Returns
    -------
    float32 array of the shape of ``images``.
    """
    imgs = np.asarray(images, dtype=np.float32)
    single = imgs.ndim == 2
    if single:
        imgs = imgs[None]
    mats = np.asarray(A, dtype=np.float64)
    if mats.ndim == 2:
        mats = np.broadcast_to(mats, (len(imgs), 2, 3))
    if mats.shape != (len(imgs), 2, 3):
        raise DatasetError(f"expected {len(imgs)} affine matrices of shape (2, 3), got {mats.shape}")
    out = np.empty_like(imgs)
    h, w = imgs.shape[1:]
    for i in range(len(imgs)):
        lin, t = mats[i, :, :2], mats[i, :, 2]
        # cv2 indexes pixel centres at integers: q = p - 0.5.
        m_idx = np.concatenate([lin, (t + lin @ np.array([0.5, 0.5]) - 0.5)[:, None]], axis=1)
        out[i] = cv2.warpAffine(imgs[i], m_idx, (w, h), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
    return out[0] if single else out


# --------------------------------------------------------------------------------------------
# Rasterising and filters
# --------------------------------------------------------------------------------------------


def render_trajectories(
    trajs: np.ndarray,
    width: float | np.ndarray = 1.0,
    *,
    size: int = IMAGE_SIZE,
    antialias: bool = False,
    chunk: int = 64,
) -> np.ndarray:
    """Rasterise polylines: ink where a pixel centre is within the stroke radius of the path.

    Exact distances to every segment of the polyline, computed only in a small window of
    pixels around each segment (vectorised over the batch).

    Parameters
    ----------
    trajs : (B, T, 2) array
        Paths in pixels (x right, y down; pixel (r, c) is centred at (c + 0.5, r + 0.5)).
    width : float, (B,) or (B, T) array
        Stroke radius in px (the stroke is ``2 * width`` across): one for all, one per path,
        or one per sample along each path (linearly interpolated along the segments).
    size : int
        Side of the square image.
    antialias : bool
        False: 1.0 where ``distance <= width``, else 0. True: coverage
        ``clip(width + 0.5 - distance, 0, 1)`` (a 1 px ramp centred on the edge).
    chunk : int
        Paths processed at once (memory ~ chunk * T * 16 * 8 bytes per temporary; small
        chunks stay in cache).

    Returns
    -------
    (B, size, size) float32 array in [0, 1].
    """
    tr = np.asarray(trajs, dtype=np.float64)
    if tr.ndim != 3 or tr.shape[-1] != 2 or tr.shape[1] < 1:
        raise DatasetError(f"expected trajectories of shape (B, T, 2), got {tr.shape}")
    b, t_len, _ = tr.shape
    wid = np.asarray(width, dtype=np.float64)
    if wid.ndim == 0:
        wid = np.full((b, t_len), float(wid))
    elif wid.shape == (b,):
        wid = np.repeat(wid[:, None], t_len, axis=1)
    elif wid.shape != (b, t_len):
        raise DatasetError(f"width must be a scalar, ({b},) or ({b}, {t_len}), got shape {wid.shape}")
    if not np.all(np.isfinite(wid)) or np.any(wid <= 0):
        raise DatasetError("stroke widths must be positive and finite")
    if not np.all(np.isfinite(tr)):
        raise DatasetError("trajectories must be finite")
    if t_len == 1:  # a dot: one zero-length segment
        tr = np.repeat(tr, 2, axis=1)
        wid = np.repeat(wid, 2, axis=1)
    out = np.empty((b, size, size), dtype=np.float32)
    for lo in range(0, b, chunk):
        hi = min(lo + chunk, b)
        out[lo:hi] = _render_chunk(tr[lo:hi], wid[lo:hi], size, antialias)
    return out


def _render_chunk(tr: np.ndarray, wid: np.ndarray, size: int, antialias: bool) -> np.ndarray:
    """(B, T, 2) paths, (B, T) radii -> (B, size, size) float32 (see :func:`render_trajectories`).

    Each segment tests a K x K window of pixels around it; windows go into a canvas padded by
    more than K on every side (so they never need bounds checks) that is cropped at the end.
    """
    bsz = tr.shape[0]
    p, q = tr[:, :-1], tr[:, 1:]  # (B, S, 2)
    d = q - p
    wp, wq = wid[:, :-1], wid[:, 1:]  # (B, S)
    reach = np.maximum(wp, wq) + (0.5 if antialias else 0.0)
    lo = np.minimum(p, q) - reach[..., None]
    span = np.abs(d) + 2.0 * reach[..., None]
    k = int(np.ceil(span.max())) + 1
    pad = k + 1
    side = size + 2 * pad
    # First pixel index (padded canvas) whose centre can be within reach: i + 0.5 >= lo.
    first = np.clip(np.ceil(lo - 0.5).astype(np.int64) + pad, 0, side - k)  # (B, S, 2)
    offs = np.arange(k, dtype=np.float64)
    # Pixel centre minus segment start, per window column (x) and row (y): (B, S, K).
    rx = (first[..., 0] - pad + 0.5 - p[..., 0])[..., None] + offs
    ry = (first[..., 1] - pad + 0.5 - p[..., 1])[..., None] + offs
    dd = np.maximum((d * d).sum(axis=-1), 1e-300)
    dx, dy = (d[..., 0] / dd)[..., None], (d[..., 1] / dd)[..., None]
    # Projection parameter of each pixel centre on the segment, clipped to it: (B, S, K, K).
    u = (ry * dy)[..., :, None] + (rx * dx)[..., None, :]
    np.clip(u, 0.0, 1.0, out=u)
    ex = rx[..., None, :] - u * d[..., 0, None, None]
    ey = ry[..., :, None] - u * d[..., 1, None, None]
    ex *= ex
    ey *= ey
    ex += ey  # squared distance
    variable = not np.array_equal(wp, wq)
    w = wp[..., None, None] + u * (wq - wp)[..., None, None] if variable else wp[..., None, None]
    base = (np.arange(bsz)[:, None] * side + first[..., 1]) * side + first[..., 0]  # (B, S)
    kk = np.arange(k)
    flat = base[..., None, None] + (kk[:, None] * side + kk[None, :])  # (B, S, K, K)
    canvas = np.zeros(bsz * side * side, dtype=np.float32)
    if antialias:
        val = np.clip(w + 0.5 - np.sqrt(ex), 0.0, 1.0)
        hit = val > 0.0
        np.maximum.at(canvas, flat[hit], val[hit].astype(np.float32))
    else:
        canvas[flat[ex <= w * w]] = 1.0
    return canvas.reshape(bsz, side, side)[:, pad : pad + size, pad : pad + size]


def gaussian_filter(images: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur like MATLAB ``imgaussfilt``: kernel radius ``ceil(2 sigma)``, replicate border.

    Parameters
    ----------
    images : (H, W) or (B, H, W) array
    sigma : float
        Standard deviation in px; 0 returns a float32 copy.

    Returns
    -------
    float32 array of the shape of ``images``.
    """
    imgs = np.asarray(images, dtype=np.float32)
    if sigma < 0 or not math.isfinite(sigma):
        raise DatasetError(f"sigma must be >= 0, got {sigma!r}")
    if sigma == 0:
        return imgs.copy()
    r = int(math.ceil(2.0 * sigma))
    x = np.arange(-r, r + 1, dtype=np.float64)
    ker = np.exp(-(x**2) / (2.0 * sigma**2))
    ker = (ker / ker.sum()).astype(np.float32)
    lead = [(0, 0)] * (imgs.ndim - 2)
    h, w = imgs.shape[-2:]
    padded = np.pad(imgs, lead + [(r, r), (0, 0)], mode="edge")
    rows = sum(kj * padded[..., j : j + h, :] for j, kj in enumerate(ker))
    padded = np.pad(rows, lead + [(0, 0), (r, r)], mode="edge")
    return sum(kj * padded[..., j : j + w] for j, kj in enumerate(ker)).astype(np.float32)


def salt_and_pepper(img: np.ndarray, rng: np.random.Generator, amount: float, *, threshold: float = 0.5) -> np.ndarray:
    """Salt-and-pepper noise on the foreground: each pixel ``>= threshold`` is, with
    probability ``amount``, set to 0 or to 1 (half each, like MATLAB ``imnoise``).

    Parameters
    ----------
    img : (..., H, W) array
    amount : float in [0, 1]

    Returns
    -------
    float32 array of the shape of ``img`` (a new array).
    """
    if not (0.0 <= amount <= 1.0):
        raise DatasetError(f"salt-and-pepper amount must be in [0, 1], got {amount!r}")
    out = np.array(img, dtype=np.float32, copy=True)
    if amount == 0:
        return out
    fg = out >= threshold
    r = rng.random(out.shape)
    out[fg & (r < amount / 2)] = 0.0
    out[fg & (r >= amount / 2) & (r < amount)] = 1.0
    return out


def render_trajectory(
    traj: np.ndarray,
    *,
    size: int = IMAGE_SIZE,
    width: float | np.ndarray = 1.0,
    sigma: float = 0.1,
    antialias: bool = False,
) -> np.ndarray:
    """Rasterise one path and blur it (see :func:`render_trajectories`, :func:`gaussian_filter`).

    Parameters
    ----------
    traj : (T, 2) array in pixels.
    width : float or (T,) array
        Stroke radius in px (per sample for a stroke of varying width).
    sigma : float
        Gaussian filter in px (authors: 0.1).

    Returns
    -------
    (size, size) float32 array in [0, 1].
    """
    tr = np.asarray(traj, dtype=np.float64)
    if tr.ndim != 2 or tr.shape[-1] != 2:
        raise DatasetError(f"expected a trajectory of shape (T, 2), got {tr.shape}")
    w = np.asarray(width, dtype=np.float64)
    img = render_trajectories(tr[None], w[None] if w.ndim == 1 else w, size=size, antialias=antialias)[0]
    return gaussian_filter(img, sigma)


def render_variable_width(
    traj: np.ndarray,
    rng: np.random.Generator,
    *,
    width_range: tuple[float, float] = (1.0, 2.0),
    variation: float = 0.25,
    sigma: float = 0.5,
    size: int = IMAGE_SIZE,
) -> np.ndarray:
    """MNIST-like thick, anti-aliased strokes whose width varies smoothly along the path.

    For training augmentation: a base radius uniform in ``width_range`` (the default 1-2 px
    gives strokes 2-4 px across), modulated along the path by ``1 + variation * m(t)`` with
    ``m`` a random smooth profile in [-1, 1] (two low-frequency cosines), then a Gaussian blur.

    Parameters
    ----------
    traj : (T, 2) array in pixels.
    rng : numpy.random.Generator
    width_range : (low, high) stroke radius in px, 0 < low <= high.
    variation : float in [0, 1)
        Relative change of the radius along the path.
    sigma : float
        Gaussian filter in px after rasterising.

    Returns
    -------
    (size, size) float32 array in [0, 1].
    """
    lo, hi = (float(v) for v in width_range)
    if not (0.0 < lo <= hi) or not (0.0 <= variation < 1.0):
        raise DatasetError(
            f"need 0 < width_range[0] <= width_range[1] and 0 <= variation < 1, got {width_range}, {variation}"
        )
    tr = np.asarray(traj, dtype=np.float64)
    t = np.linspace(0.0, 1.0, len(tr))
    freq = rng.uniform(0.5, 2.0, size=2)
    phase = rng.uniform(0.0, 2.0 * math.pi, size=2)
    prof = 0.5 * (np.cos(2 * math.pi * freq[0] * t + phase[0]) + np.cos(2 * math.pi * freq[1] * t + phase[1]))
    base = rng.uniform(lo, hi)
    return render_trajectory(tr, size=size, width=base * (1.0 + variation * prof), sigma=sigma, antialias=True)


# --------------------------------------------------------------------------------------------
# Whole samples
# --------------------------------------------------------------------------------------------


def child_seed(ss: np.random.SeedSequence, k: int) -> np.random.SeedSequence:
    """The ``k``-th child of ``ss``, independent of how many children were spawned before."""
    return np.random.SeedSequence(ss.entropy, spawn_key=tuple(ss.spawn_key) + (int(k),), pool_size=ss.pool_size)


def digit_samples(
    labels: Sequence[int] | np.ndarray,
    seeds: Sequence[np.random.SeedSequence],
    style: DigitStyle | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Generate clean images and pen paths, one random stream per sample.

    Parameters
    ----------
    labels : (B,) ints 0-9
    seeds : B SeedSequences; sample ``i`` draws its shape from child 0 of ``seeds[i]``, its
        width jitter and affine from child 1, its salt-and-pepper noise from child 2.
    style : DigitStyle, optional (default: the authors' settings)

    Returns
    -------
    images : (B, 40, 40) float32 in [0, 1], white ink on black.
    trajectories : (B, 301, 2) float64 pixel paths, the affine applied like to the image.
    """
    style = style or DigitStyle()
    labels = [_check_digit(d) for d in np.asarray(labels).reshape(-1).tolist()] if len(labels) else []
    if len(seeds) != len(labels):
        raise DatasetError(f"need one seed per label, got {len(seeds)} seeds for {len(labels)} labels")
    b = len(labels)
    trajs = np.empty((b, N_SAMPLES, 2))
    widths = np.empty(b)
    mats = np.empty((b, 2, 3))
    cps = []
    for i, (d, ss) in enumerate(zip(labels, seeds)):
        cps.append(control_points(d, np.random.default_rng(child_seed(ss, 0))))
        srng = np.random.default_rng(child_seed(ss, 1))
        widths[i] = style.width + style.width_jitter * srng.uniform(-1.0, 1.0)
        mats[i] = random_affine(srng)
    if b:
        trajs[:] = units_to_pixels(interpolate_strokes(cps, N_SAMPLES))
    imgs = gaussian_filter(render_trajectories(trajs, widths, antialias=style.antialias), style.sigma)
    if style.salt_pepper > 0:
        for i, ss in enumerate(seeds):
            imgs[i] = salt_and_pepper(imgs[i], np.random.default_rng(child_seed(ss, 2)), style.salt_pepper)
    if style.affine:
        imgs = warp_images(imgs, mats)
        trajs = apply_affine_batch(mats, trajs)
    return np.clip(imgs, 0.0, 1.0, out=imgs), trajs


def apply_affine_batch(mats: np.ndarray, trajs: np.ndarray) -> np.ndarray:
    """Per-sample affine maps: ``mats`` (B, 2, 3), ``trajs`` (B, T, 2) -> (B, T, 2)."""
    return np.einsum("bij,btj->bti", mats[:, :, :2], trajs) + mats[:, None, :, 2]


def digit_sample(digit: int, seed: int | np.random.SeedSequence, style: DigitStyle | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One sample: ``(image (40, 40) float32, trajectory (301, 2) float64)``; see :func:`digit_samples`."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
    imgs, trajs = digit_samples([digit], [ss], style)
    return imgs[0], trajs[0]
