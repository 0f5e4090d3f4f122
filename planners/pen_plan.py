"""Placing pixel strokes on the paper: pen-down strokes, pen-up hops, approach and lift.

Pixel convention (CONTRACT.md): x = column (right), y = row (down). On the paper, image +x
goes along the writing area's ``right`` vector and image +y (down) along ``-up``, so the text
reads correctly for a person standing at the robot base looking at the paper.

The plan is a polyline of waypoints in the world frame:

* an optional start (the pen tip at the robot's home pose), a straight move to a point
  ``approach_m`` above the first stroke's start and a straight descent onto the paper;
* each stroke on the paper (``pen_down``), resampled by arc length every ``spacing_m`` along a
  quintic smoothing spline that stays within ``smoothing_m`` (10 um) of every input sample and
  twice that of the PCHIP curve between them, cut at cusps (a curve without the curvature
  jumps of PCHIP, whose joint-space image needed jerk-limited slow-downs at every sample;
  PCHIP with ``smoothing_m = 0``);
* between strokes a smooth pen-up hop (a cubic Bezier that leaves and meets the paper
  vertically and peaks ``lift_m`` above it);
* a straight lift of ``lift_m`` after the last stroke.

``breaks`` are the waypoints where retiming splits the path and brings the pen to rest: the
ends, every pen-down and pen-up event, the top of the approach, and sharp corners of the
strokes (every waypoint where the resampled stroke turns more than ``corner_angle_deg``).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.interpolate import PchipInterpolator, splev, splprep

from planners.errors import InvalidPathError, OutsideAreaError
from robots.registry import WritingArea

__all__ = [
    "PenPlan",
    "PlacementSettings",
    "validate_strokes",
    "strokes_to_paper",
    "place_strokes",
    "place_on_paper",
    "digit_scale",
    "number_scale",
]


@dataclass(frozen=True, eq=False)
class PenPlan:
    """Waypoints of the pen tip in the world frame.

    Attributes
    ----------
    points : np.ndarray
        (K, 3) waypoint positions (m).
    pen_down : np.ndarray
        (K,) bool, True where the waypoint is on the paper as part of a stroke.
    stroke_id : np.ndarray
        (K,) int, the stroke a pen-down waypoint belongs to, -1 for pen-up waypoints.
    breaks : np.ndarray
        (B,) int, sorted unique waypoint indices where the path is split for retiming
        (includes 0 and K - 1).
    normal : np.ndarray
        (3,) unit normal of the paper (the pen axis points along ``-normal``).
    m_per_px : float
        Scale used to place the strokes (m per pixel).
    n_strokes : int
        Number of strokes.
    """

    points: np.ndarray
    pen_down: np.ndarray
    stroke_id: np.ndarray
    breaks: np.ndarray
    normal: np.ndarray
    m_per_px: float
    n_strokes: int

    def __post_init__(self) -> None:
        k = len(self.points)
        if self.points.ndim != 2 or self.points.shape[1] != 3 or k < 1:
            raise InvalidPathError(f"pen plan points must have shape (K, 3), got {self.points.shape}")
        if not np.all(np.isfinite(self.points)):
            raise InvalidPathError("pen plan points must be finite")
        if self.pen_down.shape != (k,) or self.stroke_id.shape != (k,):
            raise InvalidPathError("pen_down and stroke_id must have one entry per waypoint")
        b = self.breaks
        if b.ndim != 1 or len(b) < 1 or b[0] != 0 or b[-1] != k - 1 or np.any(np.diff(b) <= 0):
            raise InvalidPathError("breaks must be sorted unique indices from 0 to K - 1")

    @property
    def n_waypoints(self) -> int:
        return len(self.points)

    def pieces(self) -> list[tuple[int, int]]:
        """Index ranges ``(start, end)`` (inclusive) between consecutive breaks."""
        b = self.breaks
        return [(int(b[i]), int(b[i + 1])) for i in range(len(b) - 1)]

    def piece_pen_down(self) -> list[bool]:
        """For each piece, whether the pen is on the paper along it."""
        return [bool(np.all(self.pen_down[a : b + 1])) for a, b in self.pieces()]

    def stroke_points(self, i: int) -> np.ndarray:
        """(M, 3) pen-down waypoints of stroke ``i``."""
        return self.points[self.stroke_id == i]

    @classmethod
    def from_points(
        cls,
        points: np.ndarray,
        *,
        pen_down: np.ndarray | None = None,
        breaks: Sequence[int] | None = None,
        normal=(0.0, 0.0, 1.0),
    ) -> PenPlan:
        """A plan from raw waypoints (tests, custom paths). Breaks default to the pen events."""
        points = np.asarray(points, float)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) < 1:
            raise InvalidPathError(f"pen plan points must have shape (K, 3), got {points.shape}")
        k = len(points)
        down = np.zeros(k, bool) if pen_down is None else np.asarray(pen_down, bool)
        sid = np.full(k, -1, int)
        starts = np.flatnonzero(down & ~np.r_[False, down[:-1]])
        for i, s in enumerate(starts):
            e = s
            while e + 1 < k and down[e + 1]:
                e += 1
            sid[s : e + 1] = i
        b = {0, k - 1} | {int(x) for x in ([] if breaks is None else breaks)}
        for s in starts:
            b.add(int(s))
            e = s
            while e + 1 < k and down[e + 1]:
                e += 1
            b.add(int(e))
        n = np.asarray(normal, float)
        return cls(points, down, sid, np.array(sorted(b), int), n / np.linalg.norm(n), float("nan"), len(starts))


@dataclass(frozen=True)
class PlacementSettings:
    """How strokes become waypoints.

    Attributes
    ----------
    spacing_m : float
        Waypoint spacing along pen-down strokes (m).
    up_spacing_m : float
        Waypoint spacing along pen-up moves (m).
    corner_angle_deg : float
        A stroke waypoint where the path turns more than this is a corner (a break).
    margin_m : float
        Strokes must stay this far inside the writing area's edges (m).
    smoothing_m : float
        Each stroke (more than five samples; cut at its cusps) follows a quintic smoothing
        spline within this distance (m) of every sample and twice it of the PCHIP curve between
        samples (see :func:`_smoothing_spline`); 0: the PCHIP interpolant (C1 only).
    """

    spacing_m: float = 0.5e-3
    up_spacing_m: float = 2.0e-3
    corner_angle_deg: float = 35.0
    margin_m: float = 0.0
    smoothing_m: float = 1e-5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.smoothing_m) and self.smoothing_m >= 0.0):
            raise InvalidPathError(f"stroke smoothing must be a non-negative number of m, got {self.smoothing_m!r}")


def validate_strokes(strokes_px: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Check a list of pixel strokes and return them as float arrays (M_i, 2).

    Raises
    ------
    InvalidPathError
        Not a non-empty list of finite (M, 2) arrays with M >= 1.
    """
    if isinstance(strokes_px, np.ndarray):
        strokes_px = [strokes_px] if strokes_px.ndim == 2 else list(strokes_px)
    try:
        strokes = [np.asarray(s, dtype=float) for s in strokes_px]
    except (TypeError, ValueError) as exc:
        raise InvalidPathError(f"strokes must be arrays of pixel coordinates: {exc}") from None
    if not strokes:
        raise InvalidPathError("no strokes to write (an empty list)")
    for i, s in enumerate(strokes):
        if s.ndim != 2 or s.shape[1] != 2 or len(s) < 1:
            raise InvalidPathError(f"stroke {i} must have shape (M, 2) with M >= 1, got {s.shape}")
        if not np.all(np.isfinite(s)):
            raise InvalidPathError(f"stroke {i} holds non-finite coordinates")
    return strokes


def digit_scale(strokes_px: Sequence[np.ndarray], height_m: float, image_size_px: float = 40.0) -> float:
    """Scale (m per pixel) that makes the strokes' ink ``height_m`` tall.

    The height of the strokes' bounding box maps to ``height_m``; marks flatter than half the
    image (a dash, a dot) are scaled as if they were half the image tall.
    """
    if not (math.isfinite(height_m) and height_m > 0):
        raise InvalidPathError(f"digit height must be a positive number of m, got {height_m!r}")
    if not (math.isfinite(image_size_px) and image_size_px > 0):
        raise InvalidPathError(f"image size must be positive, got {image_size_px!r}")
    pts = np.concatenate(validate_strokes(strokes_px))
    h = float(pts[:, 1].max() - pts[:, 1].min())
    return height_m / max(h, 0.5 * image_size_px)


def number_scale(
    strokes_px: Sequence[np.ndarray], digit_height_m: float, area_size_m: tuple[float, float], fill: float = 0.9
) -> tuple[float, bool]:
    """One scale for all digits of a number: the median digit is ``digit_height_m`` tall.

    Parameters
    ----------
    strokes_px : sequence of np.ndarray
        Each digit's pen path (M_i, 2) in the input image's pixels (one frame for all).
    digit_height_m : float
        Height of the median digit's pen path on the paper (m).
    area_size_m : (float, float)
        Width and height of the writing area (m).
    fill : float
        The writing may take at most this fraction of the area's width and height.

    Returns
    -------
    m_per_px : float
        Metres per image pixel; the same for every digit, so relative sizes, baseline and
        spacing stay as written.
    scaled_down : bool
        True when the number was made smaller than asked so that it fits.
    """
    heights = [float(np.ptp(np.asarray(s)[:, 1])) for s in strokes_px]
    ref = float(np.median(heights)) if heights else 1.0
    m_per_px = digit_height_m / max(ref, 1e-6)
    span = np.ptp(np.concatenate([np.asarray(s) for s in strokes_px]), axis=0) * m_per_px
    fit = min(1.0, fill * area_size_m[0] / max(span[0], 1e-12), fill * area_size_m[1] / max(span[1], 1e-12))
    return float(m_per_px * fit), bool(fit < 1.0)


def strokes_to_paper(
    strokes_px: Sequence[np.ndarray], *, m_per_px: float, centre_px: tuple[float, float] | None = None
) -> list[np.ndarray]:
    """Pixel strokes to in-plane paper coordinates (u right, v up) in m, centred.

    ``centre_px`` (x, y) maps to (0, 0); default: the centre of the strokes' bounding box.
    Returns a list of (M_i, 2) arrays.
    """
    strokes = validate_strokes(strokes_px)
    if not (math.isfinite(m_per_px) and m_per_px > 0):
        raise InvalidPathError(f"scale must be a positive number of m per pixel, got {m_per_px!r}")
    if centre_px is None:
        pts = np.concatenate(strokes)
        centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    else:
        centre = np.asarray(centre_px, float)
    return [np.column_stack([(s[:, 0] - centre[0]) * m_per_px, (centre[1] - s[:, 1]) * m_per_px]) for s in strokes]


def _dedupe(p: np.ndarray, tol: float) -> np.ndarray:
    keep = np.r_[True, np.linalg.norm(np.diff(p, axis=0), axis=1) > tol]
    return p[keep]


_QUINTIC = 5
_SEARCH = 5
_BETWEEN = 2.0  # between samples, within this times the tolerance of the PCHIP curve


def _smoothing_spline(uv: np.ndarray, chord: np.ndarray, tol: float) -> Callable[[np.ndarray], np.ndarray] | None:
    """A quintic smoothing spline (FITPACK ``splprep`` over chord length ``chord`` (M,), m) of
    ``uv`` (M, 2) within ``tol`` (m) of every sample and within ``_BETWEEN tol`` of the PCHIP
    curve through them at 1/4, 1/2 and 3/4 of every interval (where a spline could ring; PCHIP
    itself is only an estimate there), as a function of chord length
    (N,) -> (N, 2); None when no fit is within ``tol`` or FITPACK fails or warns.

    The smoothing factor ``s`` (the sum of squared distances FITPACK allows) starts at
    ``M tol^2 / 20`` (where the handwriting strokes measured come out near ``tol``); the largest
    distance grows about as ``sqrt(s)``, so ``s`` is rescaled by ``(0.85 tol / distance)^2`` at
    most ``_SEARCH`` times and the smoothest fit within ``tol`` kept (else the interpolating
    quintic, ``s = 0``, if it is within ``tol``)."""
    u = chord / chord[-1]
    mid = (u[:-1, None] + np.diff(u)[:, None] * np.array([0.25, 0.5, 0.75])[None, :]).ravel()
    ref = np.r_[uv, PchipInterpolator(u, uv, axis=0)(mid)]
    at = np.r_[u, mid]

    def fit(s: float) -> tuple[Any, float] | None:
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            try:
                tck, _ = splprep([uv[:, 0], uv[:, 1]], u=u, s=s, k=_QUINTIC)
            except (ValueError, RuntimeWarning, TypeError):
                return None
        d = np.hypot(*(np.column_stack(splev(at, tck)) - ref).T)
        return tck, max(float(d[: len(u)].max()), float(d[len(u) :].max()) / _BETWEEN)

    s = len(uv) * tol * tol / 20.0
    best: tuple[Any, float] | None = None  # (tck, s) of the smoothest fit within tol
    for _ in range(_SEARCH):
        got = fit(s)
        if got is None:
            break
        if got[1] <= tol and (best is None or s > best[1]):
            best = (got[0], s)
            if got[1] >= 0.7 * tol:
                break
        s *= min(max((0.85 * tol / max(got[1], 1e-15)) ** 2, 1.0 / 16.0), 4.0)
    if best is None:
        got = fit(0.0)
        if got is None or got[1] > tol:
            return None
        best = (got[0], 0.0)
    tck = best[0]
    return lambda c: np.column_stack(splev(np.asarray(c, float) / chord[-1], tck))


def _resample_stroke(uv: np.ndarray, spacing: float, smoothing: float = 0.0, corner_rad: float = math.pi) -> np.ndarray:
    """Smooth resampling of a 2-D stroke (M, 2) every ~``spacing`` m.

    With ``smoothing`` > 0 a stroke of more than five samples is cut at its cusps (samples
    where it turns more than ``corner_rad`` and 90 degrees: a spline would overshoot there; the
    resampled stroke has a corner there anyway) and each section follows a quintic smoothing
    spline within ``smoothing`` m of it (:func:`_smoothing_spline`; PCHIP for a section of at
    most five samples or where no spline is close enough), its ends on the section's end
    samples. Otherwise PCHIP over chord length through the whole stroke."""
    uv = _dedupe(uv, 1e-9)
    if len(uv) == 1:
        return uv
    if smoothing <= 0.0 or len(uv) <= _QUINTIC:
        return _resample_section(uv, spacing, 0.0)
    cuts = [0, *_corners(uv, max(corner_rad, 0.5 * math.pi)), len(uv) - 1]
    parts = [_resample_section(uv[a : b + 1], spacing, smoothing) for a, b in zip(cuts[:-1], cuts[1:])]
    return np.concatenate([parts[0], *(p[1:] for p in parts[1:])])


def _resample_section(uv: np.ndarray, spacing: float, smoothing: float) -> np.ndarray:
    """Uniform arc-length samples every ~``spacing`` m of a section (M >= 2, no repeats) along
    its smoothing spline (``smoothing`` > 0, more than five samples, one within ``smoothing``)
    or PCHIP; a straight line for two samples."""
    chord = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(uv, axis=0), axis=1))]
    if len(uv) == 2:
        n = max(2, int(math.ceil(chord[-1] / spacing)) + 1)
        w = np.linspace(0.0, 1.0, n)[:, None]
        return (1 - w) * uv[0] + w * uv[1]
    f = _smoothing_spline(uv, chord, smoothing) if smoothing > 0.0 and len(uv) > _QUINTIC else None
    pinned = f is not None
    if f is None:
        f = PchipInterpolator(chord, uv, axis=0)
    # Arc length of the smooth curve, then uniform samples along it.
    dense_n = max(4 * len(uv), int(math.ceil(chord[-1] / (0.25 * spacing))) + 1)
    u = np.linspace(0.0, chord[-1], dense_n)
    c = f(u)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))]
    n = max(2, int(math.ceil(arc[-1] / spacing)) + 1)
    out = f(np.interp(np.linspace(0.0, arc[-1], n), arc, u))
    if pinned:  # the spline passes within ``smoothing`` of the ends: put them on the samples
        out[0], out[-1] = uv[0], uv[-1]
    return out


def _corners(p: np.ndarray, angle: float) -> list[int]:
    """Interior indices of ``p`` (M, d) where the polyline turns more than ``angle`` rad.

    Every such node is a corner, so a sharp turn spread over neighbouring nodes becomes short
    straight pieces between consecutive corners.
    """
    if len(p) < 3:
        return []
    d = np.diff(p, axis=0)
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-15)
    turn = np.arccos(np.clip(np.sum(d[:-1] * d[1:], axis=1), -1.0, 1.0))  # at nodes 1..M-2
    return [int(j) + 1 for j in np.flatnonzero(turn > angle)]


def _line(a: np.ndarray, b: np.ndarray, spacing: float) -> np.ndarray:
    """Points from ``a`` to ``b`` inclusive, every ~``spacing``."""
    n = max(2, int(math.ceil(np.linalg.norm(b - a) / spacing)) + 1)
    w = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - w) * a + w * b


def _hop(a: np.ndarray, b: np.ndarray, normal: np.ndarray, lift: float, spacing: float) -> np.ndarray:
    """A pen-up hop from ``a`` to ``b`` (both on the paper) peaking ``lift`` above it."""
    h = lift / 0.75
    ctrl = np.array([a, a + h * normal, b + h * normal, b])
    s = np.linspace(0.0, 1.0, 400)[:, None]
    curve = (1 - s) ** 3 * ctrl[0] + 3 * (1 - s) ** 2 * s * ctrl[1] + 3 * (1 - s) * s**2 * ctrl[2] + s**3 * ctrl[3]
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(curve, axis=0), axis=1))]
    n = max(3, int(math.ceil(arc[-1] / spacing)) + 1)
    idx_s = np.interp(np.linspace(0.0, arc[-1], n), arc, s[:, 0])[:, None]
    return (
        (1 - idx_s) ** 3 * ctrl[0]
        + 3 * (1 - idx_s) ** 2 * idx_s * ctrl[1]
        + 3 * (1 - idx_s) * idx_s**2 * ctrl[2]
        + idx_s**3 * ctrl[3]
    )


def place_strokes(
    strokes_px: Sequence[np.ndarray],
    *,
    area: WritingArea,
    m_per_px: float,
    centre_px: tuple[float, float] | None = None,
    start: np.ndarray | None = None,
    lift_m: float = 0.012,
    approach_m: float | None = None,
    settings: PlacementSettings = PlacementSettings(),
) -> PenPlan:
    """Place strokes given in one pixel frame on the paper and plan the pen moves.

    Parameters
    ----------
    strokes_px : sequence of np.ndarray
        Pen-down strokes, each (M_i, 2) in pixels (x right, y down), drawn in order.
    area : WritingArea
        The paper.
    m_per_px : float
        Scale (m per pixel).
    centre_px : (float, float), optional
        Pixel point placed at the centre of the area (default: the strokes' bounding-box centre).
    start : np.ndarray, optional
        (3,) world position where the pen tip starts (e.g. the tip at the home pose); without
        it the plan starts above the first stroke.
    lift_m : float
        Height of pen-up moves above the paper (m).
    approach_m : float, optional
        Height above the first stroke's start from which the pen descends (default ``lift_m``).
    settings : PlacementSettings

    Returns
    -------
    PenPlan

    Raises
    ------
    InvalidPathError
        Malformed strokes or settings.
    OutsideAreaError
        The strokes do not fit inside the writing area at this scale.
    """
    approach_m = _heights(lift_m, approach_m)
    uv_strokes = strokes_to_paper(strokes_px, m_per_px=m_per_px, centre_px=centre_px)
    _check_fits(uv_strokes, area, m_per_px, settings.margin_m)
    strokes_w, corner_sets = _strokes_in_world(uv_strokes, area, settings)
    normal = area.normal
    wp = _Waypoints()
    _add_approach(wp, start, strokes_w[0][0], approach_m * normal, settings.up_spacing_m)
    _add_strokes(wp, strokes_w, corner_sets, normal, lift_m, settings.up_spacing_m)
    points = np.concatenate(wp.pts)
    wp.breaks.add(0)
    wp.breaks.add(len(points) - 1)
    return PenPlan(
        points=points,
        pen_down=np.concatenate(wp.down).astype(bool),
        stroke_id=np.concatenate(wp.sid).astype(int),
        breaks=np.array(sorted(wp.breaks), int),
        normal=normal,
        m_per_px=float(m_per_px),
        n_strokes=len(strokes_w),
    )


def _heights(lift_m: float, approach_m: float | None) -> float:
    """The approach height (m) (default ``lift_m``), both checked positive."""
    if not (math.isfinite(lift_m) and lift_m > 0):
        raise InvalidPathError(f"lift height must be positive, got {lift_m!r}")
    approach_m = lift_m if approach_m is None else approach_m
    if not (math.isfinite(approach_m) and approach_m > 0):
        raise InvalidPathError(f"approach height must be positive, got {approach_m!r}")
    return approach_m


def _check_fits(uv_strokes: list[np.ndarray], area: WritingArea, m_per_px: float, margin_m: float) -> None:
    """OutsideAreaError unless every paper point (m, centred) lies ``margin_m`` inside the area."""
    all_uv = np.concatenate(uv_strokes)
    w, h = area.size_m
    extent = all_uv.max(axis=0) - all_uv.min(axis=0)
    inside = (np.abs(all_uv[:, 0]) <= 0.5 * w - margin_m) & (np.abs(all_uv[:, 1]) <= 0.5 * h - margin_m)
    if not np.all(inside):
        raise OutsideAreaError(
            f"the writing ({extent[0] * 1000:.0f} x {extent[1] * 1000:.0f} mm at {m_per_px * 1000:.3f} mm/px) "
            f"does not fit the writing area ({w * 1000:.0f} x {h * 1000:.0f} mm); write it smaller"
        )


def _strokes_in_world(
    uv_strokes: list[np.ndarray], area: WritingArea, settings: PlacementSettings
) -> tuple[list[np.ndarray], list[list[int]]]:
    """Each paper stroke resampled every ``spacing_m`` and put in the world frame ((M_i, 3), m),
    with its corner indices."""
    right, up = np.asarray(area.right, float), np.asarray(area.up, float)
    origin = np.asarray(area.centre, float)
    angle = math.radians(settings.corner_angle_deg)
    strokes_w = []
    corner_sets = []
    for uv in uv_strokes:
        r = _resample_stroke(uv, settings.spacing_m, settings.smoothing_m, angle)
        corner_sets.append(_corners(r, angle))
        strokes_w.append(origin + r[:, :1] * right + r[:, 1:2] * up)
    return strokes_w, corner_sets


@dataclass(eq=False)
class _Waypoints:
    """The pen plan under construction: point blocks, their pen flags and stroke ids, the breaks."""

    pts: list[np.ndarray] = field(default_factory=list)
    down: list[np.ndarray] = field(default_factory=list)
    sid: list[np.ndarray] = field(default_factory=list)
    breaks: set[int] = field(default_factory=set)
    count: int = 0

    def add(self, p: np.ndarray, is_down: bool, stroke: int) -> None:
        """Append points ``p`` (M, 3)."""
        self.pts.append(p)
        self.down.append(np.full(len(p), is_down))
        self.sid.append(np.full(len(p), stroke if is_down else -1))
        self.count += len(p)


def _add_approach(
    wp: _Waypoints, start: np.ndarray | None, first: np.ndarray, above: np.ndarray, spacing: float
) -> None:
    """From ``start`` (if any) to ``first + above`` over the first stroke's start, then down to it."""
    top = first + above
    if start is not None:
        start = np.asarray(start, float).reshape(3)
        if not np.all(np.isfinite(start)):
            raise InvalidPathError("start position must be finite")
        if np.linalg.norm(start - top) > 1e-9:
            wp.add(_line(start, top, spacing)[:-1], False, -1)
    wp.breaks.add(wp.count)  # top of the approach
    wp.add(_line(top, first, spacing)[:-1], False, -1)


def _add_strokes(
    wp: _Waypoints,
    strokes_w: list[np.ndarray],
    corner_sets: list[list[int]],
    normal: np.ndarray,
    lift_m: float,
    spacing: float,
) -> None:
    """The strokes with their breaks, the pen-up hops between them (``lift_m`` above the paper)
    and the final lift."""
    for i, stroke in enumerate(strokes_w):
        wp.breaks.add(wp.count)  # pen down
        for c in corner_sets[i]:
            wp.breaks.add(wp.count + c)
        wp.add(stroke, True, i)
        wp.breaks.add(wp.count - 1)  # pen up
        end = stroke[-1]
        if i + 1 < len(strokes_w):
            nxt = strokes_w[i + 1][0]
            if np.linalg.norm(nxt - end) < 1e-6:  # lift and come down on the same spot
                top = end + lift_m * normal
                wp.add(_line(end, top, spacing)[1:], False, -1)
                wp.breaks.add(wp.count - 1)
                wp.add(_line(top, nxt, spacing)[1:-1], False, -1)
            else:
                wp.add(_hop(end, nxt, normal, lift_m, spacing)[1:-1], False, -1)
        else:
            wp.add(_line(end, end + lift_m * normal, spacing)[1:], False, -1)


def place_on_paper(
    strokes_px: Sequence[np.ndarray],
    *,
    area: WritingArea,
    height_m: float,
    image_size_px: float = 40.0,
    start: np.ndarray | None = None,
    lift_m: float = 0.012,
    approach_m: float | None = None,
    settings: PlacementSettings = PlacementSettings(),
) -> PenPlan:
    """Place one digit (strokes in one image frame) centred in the writing area.

    The scale makes the ink ``height_m`` tall (see :func:`digit_scale`); the strokes'
    bounding-box centre goes to the centre of the area. Other parameters as in
    :func:`place_strokes`.
    """
    m_per_px = digit_scale(strokes_px, height_m, image_size_px)
    return place_strokes(
        strokes_px, area=area, m_per_px=m_per_px, start=start, lift_m=lift_m, approach_m=approach_m, settings=settings
    )
