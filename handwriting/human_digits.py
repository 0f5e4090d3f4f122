"""Synthetic digits that look and move like human handwriting (the ``human`` dataset).

The paper's generator (:mod:`handwriting.digits`) draws one thin stroke per digit in one fixed
order per digit (the 0 from its rightmost point, the 9's head clockwise, ...). This module
draws the digits the way people write them (school models such as Zaner-Bloser and D'Nealian,
and common adult habits) and the way MNIST shows them (thick, anti-aliased, slanted, varied),
then feeds every image through the product's own :func:`handwriting.images.preprocess`, so
the network input and the pen path in the network frame are exactly what the product sees at
run time.

Pipeline of one sample (:func:`human_samples`)::

    substyle + shape ──pchip, min-jerk──▶ path (301, 2) in the 40 x 40 frame
        ──random affine──▶ path ──thick variable-width raster, blur, breaks, blobs──▶ image
        ──(optional) MNIST geometry: 20 x 20 box, centre of mass at (14, 14) of 28 x 28──▶
        ──preprocess(img, return_transform=True)──▶ network input (40, 40) + A
        ──inverse of A──▶ path in the network frame

Shapes (digit units: height about 4, width about 2, **y up**; :func:`human_control_points`)
follow the conventions below; each digit has sub-styles drawn with the probabilities of
:data:`SUBSTYLES`, and every sample also gets its own slant, aspect ratio, proportions and a
smooth low-frequency wobble, so no two segments are perfectly straight.

- 0: starts at the top (slightly left or right of it) and runs counter-clockwise all the way
  round, ending near the start with a small gap or overlap.
- 1: a top-to-bottom stroke; sometimes a short flag (lead-in) from the upper left, sometimes
  with a base serif as well (down, a little to the left, back to the right).
- 2: starts at the upper left, arcs clockwise over the top, runs down the diagonal to the
  bottom left and along the base to the right; sub-styles with a small clockwise loop at the
  bottom left and with a curved (swan) neck.
- 3: upper bowl, then lower bowl, both clockwise, from the upper left to the lower left, with
  a pointed waist; or a flat top (a bar left to right, a diagonal to the waist, the bowl).
- 4: see :func:`_h4`: down the left side, along the crossbar to the stem, up the stem and down
  it again (open and closed tops).
- 5: the top bar right to left, down, the bowl clockwise (see :func:`_h5` for why not "bar
  last").
- 6: from the top right, down the left side counter-clockwise, the loop closed at the bottom.
- 7: the top bar left to right, then the diagonal (straight, curved, or with a serif at the
  bar's left end).
- 8: from the upper right / top, counter-clockwise over the top, down through the waist to
  the lower right, clockwise round the bottom, up through the waist back to the start.
- 9: from the upper right of the head, counter-clockwise round the head back to its right
  side, then down the stem (straight or curving to the left).

Randomness: every sample draws from its own :class:`numpy.random.SeedSequence`; child 0
feeds the shape (sub-style included) and child 1 the look (affine, widths, blur, breaks,
blobs, MNIST geometry), so the same seed gives the same sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import cv2
import numpy as np

from handwriting.digits import (
    IMAGE_SIZE,
    N_SAMPLES,
    _Pen,
    apply_affine,
    child_seed,
    interpolate_strokes,
    render_trajectories,
    units_to_pixels,
    warp_images,
)
from handwriting.errors import DatasetError
from handwriting.images import PreprocessSettings, invert_affine, map_points, preprocess

__all__ = [
    "SUBSTYLES",
    "MNIST_SIZE",
    "MNIST_BOX",
    "HumanStyle",
    "HumanSamples",
    "substyle_names",
    "human_control_points",
    "human_trajectory",
    "human_affine",
    "stroke_radii",
    "render_strokes",
    "mnist_geometry",
    "preprocess_batch",
    "path_ink",
    "human_samples",
    "human_sample",
]

MNIST_SIZE = 28
"""Side of an MNIST image in pixels."""
MNIST_BOX = 20
"""MNIST digits are scaled to fit a box of this many pixels (aspect ratio kept)."""

_DEG = math.pi / 180.0

SUBSTYLES: dict[int, tuple[tuple[str, float], ...]] = {
    0: (("oval", 0.55), ("narrow", 0.25), ("loop-over", 0.20)),
    1: (("plain", 0.60), ("flag", 0.30), ("flag-base", 0.10)),
    2: (("plain", 0.50), ("loop", 0.25), ("curved-neck", 0.25)),
    3: (("round", 0.70), ("flat-top", 0.30)),
    4: (("open", 0.55), ("closed", 0.45)),
    5: (("bar-first", 1.0),),
    6: (("round", 0.65), ("straight-back", 0.35)),
    7: (("plain", 0.55), ("curved", 0.25), ("serif", 0.20)),
    8: (("classic", 0.65), ("small-top", 0.35)),
    9: (("straight", 0.60), ("curved", 0.40)),
}
"""Per digit: the sub-styles and the probability of each (they sum to 1).

Every sub-style looks different from the others of its digit. Orders that change the pen path
without changing the image (the paper's crossbar-first 4 against the closed 4, a 5 started at
its top left corner and retracing its bar against the bar drawn from the right) are left out:
a network sees only the image, so it would average the two paths, and the average follows
neither; one order per look keeps the targets learnable."""


def substyle_names(digit: int) -> tuple[str, ...]:
    """The sub-styles of ``digit`` (0-9), in the order of :data:`SUBSTYLES`."""
    return tuple(name for name, _ in SUBSTYLES[_check_digit(digit)])


def _check_digit(digit) -> int:
    if isinstance(digit, (bool, np.bool_)) or not isinstance(digit, (int, np.integer)) or not 0 <= digit <= 9:
        raise DatasetError(f"digit must be an integer 0-9, got {digit!r}")
    return int(digit)


# --------------------------------------------------------------------------------------------
# Shapes (digit units, y up)
# --------------------------------------------------------------------------------------------


class _Hand(_Pen):
    """:class:`handwriting.digits._Pen` plus absolute moves: bowed lines and centred arcs."""

    def __init__(self, start: tuple[float, float]) -> None:
        super().__init__()
        self.pts = [(float(start[0]), float(start[1]))]

    def to(self, x: float, y: float, bow: float = 0.0, n: int = 2) -> None:
        """A gently curved line to (x, y): ``n`` points on a quadratic Bezier whose midpoint
        lies ``bow * length`` to the left of the chord (negative: to the right)."""
        x0, y0 = self.here
        dx, dy = x - x0, y - y0
        cx, cy = x0 + 0.5 * dx - 2.0 * bow * dy, y0 + 0.5 * dy + 2.0 * bow * dx
        for i in range(1, n + 1):
            t = i / n
            a, b, c = (1 - t) ** 2, 2 * t * (1 - t), t * t
            self.pts.append((a * x0 + b * cx + c * x, a * y0 + b * cy + c * y))

    def ellipse(self, cx: float, cy: float, rx: float, ry: float, a0: float, a1: float,
                step: float = 22.0 * _DEG, include_start: bool = False) -> None:
        """Points on the ellipse centred (cx, cy) from angle ``a0`` to ``a1`` (rad; ``a1 > a0``
        runs counter-clockwise), about one per ``step``; ``a0`` itself only if asked."""
        n = max(2, int(math.ceil(abs(a1 - a0) / step)))
        for i in range(0 if include_start else 1, n + 1):
            a = a0 + (a1 - a0) * i / n
            self.pts.append((cx + rx * math.cos(a), cy + ry * math.sin(a)))


def _h0(sub: str, u: Callable[[float, float], float]) -> np.ndarray:
    rx = {"oval": u(0.85, 1.2), "narrow": u(0.5, 0.85), "loop-over": u(0.7, 1.15)}[sub]
    ry = u(1.85, 2.1)
    egg = u(-0.15, 0.15)  # wider at the bottom (> 0) or at the top
    a0 = u(65.0, 105.0) * _DEG  # at the top, slightly right or left of it
    if sub == "loop-over":
        a1 = a0 + 2 * math.pi + u(25.0, 55.0) * _DEG
        drift = u(0.06, 0.14) * (1.0 if u(0, 1) < 0.5 else -1.0)  # the end runs inside or outside
    else:
        a1 = a0 + 2 * math.pi + u(-25.0, 15.0) * _DEG
        drift = u(-0.05, 0.05)
    n = int(math.ceil((a1 - a0) / (20.0 * _DEG)))
    a = a0 + (a1 - a0) * np.arange(n + 1) / n
    k = 1.0 + drift * (a - a0) / (a1 - a0)
    x = k * rx * (1.0 - egg * np.sin(a)) * np.cos(a)
    y = k * ry * np.sin(a)
    return np.stack([x, y], axis=1)


def _h1(sub: str, u) -> np.ndarray:
    top = (u(-0.05, 0.05), 2.0)
    bottom = (u(-0.1, 0.1), -2.0 + u(-0.1, 0.15))
    if sub == "plain":
        pen = _Hand(top)
    else:
        pen = _Hand((top[0] - u(0.35, 0.75), top[1] - u(0.3, 0.7)))
        pen.to(*top, bow=u(-0.12, 0.04), n=2)
    pen.to(*bottom, bow=u(-0.03, 0.03), n=4)
    if sub == "flag-base":
        left = u(0.35, 0.6)
        pen.to(bottom[0] - left, bottom[1] + u(-0.05, 0.05), bow=u(-0.05, 0.05))
        pen.to(bottom[0] + u(0.35, 0.6), bottom[1] + u(-0.05, 0.08), bow=u(-0.04, 0.04), n=3)
    return pen.array()


def _h2(sub: str, u) -> np.ndarray:
    rx, ry = u(0.8, 1.05), u(0.75, 1.0)
    cx, cy = 0.0, 2.0 - ry
    a0 = u(140.0, 175.0) * _DEG  # upper left
    a1 = u(-40.0, -10.0) * _DEG  # the right side, below the arc's centre
    pen = _Hand((cx + rx * math.cos(a0), cy + ry * math.sin(a0)))
    pen.ellipse(cx, cy, rx, ry, a0, a1)
    corner = (-1.0 + u(-0.1, 0.15), -2.0)
    base_end = (1.0 + u(-0.1, 0.3), -2.0 + u(-0.1, 0.15))
    bow = u(0.08, 0.18) if sub == "curved-neck" else u(-0.05, 0.06)  # + bulges to the lower right
    if sub == "loop":
        r = u(0.2, 0.38)
        lx, ly = corner[0] + r, corner[1] + r  # the loop's bottom sits on the base line
        e0 = -20.0 * _DEG
        pen.to(lx + r * math.cos(e0), ly + r * math.sin(e0), bow=bow, n=3)
        # clockwise: bottom, left side, top, back down the right side, out along the base
        pen.ellipse(lx, ly, r, r * u(0.8, 1.2), e0, e0 - u(395.0, 420.0) * _DEG, step=40.0 * _DEG)
    else:
        pen.to(*corner, bow=bow, n=3)
    pen.to(*base_end, bow=u(-0.05, 0.05), n=2)
    return pen.array()


def _lower_bowl(pen: _Hand, u, big: float = 1.0) -> None:
    """The clockwise bowl of a 3 or a 5 from the current point to its lower left end."""
    rx, ry = u(0.85, 1.15) * big, u(0.85, 1.05) * big
    b0 = u(80.0, 110.0) * _DEG  # heading right: a pointed waist
    x, y = pen.here
    cx, cy = x - rx * math.cos(b0), y - ry * math.sin(b0)
    pen.ellipse(cx, cy, rx, ry, b0, u(-165.0, -130.0) * _DEG)


def _h3(sub: str, u) -> np.ndarray:
    if sub == "round":
        rx, ry = u(0.7, 0.95), u(0.65, 0.9)
        cx, cy = u(-0.05, 0.1), 2.0 - ry
        a0 = u(130.0, 170.0) * _DEG
        pen = _Hand((cx + rx * math.cos(a0), cy + ry * math.sin(a0)))
        pen.ellipse(cx, cy, rx, ry, a0, u(-105.0, -80.0) * _DEG)  # ends heading left, at the waist
    else:
        pen = _Hand((u(-1.0, -0.6), 2.0 + u(-0.1, 0.05)))
        pen.to(u(0.6, 0.95), 2.0 + u(-0.05, 0.1), bow=u(-0.04, 0.06), n=2)
        pen.to(u(-0.35, 0.05), u(0.1, 0.45), bow=u(-0.06, 0.06), n=2)
    _lower_bowl(pen, u)
    return pen.array()


def _h4(sub: str, u) -> np.ndarray:
    """A 4 in one stroke.

    Written, a 4 is two strokes (Zaner-Bloser, D'Nealian): the left side and the crossbar,
    then the stem from top to bottom. A person tracing it without lifting the pen keeps that
    order and retraces as little as possible: after the crossbar the only ink still to cover
    is the stem, so the pen goes up the stem to its top and comes back down the whole stem,
    drawing its upper part twice and ending at the bottom like the written 4 ("open": the
    left side is a vertical from the top; "closed": a diagonal from the stem's top). The
    paper's order (crossbar right to left, up the diagonal, down the stem) draws the same
    image as the closed 4 along another path, so it is not a sub-style here (see
    :data:`SUBSTYLES`).
    """
    closed = sub == "closed"
    xs = u(0.45, 0.8) if closed else u(0.3, 0.7)  # the stem
    yb = u(-0.9, -0.4) if closed else u(-0.8, -0.2)  # the crossbar
    over = u(0.0, 0.25)  # the crossbar runs a little past the stem
    stem_top = (xs + u(-0.05, 0.05), 2.0 - u(0.0, 0.15))
    stem_bottom = (xs + u(-0.12, 0.05), -2.0)
    if sub == "open":
        xl = u(-1.0, -0.6)
        pen = _Hand((xl, 2.0 - u(0.0, 0.5)))
        pen.to(xl + u(-0.2, 0.1), yb + u(-0.05, 0.05), bow=u(-0.04, 0.04), n=2)
        pen.to(xs + over, yb + u(-0.05, 0.12), bow=u(-0.04, 0.04), n=2)
        pen.to(*stem_top, bow=u(-0.03, 0.03), n=2)
    else:
        pen = _Hand(stem_top)
        pen.to(u(-1.3, -0.9), yb, bow=u(-0.05, 0.05), n=2)
        pen.to(xs + over, yb + u(-0.05, 0.12), bow=u(-0.04, 0.04), n=2)
        pen.to(stem_top[0] + u(-0.06, 0.06), stem_top[1] - u(0.0, 0.1), bow=u(-0.03, 0.03), n=2)
    pen.to(*stem_bottom, bow=u(-0.03, 0.03), n=3)
    return pen.array()


def _h5(sub: str, u) -> np.ndarray:
    """A 5 in one stroke: the top bar from right to left, down, and round the bowl clockwise.

    Many people write the down stroke and the bowl first and add the top bar last; traced in
    one stroke that order would cross blank paper from the bowl's end back up to the bar.
    Starting at the top left corner, running along the bar to the right and back, draws the
    same image as the bar drawn from the right along another path, so it is not a sub-style
    (see :data:`SUBSTYLES`); ``sub`` is always ``"bar-first"``.
    """
    xr, xc = u(0.6, 1.05), u(-0.85, -0.5)
    top_r = (xr, 2.0 + u(-0.05, 0.15))
    corner = (xc, 2.0 + u(-0.05, 0.05))
    ry = u(0.85, 1.05)
    rx = u(0.85, 1.15)
    b0 = u(125.0, 160.0) * _DEG
    # The bowl's bottom is the digit's bottom; its start is the end of the down stroke.
    cy = -2.0 + ry
    y_mid = cy + ry * math.sin(b0)
    x_mid = xc + u(-0.15, 0.05)
    pen = _Hand(top_r)
    pen.to(*corner, bow=u(-0.04, 0.05), n=2)
    pen.to(x_mid, y_mid, bow=u(-0.04, 0.04), n=2)
    pen.ellipse(x_mid - rx * math.cos(b0), cy, rx, ry, b0, u(-160.0, -120.0) * _DEG)
    return pen.array()


def _h6(sub: str, u) -> np.ndarray:
    rxl, ryl = u(0.75, 1.0), u(0.7, 0.95)
    if sub == "round":
        rxb, ryb = u(0.85, 1.15), u(1.8, 2.05)
        a0 = u(30.0, 75.0) * _DEG  # top right
        phi = u(195.0, 225.0) * _DEG
        pen = _Hand((rxb * math.cos(a0), ryb * math.sin(a0)))
        pen.ellipse(0.0, 0.0, rxb, ryb, a0, phi)
    else:
        pen = _Hand((u(0.35, 0.85), 2.0))
        end = (u(-1.0, -0.7), u(-0.9, -0.4))
        pen.to(*end, bow=-u(0.04, 0.14), n=3)  # bulging to the upper left
        x0, y0 = pen.pts[-2]
        heading = math.atan2(end[1] - y0, end[0] - x0)
        phi = heading - 0.5 * math.pi  # where a counter-clockwise ellipse heads that way
    x, y = pen.here
    cx, cy = x - rxl * math.cos(phi), y - ryl * math.sin(phi)
    pen.ellipse(cx, cy, rxl, ryl, phi, phi + 2 * math.pi + u(-35.0, 20.0) * _DEG)
    return pen.array()


def _h7(sub: str, u) -> np.ndarray:
    xl, xr = u(-1.1, -0.7), u(0.7, 1.1)
    left = (xl, 2.0 + u(-0.1, 0.05))
    right = (xr, 2.0 + u(-0.05, 0.2))
    if sub == "serif":
        pen = _Hand((xl + u(-0.1, 0.05), left[1] - u(0.25, 0.55)))
        pen.to(*left, bow=u(-0.06, 0.06))
    else:
        pen = _Hand(left)
    pen.to(*right, bow=u(-0.04, 0.07), n=2)
    if sub == "curved":
        bow = u(0.06, 0.16) * (1.0 if u(0, 1) < 0.5 else -1.0)
    else:
        bow = u(-0.035, 0.035)
    pen.to(u(-0.5, 0.2), -2.0, bow=bow, n=4)
    return pen.array()


def _h8(sub: str, u) -> np.ndarray:
    if sub == "classic":
        rux, ruy = u(0.65, 0.95), u(0.75, 0.95)
    else:
        rux, ruy = u(0.45, 0.7), u(0.55, 0.8)
    rlx, rly = u(0.8, 1.1), u(0.85, 1.05)
    cux, clx = u(-0.1, 0.1), u(-0.1, 0.1)
    cuy, cly = ruy, -rly
    t0 = u(20.0, 100.0) * _DEG  # upper right to the top
    pen = _Hand((cux + rux * math.cos(t0), cuy + ruy * math.sin(t0)))
    pen.ellipse(cux, cuy, rux, ruy, t0, u(205.0, 230.0) * _DEG)  # over the top, down the left
    # through the waist to the lower loop's right side, clockwise round the bottom
    pen.ellipse(clx, cly, rlx, rly, u(20.0, 45.0) * _DEG, -u(205.0, 225.0) * _DEG, include_start=True)
    # up through the waist to the upper loop's right side, and on to the start
    pen.ellipse(cux, cuy, rux, ruy, -u(25.0, 50.0) * _DEG, t0 + u(-20.0, 10.0) * _DEG, include_start=True)
    return pen.array()


def _h9(sub: str, u) -> np.ndarray:
    rx, ry = u(0.75, 1.05), u(0.65, 1.0)
    cx, cy = 0.0, 2.0 - ry
    t0 = u(10.0, 60.0) * _DEG
    pen = _Hand((cx + rx * math.cos(t0), cy + ry * math.sin(t0)))
    pen.ellipse(cx, cy, rx, ry, t0, 2 * math.pi + u(-10.0, 25.0) * _DEG)
    x, y = pen.here
    bottom = -2.0 + u(-0.1, 0.2)
    if sub == "straight":
        pen.to(x + u(-0.3, 0.05), bottom, bow=u(-0.04, 0.04), n=4)
    else:
        rxs = u(0.4, 0.9)
        sweep = u(80.0, 120.0) * _DEG
        rys = (y - bottom) / max(0.35, math.sin(min(sweep, 0.5 * math.pi)))
        pen.ellipse(x - rxs, y, rxs, rys, 0.0, -sweep, step=18.0 * _DEG)
    return pen.array()


_SHAPES = (_h0, _h1, _h2, _h3, _h4, _h5, _h6, _h7, _h8, _h9)


def human_control_points(digit: int, rng: np.random.Generator, *, substyle: str | None = None
                         ) -> tuple[np.ndarray, str]:
    """Control points of one random human-style instance of ``digit``.

    Parameters
    ----------
    digit : int
        0-9.
    rng : numpy.random.Generator
        Source of every draw (the sub-style first, when it is not given).
    substyle : str, optional
        One of :func:`substyle_names` (default: drawn with the probabilities of
        :data:`SUBSTYLES`).

    Returns
    -------
    points : (K, 2) float64 array in digit units (y up), centred on the bounding box of the
        points, in the order the pen visits them (K varies with the sub-style and the draws).
    substyle : str
        The sub-style drawn.

    Raises
    ------
    DatasetError
        A digit outside 0-9 or an unknown sub-style.
    """
    d = _check_digit(digit)
    names = substyle_names(d)
    if substyle is None:
        probs = np.array([p for _, p in SUBSTYLES[d]])
        substyle = names[int(rng.choice(len(names), p=probs / probs.sum()))]
    elif substyle not in names:
        raise DatasetError(f"unknown sub-style {substyle!r} of digit {d} (choose from {', '.join(names)})")

    def u(lo: float, hi: float) -> float:
        return float(rng.uniform(lo, hi))

    pts = _SHAPES[d](substyle, u)
    # Writer's habits: slant (shear, mostly to the right), aspect ratio, a smooth wobble.
    slant = float(np.clip(rng.normal(0.1, 0.1), -0.15, 0.35))
    aspect = u(0.85, 1.2)
    amp = rng.uniform(0.0, 0.07, size=2)
    freq = rng.uniform(0.6, 1.6, size=2)
    phase = rng.uniform(0.0, 2 * math.pi, size=2)
    x, y = pts[:, 0].copy(), pts[:, 1].copy()
    x += amp[0] * np.sin(freq[0] * y + phase[0])
    y += amp[1] * np.sin(freq[1] * x * 2.0 + phase[1])
    x = aspect * x + slant * y
    pts = np.stack([x, y], axis=1)
    return pts - 0.5 * (pts.min(axis=0) + pts.max(axis=0)), substyle


def human_trajectory(digit: int, rng: np.random.Generator, *, substyle: str | None = None,
                     n_samples: int = N_SAMPLES) -> tuple[np.ndarray, str]:
    """One human-style ``digit`` as a timed pen path in the 40 x 40 pixel frame (no affine).

    Returns
    -------
    trajectory : (n_samples, 2) float64, pixels (x right, y down), pchip through
        :func:`human_control_points` over the chord length with minimum-jerk timing.
    substyle : str
    """
    pts, sub = human_control_points(digit, rng, substyle=substyle)
    return units_to_pixels(interpolate_strokes([pts], n_samples)[0]), sub


# --------------------------------------------------------------------------------------------
# Look
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class HumanStyle:
    """How human-style samples look (ranges are uniform draws per sample).

    Attributes
    ----------
    width_px : (low, high)
        Stroke width (full width, not radius) in px at the 40 x 40 scale: ``low + (high - low)
        * Beta(1.6, 2.2)`` (mean about 3.3 px for 2-5 px, most MNIST digits' look).
    pressure : (low, high)
        Relative change of the width along the stroke (a smooth random profile).
    taper : float
        Probability that the stroke starts and ends thinner (the pen landing and lifting).
    blur_px : (low, high)
        Gaussian blur sigma in px.
    break_prob : float
        Probability of one slight break in the ink (the path itself is unbroken).
    break_px : (low, high)
        Length of the break in px: the gap in the ink between the two pieces' round ends.
    blob_prob : float
        Probability of one ink blob (the stroke widens where the pen rested).
    rotation_deg : float
        Random rotation, uniform in +- this.
    shear : float
        Random shear ``x += shear * (centre_y - y)`` uniform in +- this, on top of each
        shape's own slant (a writer's slant, drawn in :func:`human_control_points` from
        ``N(0.1, 0.1)`` clipped to [-0.15, 0.35]: mostly leaning right).
    scale : (low, high)
        Independent scale of x and of y.
    translate_px : float
        Random shift in x and y, uniform in +- this.
    mnist_fraction : float
        Share of samples drawn at MNIST geometry (fitted into a 20 x 20 box, centred by mass
        on a 28 x 28 canvas) before preprocessing; the rest stay at 40 x 40.
    min_path_ink : float
        Least mean intensity of the network input along the pen path (in the network frame).
        A sample below it (a thick pen that filled a small loop, so preprocessing's medial
        axis no longer follows the path) is drawn again with a pen 0.7 times as thick and no
        break, up to ``retries`` times; the last try is kept whatever its score.
    retries : int
        See ``min_path_ink``.
    preprocess : PreprocessSettings
        The settings of :func:`handwriting.images.preprocess` (the product's defaults).
    """

    width_px: tuple[float, float] = (2.0, 5.0)
    pressure: tuple[float, float] = (0.1, 0.35)
    taper: float = 0.5
    blur_px: tuple[float, float] = (0.3, 1.0)
    break_prob: float = 0.08
    break_px: tuple[float, float] = (0.5, 1.5)
    blob_prob: float = 0.12
    rotation_deg: float = 12.0
    shear: float = 0.08
    scale: tuple[float, float] = (0.8, 1.15)
    translate_px: float = 2.0
    mnist_fraction: float = 0.5
    min_path_ink: float = 0.6
    retries: int = 3
    preprocess: PreprocessSettings = field(default_factory=PreprocessSettings)

    def __post_init__(self) -> None:
        def rng_ok(name: str, lo_min: float, hi_max: float, strict_low: bool = True) -> None:
            lo, hi = getattr(self, name)
            ok = math.isfinite(lo) and math.isfinite(hi) and (lo > lo_min if strict_low else lo >= lo_min) \
                and lo <= hi <= hi_max
            if not ok:
                raise DatasetError(f"HumanStyle.{name} must be (low, high) with {lo_min} < low <= high <= {hi_max}, "
                                   f"got {getattr(self, name)!r}")

        rng_ok("width_px", 0.0, 10.0)
        rng_ok("pressure", 0.0, 0.9, strict_low=False)
        rng_ok("blur_px", 0.0, 5.0, strict_low=False)
        rng_ok("break_px", 0.0, 10.0)
        rng_ok("scale", 0.0, 2.0)
        if isinstance(self.retries, bool) or not isinstance(self.retries, int) or not 0 <= self.retries <= 10:
            raise DatasetError(f"HumanStyle.retries must be an integer in [0, 10], got {self.retries!r}")
        for name in ("taper", "break_prob", "blob_prob", "mnist_fraction", "min_path_ink"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 1.0):
                raise DatasetError(f"HumanStyle.{name} must be a probability in [0, 1], got {v!r}")
        for name, hi in (("rotation_deg", 45.0), ("shear", 1.0), ("translate_px", 8.0)):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= hi):
                raise DatasetError(f"HumanStyle.{name} must be in [0, {hi}], got {v!r}")
        if not isinstance(self.preprocess, PreprocessSettings):
            raise DatasetError("HumanStyle.preprocess must be a PreprocessSettings")


def human_affine(rng: np.random.Generator, style: HumanStyle, *, size: int = IMAGE_SIZE) -> np.ndarray:
    """A random affine map of pixels about the image centre (stronger than the paper's).

    Shear ``x += s (c - y)`` (y down: s > 0 leans the top to the right), scale per axis,
    rotation, translation; five uniform draws in that order after the angle.

    Returns
    -------
    (2, 3) float64: pixel ``p`` maps to ``A[:, :2] @ p + A[:, 2]``.
    """
    theta = rng.uniform(-1.0, 1.0) * style.rotation_deg * _DEG
    sh = rng.uniform(-1.0, 1.0) * style.shear
    sx, sy = rng.uniform(*style.scale, size=2)
    tx, ty = rng.uniform(-1.0, 1.0, size=2) * style.translate_px
    c, s = math.cos(theta), math.sin(theta)
    lin = np.array([[c, -s], [s, c]]) @ np.diag([sx, sy]) @ np.array([[1.0, -sh], [0.0, 1.0]])
    centre = np.array([size / 2.0, size / 2.0])
    t = centre + np.array([tx, ty]) - lin @ centre
    return np.concatenate([lin, t[:, None]], axis=1)


def stroke_radii(rng: np.random.Generator, style: HumanStyle, n: int = N_SAMPLES) -> np.ndarray:
    """Ink radius (half the stroke width) in px at each of ``n`` samples along a path.

    A base width from ``style.width_px``; a smooth pressure profile (two low-frequency
    cosines); with probability ``style.taper`` thinner ends; with ``style.blob_prob`` one blob
    (a local widening by 1.4-2x, mostly where the pen starts, stops or turns).

    Returns
    -------
    (n,) float64, positive.
    """
    t = np.linspace(0.0, 1.0, n)
    lo, hi = style.width_px
    base = 0.5 * (lo + (hi - lo) * rng.beta(1.6, 2.2))
    var = rng.uniform(*style.pressure)
    freq = rng.uniform(0.5, 2.0, size=2)
    phase = rng.uniform(0.0, 2 * math.pi, size=2)
    prof = 0.5 * (np.cos(2 * math.pi * freq[0] * t + phase[0]) + np.cos(2 * math.pi * freq[1] * t + phase[1]))
    r = base * (1.0 + var * prof)
    if rng.random() < style.taper:
        k0, k1 = rng.uniform(0.03, 0.12, size=2)
        lo0, lo1 = rng.uniform(0.55, 0.9, size=2)
        r *= np.minimum(lo0 + (1 - lo0) * np.clip(t / k0, 0, 1), lo1 + (1 - lo1) * np.clip((1 - t) / k1, 0, 1))
    if rng.random() < style.blob_prob:
        where = rng.choice([0.0, 1.0, rng.uniform(0.1, 0.9)], p=[0.35, 0.35, 0.3])
        width = rng.uniform(0.01, 0.03)
        r *= 1.0 + rng.uniform(0.4, 1.0) * np.exp(-0.5 * ((t - where) / width) ** 2)
    return np.maximum(r, 0.3)


def _breaks(trajs: np.ndarray, radii: np.ndarray, rng_list: Sequence[np.random.Generator], style: HumanStyle
            ) -> list[tuple[int, int] | None]:
    """Per path: the sample range (i, j) whose ink is left out (the gap in the ink, between
    the round ends of the two pieces, is ``style.break_px`` long), or None."""
    out: list[tuple[int, int] | None] = []
    for tr, rad, rng in zip(trajs, radii, rng_list):
        if rng.random() >= style.break_prob:
            out.append(None)
            continue
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(tr, axis=0), axis=1))])
        s0 = rng.uniform(0.2, 0.8) * arc[-1]
        i = int(np.searchsorted(arc, s0))
        i = min(max(i, 2), len(tr) - 4)
        s1 = arc[i] + rad[i] + rng.uniform(*style.break_px)
        j = int(np.searchsorted(arc, s1))
        # the second piece's round end reaches back by its radius
        while j < len(tr) - 1 and arc[j] - rad[j] < s1:
            j += 1
        out.append((i, j) if i < j <= len(tr) - 3 else None)
    return out


def render_strokes(trajs: np.ndarray, radii: np.ndarray, sigmas: np.ndarray,
                   breaks: Sequence[tuple[int, int] | None] | None = None, *, size: int = IMAGE_SIZE) -> np.ndarray:
    """Thick, anti-aliased, blurred ink along paths (white on black), peak scaled to 1.

    Parameters
    ----------
    trajs : (B, T, 2) pixel paths.
    radii : (B, T) ink radius in px per sample.
    sigmas : (B,) Gaussian blur in px (0: none).
    breaks : B entries ``(i, j)`` (the ink of samples i+1 .. j-1 is left out: the segments
        between samples i and j) or None.

    Returns
    -------
    (B, size, size) float32 in [0, 1].
    """
    tr = np.asarray(trajs, dtype=np.float64)
    b, t_len, _ = tr.shape
    rad = np.asarray(radii, dtype=np.float64)
    if rad.shape != (b, t_len):
        raise DatasetError(f"radii must have shape ({b}, {t_len}), got {rad.shape}")
    imgs = render_trajectories(tr, rad, size=size, antialias=True)
    for k, br in enumerate(breaks or []):
        if br is None:
            continue
        i, j = br
        # Two pieces, each padded to T samples by repeating its end (zero-length segments).
        first = np.concatenate([tr[k, : i + 1], np.repeat(tr[k, i : i + 1], t_len - i - 1, axis=0)])
        second = np.concatenate([np.repeat(tr[k, j : j + 1], j, axis=0), tr[k, j:]])
        r1 = np.concatenate([rad[k, : i + 1], np.repeat(rad[k, i : i + 1], t_len - i - 1)])
        r2 = np.concatenate([np.repeat(rad[k, j : j + 1], j), rad[k, j:]])
        pieces = render_trajectories(np.stack([first, second]), np.stack([r1, r2]), size=size, antialias=True)
        imgs[k] = pieces.max(axis=0)
    for k in range(b):
        s = float(sigmas[k])
        if s > 0:
            imgs[k] = cv2.GaussianBlur(imgs[k], (0, 0), s, borderType=cv2.BORDER_CONSTANT)
        peak = float(imgs[k].max())
        if peak > 0:
            imgs[k] /= peak
    return np.clip(imgs, 0.0, 1.0, out=imgs)


def mnist_geometry(image: np.ndarray, traj: np.ndarray, *, threshold: float = 0.25
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Re-frame a digit the way MNIST did: ink fitted into a 20 x 20 box (aspect ratio kept),
    then placed on a 28 x 28 canvas with its centre of mass at the centre (14, 14).

    Parameters
    ----------
    image : (H, W) float, white ink on black.
    traj : (T, 2) pixel path in the image's frame.
    threshold : float
        Pixels at least this bright count for the ink's box.

    Returns
    -------
    image28 : (28, 28) float32, peak scaled to 1.
    traj28 : (T, 2) float64, the path mapped alike.
    M : (2, 3) float64, image pixel -> 28 x 28 pixel.

    Raises
    ------
    DatasetError
        No pixel reaches ``threshold``.
    """
    img = np.asarray(image, dtype=np.float32)
    rows = np.flatnonzero((img >= threshold).any(axis=1))
    cols = np.flatnonzero((img >= threshold).any(axis=0))
    if rows.size == 0:
        raise DatasetError("mnist_geometry: the image holds no ink")
    extent = max(rows[-1] - rows[0] + 1, cols[-1] - cols[0] + 1)
    s = MNIST_BOX / float(extent)
    mass = float(img.sum())
    yy, xx = np.mgrid[0 : img.shape[0], 0 : img.shape[1]]
    com = np.array([(img * (xx + 0.5)).sum() / mass, (img * (yy + 0.5)).sum() / mass])
    t = MNIST_SIZE / 2.0 - s * com
    M = np.array([[s, 0.0, t[0]], [0.0, s, t[1]]])
    big = np.zeros((max(img.shape[0], MNIST_SIZE), max(img.shape[1], MNIST_SIZE)), dtype=np.float32)
    big[: img.shape[0], : img.shape[1]] = img
    out = np.clip(warp_images(big, M)[:MNIST_SIZE, :MNIST_SIZE], 0.0, 1.0)
    peak = float(out.max())
    if peak > 0:
        out /= peak  # MNIST's strokes reach full intensity
    return out, apply_affine(M, traj), M


def preprocess_batch(images: Sequence[np.ndarray], trajs: np.ndarray, settings: PreprocessSettings | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each image through :func:`handwriting.images.preprocess` and each path into its frame.

    Parameters
    ----------
    images : B arrays (H_i, W_i), white ink on black in [0, 1].
    trajs : (B, T, 2) paths in each image's pixel frame.
    settings : PreprocessSettings, optional (default: the product's).

    Returns
    -------
    inputs : (B, 40, 40) float32, the network inputs.
    net_trajs : (B, T, 2) float64, the paths in the network frame (inverse of each ``A``).
    transforms : (B, 2, 3) float64, each ``A``: network pixel -> image pixel.

    Raises
    ------
    ImageError
        From :func:`preprocess` (e.g. an image it finds blank).
    """
    s = settings or PreprocessSettings()
    b = len(images)
    inputs = np.empty((b, s.size, s.size), dtype=np.float32)
    net = np.empty((b,) + np.shape(trajs)[1:], dtype=np.float64)
    mats = np.empty((b, 2, 3))
    for k in range(b):
        x, A = preprocess(np.asarray(images[k], dtype=np.float32), return_transform=True, settings=s)
        inputs[k], mats[k] = x, A
        net[k] = map_points(invert_affine(A), trajs[k])
    return inputs, net, mats


def path_ink(images: np.ndarray, trajs: np.ndarray) -> np.ndarray:
    """Mean image intensity along each path (bilinear; 0 outside the image).

    Parameters
    ----------
    images : (B, H, W) float, white ink on black.
    trajs : (B, T, 2) pixel paths in the images' frames (pixel centres at c + 0.5).

    Returns
    -------
    (B,) float64: near 1 when the path runs along the ink's core.
    """
    imgs = np.asarray(images, dtype=np.float32)
    tr = np.asarray(trajs, dtype=np.float64)
    out = np.empty(len(imgs))
    for k in range(len(imgs)):
        mx = (tr[k, :, 0] - 0.5).astype(np.float32)[None]
        my = (tr[k, :, 1] - 0.5).astype(np.float32)[None]
        v = cv2.remap(np.ascontiguousarray(imgs[k]), mx, my, cv2.INTER_LINEAR,
                      borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
        out[k] = float(v.mean())
    return out


# --------------------------------------------------------------------------------------------
# Whole samples
# --------------------------------------------------------------------------------------------


@dataclass
class HumanSamples:
    """A batch of human-style samples, before and after preprocessing.

    Attributes
    ----------
    inputs : (B, 40, 40) float32
        The network inputs: each rendered image through :func:`preprocess`.
    trajectories : (B, 301, 2) float64
        The pen paths in the network frame (pixels of ``inputs``).
    images : list of B float32 arrays
        The rendered images as a person would scan them: (40, 40), or (28, 28) at MNIST
        geometry.
    image_trajectories : (B, 301, 2) float64
        The pen paths in the pixels of ``images``.
    transforms : (B, 2, 3) float64
        preprocess's ``A`` per sample: network pixel -> image pixel.
    substyles : list of B str
    mnist : (B,) bool
        Which samples were drawn at MNIST geometry.
    tries : (B,) int
        How many times each sample was drawn (1 unless its path missed the ink; see
        :attr:`HumanStyle.min_path_ink`).
    """

    inputs: np.ndarray
    trajectories: np.ndarray
    images: list[np.ndarray]
    image_trajectories: np.ndarray
    transforms: np.ndarray
    substyles: list[str]
    mnist: np.ndarray
    tries: np.ndarray


def human_samples(
    labels: Sequence[int] | np.ndarray,
    seeds: Sequence[np.random.SeedSequence],
    style: HumanStyle | None = None,
    *,
    substyles: Sequence[str | None] | None = None,
) -> HumanSamples:
    """Generate human-style samples, one random stream per sample.

    Parameters
    ----------
    labels : (B,) ints 0-9
    seeds : B SeedSequences; sample ``i`` draws its shape from child 0 of ``seeds[i]`` and
        its look from child 1.
    style : HumanStyle, optional
    substyles : B sub-style names or None (drawn), optional

    Returns
    -------
    HumanSamples

    Raises
    ------
    DatasetError
        Bad labels, seeds or sub-styles.
    """
    style = style or HumanStyle()
    labs = [_check_digit(d) for d in np.asarray(labels).reshape(-1).tolist()] if len(labels) else []
    b = len(labs)
    if len(seeds) != b:
        raise DatasetError(f"need one seed per label, got {len(seeds)} seeds for {b} labels")
    subs_in = list(substyles) if substyles is not None else [None] * b
    if len(subs_in) != b:
        raise DatasetError(f"need one sub-style (or None) per label, got {len(subs_in)} for {b} labels")
    if b == 0:
        e2 = np.empty((0, N_SAMPLES, 2))
        return HumanSamples(np.empty((0, IMAGE_SIZE, IMAGE_SIZE), np.float32), e2, [], e2.copy(),
                            np.empty((0, 2, 3)), [], np.empty(0, bool), np.empty(0, np.int64))
    cps, subs = [], []
    looks = []
    for d, ss, sub in zip(labs, seeds, subs_in):
        pts, name = human_control_points(d, np.random.default_rng(child_seed(ss, 0)), substyle=sub)
        cps.append(pts)
        subs.append(name)
        looks.append(np.random.default_rng(child_seed(ss, 1)))
    trajs = units_to_pixels(interpolate_strokes(cps, N_SAMPLES))
    mats = np.stack([human_affine(r, style) for r in looks])
    trajs = np.einsum("bij,btj->bti", mats[:, :, :2], trajs) + mats[:, None, :, 2]
    radii = np.stack([stroke_radii(r, style) for r in looks])
    sigmas = np.array([r.uniform(*style.blur_px) for r in looks])
    brk = _breaks(trajs, radii, looks, style)
    mnist = np.array([r.random() < style.mnist_fraction for r in looks])
    images: list[np.ndarray] = [np.empty(0, np.float32)] * b
    img_trajs = trajs.copy()
    inputs = np.empty((b, style.preprocess.size, style.preprocess.size), dtype=np.float32)
    net = np.empty_like(trajs)
    A = np.empty((b, 2, 3))
    todo = np.arange(b)
    tries = np.zeros(b, dtype=np.int64)
    for attempt in range(style.retries + 1):
        thin = 0.7**attempt
        imgs = render_strokes(trajs[todo], radii[todo] * thin, sigmas[todo],
                              [brk[k] if attempt == 0 else None for k in todo])
        for j, k in enumerate(todo):
            if mnist[k]:
                images[k], img_trajs[k], _ = mnist_geometry(imgs[j], trajs[k])
            else:
                images[k] = imgs[j]
        tries[todo] += 1
        inputs[todo], net[todo], A[todo] = preprocess_batch([images[k] for k in todo], img_trajs[todo],
                                                            style.preprocess)
        todo = todo[path_ink(inputs[todo], net[todo]) < style.min_path_ink]
        if todo.size == 0:
            break
    return HumanSamples(inputs, net, images, img_trajs, A, subs, mnist, tries)


def human_sample(digit: int, seed: int | np.random.SeedSequence, style: HumanStyle | None = None, *,
                 substyle: str | None = None) -> HumanSamples:
    """One sample (a batch of one); see :func:`human_samples`."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
    return human_samples([digit], [ss], style, substyles=[substyle])
