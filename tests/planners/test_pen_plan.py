"""Placing pixel strokes on the paper: orientation, scale, centring, pen moves, breaks, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from planners.demo_paths import demo_digit, random_stroke
from planners.errors import InvalidPathError, OutsideAreaError
from planners.pen_plan import (
    PenPlan,
    PlacementSettings,
    _resample_stroke,
    _smoothing_spline,
    digit_scale,
    place_on_paper,
    place_strokes,
    strokes_to_paper,
)
from robots.registry import WritingArea, get_robot

AREA = get_robot("iiwa").writing_area
LIFT = 0.012


def _plan(strokes, **kw) -> PenPlan:
    kw.setdefault("height_m", 0.04)
    return place_on_paper(strokes, area=AREA, lift_m=LIFT, **kw)


def test_image_axes_read_correctly_from_the_robot_base():
    """Image +x goes to the reader's right (world -y), image +y (down) toward the reader (world -x)."""
    right = np.array([[10.0, 20.0], [30.0, 20.0]])
    down = np.array([[20.0, 10.0], [20.0, 30.0]])
    for stroke, expected in ((right, [0, -1, 0]), (down, [-1, 0, 0])):
        p = _plan([stroke], height_m=0.02).stroke_points(0)
        d = p[-1] - p[0]
        np.testing.assert_allclose(d / np.linalg.norm(d), expected, atol=1e-12)


def test_digit_is_centred_and_scaled_to_the_height(rng):
    stroke = demo_digit("3")
    plan = _plan([stroke], height_m=0.035)
    p = plan.stroke_points(0)
    lo, hi = p.min(axis=0), p.max(axis=0)
    np.testing.assert_allclose(0.5 * (lo + hi)[:2], AREA.centre[:2], atol=2e-4)
    # Height of the ink along the reader's up (world x), within the resampling of the curve.
    assert hi[0] - lo[0] == pytest.approx(0.035, rel=0.01)
    np.testing.assert_allclose(p[:, 2], AREA.z, atol=1e-15)
    assert plan.m_per_px == pytest.approx(digit_scale([stroke], 0.035))


def test_resampling_spacing_and_shape(rng):
    stroke = random_stroke(rng)
    settings = PlacementSettings(spacing_m=0.4e-3)
    plan = _plan([stroke], settings=settings)
    p = plan.stroke_points(0)
    steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
    assert steps.max() <= 0.4e-3 * 1.03
    assert np.median(steps) == pytest.approx(0.4e-3, rel=0.02)
    assert steps.min() > 1e-6  # no repeated waypoints (chords are shorter only across sharp turns)
    # Every input sample lies close to the resampled polyline (PCHIP keeps the shape).
    m = plan.m_per_px
    w = (
        AREA.centre
        + np.outer((stroke[:, 0] - 0.5 * (stroke[:, 0].min() + stroke[:, 0].max())) * m, AREA.right)
        + np.outer((0.5 * (stroke[:, 1].min() + stroke[:, 1].max()) - stroke[:, 1]) * m, AREA.up)
    )
    d = np.min(np.linalg.norm(w[:, None, :] - p[None, :, :], axis=2), axis=1)
    assert d.max() < 0.25e-3


def _curvature(p: np.ndarray) -> np.ndarray:
    """Signed curvature (1/m) of a planar polyline (N, >= 2) by central differences."""
    d1 = np.gradient(p[:, :2], axis=0)
    d2 = np.gradient(d1, axis=0)
    return (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.linalg.norm(d1, axis=1) ** 3


def test_strokes_are_smoothed_within_the_tolerance():
    """A 20 mm line running into a half circle of 10 mm radius (the curvature jumps 0 -> 100 /m,
    samples every 0.25 mm): the quintic smoothing spline passes within ``smoothing_m`` of every
    sample and spreads the jump (the largest curvature change between waypoints measured 20 /m
    against PCHIP's 42 /m); ``smoothing_m = 0`` is the PCHIP interpolant."""
    line = np.column_stack([np.arange(0.0, 20.0, 0.25), np.zeros(80)])
    a = np.arange(0.0, np.pi, 0.025)
    stroke = np.r_[line, np.column_stack([20.0 + 10.0 * np.sin(a), 10.0 - 10.0 * np.cos(a)])] + 5.0
    uv = strokes_to_paper([stroke], m_per_px=0.001)[0]
    chord = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(uv, axis=0), axis=1))]
    f = _smoothing_spline(uv, chord, 1e-5)
    assert f is not None
    dev = np.linalg.norm(f(chord) - uv, axis=1)
    assert dev.max() <= 1e-5 and dev.max() > 2e-6  # it does smooth, up to the tolerance
    jump, off = {}, {}
    dense = PchipInterpolator(chord, uv, axis=0)(np.linspace(0.0, chord[-1], 40001))  # 1.3 um apart
    for sm in (1e-5, 0.0):
        p = place_strokes([stroke], area=AREA, m_per_px=0.001, settings=PlacementSettings(smoothing_m=sm))
        jump[sm] = np.abs(np.diff(_curvature(p.stroke_points(0))[5:-5])).max()
        r = _resample_stroke(uv, 0.5e-3, sm)
        off[sm] = np.min(np.linalg.norm(r[:, None, :] - dense[None, :, :], axis=2), axis=1).max()
    assert jump[1e-5] < 0.6 * jump[0.0]
    assert off[0.0] < 1e-6 < off[1e-5] <= 1.5e-5  # smoothing 0: on the PCHIP curve
    with pytest.raises(InvalidPathError, match="smoothing"):
        PlacementSettings(smoothing_m=-1e-5)


def test_a_cusp_cuts_the_smoothing_and_nothing_rings():
    """A hairpin (out 20 mm, back 0.05 mm beside it: a 169 degree turn at one sample; at the
    cusps of the random test strokes one spline through the whole stroke overshot the PCHIP
    curve by 0.14-0.34 mm): the stroke is smoothed on either side of the cusp, every waypoint within 2 x ``smoothing_m`` of the PCHIP curve (plus
    the 1.3 um of its dense sampling), the cusp sample itself a waypoint and a corner."""
    out = np.column_stack([np.arange(0.0, 20.0, 0.25) ** 1.02, 0.02 * np.sin(np.arange(80) / 9.0)])
    back = out[::-1][1:] + [0.0, 0.05]
    stroke = np.r_[out, back] + 5.0
    uv = strokes_to_paper([stroke], m_per_px=0.001)[0]
    chord = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(uv, axis=0), axis=1))]
    dense = PchipInterpolator(chord, uv, axis=0)(np.linspace(0.0, chord[-1], 40001))
    r = _resample_stroke(uv, 0.5e-3, 1e-5, np.radians(35.0))
    off = np.min(np.linalg.norm(r[:, None, :] - dense[None, :, :], axis=2), axis=1)
    assert off.max() <= 2e-5 + 1.5e-6
    assert np.min(np.linalg.norm(r - uv[79], axis=1)) == 0.0  # the cusp sample
    plan = place_strokes([stroke], area=AREA, m_per_px=0.001)
    assert len(plan.breaks) >= 4  # ends, pen events and the cusp


def test_pen_moves_approach_hop_and_lift():
    a = np.array([[10.0, 10.0], [15.0, 12.0], [20.0, 10.0]])
    b = np.array([[25.0, 30.0], [30.0, 25.0]])
    start = np.asarray(AREA.centre) + [0, 0, 0.05]
    plan = _plan([a, b], start=start)
    pts, down = plan.points, plan.pen_down
    np.testing.assert_allclose(pts[0], start)
    assert plan.n_strokes == 2 and set(plan.stroke_id[down]) == {0, 1}
    assert np.all(plan.stroke_id[~down] == -1)
    # On the paper while down, above it while up.
    np.testing.assert_allclose(pts[down, 2], AREA.z, atol=1e-15)
    assert np.all(pts[~down, 2] > AREA.z)
    # The pen comes down vertically onto the first stroke from lift height.
    first = np.flatnonzero(down)[0]
    above = pts[first - 1]
    np.testing.assert_allclose(above[:2], pts[first, :2], atol=1e-12)
    # The hop between strokes peaks at the lift height.
    s0_end = np.flatnonzero(plan.stroke_id == 0)[-1]
    s1_start = np.flatnonzero(plan.stroke_id == 1)[0]
    hop = pts[s0_end + 1 : s1_start]
    assert hop[:, 2].max() - AREA.z == pytest.approx(LIFT, rel=0.01)
    # Final lift straight up by the lift height.
    np.testing.assert_allclose(pts[-1] - pts[np.flatnonzero(down)[-1]], [0, 0, LIFT], atol=1e-12)
    # Pen events and the approach top are breaks.
    for i in (0, len(pts) - 1, first, s0_end, s1_start, np.flatnonzero(down)[-1]):
        assert i in plan.breaks
    pieces, flags = plan.pieces(), plan.piece_pen_down()
    assert sum(flags) == 2 and len(pieces) == len(flags) == len(plan.breaks) - 1


def test_corners_become_breaks():
    plan = _plan([demo_digit("4")])
    idx = np.flatnonzero(plan.pen_down)
    inner = [b for b in plan.breaks if idx[0] < b < idx[-1]]
    assert len(inner) >= 2  # the "4" turns sharply twice
    smooth = _plan([demo_digit("0")])
    idx = np.flatnonzero(smooth.pen_down)
    assert not [b for b in smooth.breaks if idx[0] < b < idx[-1]]


def test_degenerate_strokes():
    dot = np.array([[20.0, 20.0]])
    plan = _plan([dot])
    assert plan.pen_down.sum() == 1
    same = np.array([[20.0, 20.0]] * 5)
    assert _plan([same]).pen_down.sum() == 1
    # Two strokes meeting at a point: lift straight up and come down again.
    a = np.array([[10.0, 10.0], [20.0, 20.0]])
    b = np.array([[20.0, 20.0], [30.0, 10.0]])
    plan = _plan([a, b])
    e = np.flatnonzero(plan.stroke_id == 0)[-1]
    s = np.flatnonzero(plan.stroke_id == 1)[0]
    up = plan.points[e : s + 1]
    np.testing.assert_allclose(up[:, :2] - up[0, :2], 0.0, atol=1e-12)
    top = e + int(np.argmax(up[:, 2]))
    assert top in plan.breaks and plan.points[top, 2] == pytest.approx(AREA.z + LIFT)
    # A flat dash is scaled as if it were half the image tall.
    dash = np.array([[10.0, 20.0], [30.0, 20.0]])
    assert digit_scale([dash], 0.04) == pytest.approx(0.04 / 20.0)


@pytest.mark.parametrize(
    "strokes",
    [
        [],
        [np.zeros((0, 2))],
        [np.zeros((3, 3))],
        [np.array([[1.0, np.nan]])],
        [np.array([[1.0, np.inf], [2, 2]])],
        ["abc"],
    ],
    ids=["empty", "no-points", "3-columns", "nan", "inf", "text"],
)
def test_bad_strokes_are_typed_errors(strokes):
    with pytest.raises(InvalidPathError) as err:
        _plan(strokes)
    assert err.value.exit_code == 2


@pytest.mark.parametrize("height", [0.0, -0.01, float("nan"), float("inf")])
def test_bad_heights(height):
    with pytest.raises(InvalidPathError):
        _plan([demo_digit("3")], height_m=height)


def test_writing_too_large_for_the_paper():
    with pytest.raises(OutsideAreaError) as err:
        _plan([demo_digit("8")], height_m=0.5)
    assert err.value.exit_code == 2
    assert "writing area" in str(err.value)


def test_several_digits_in_one_frame_keep_their_layout():
    """A number: strokes in one pixel frame, a fixed scale, the layout centred."""
    three = demo_digit("3")
    one = demo_digit("1") + [40.0, 0.0]
    m = 0.001
    plan = place_strokes([three, one], area=AREA, m_per_px=m, lift_m=LIFT)
    p0, p1 = plan.stroke_points(0), plan.stroke_points(1)

    def box_centre(p):
        return 0.5 * (p.min(axis=0) + p.max(axis=0))

    # The digits keep their pixel offsets, scaled, along the reader's right (world -y).
    shift = (box_centre(p1) - box_centre(p0)) @ np.asarray(AREA.right)
    expected = (box_centre(one) - box_centre(three))[0] * m
    assert shift == pytest.approx(expected, abs=2e-4)
    both = np.vstack([p0, p1])
    np.testing.assert_allclose(0.5 * (both.min(0) + both.max(0))[:2], AREA.centre[:2], atol=3e-4)


def test_rotated_area():
    """Placement is generic over the area's frame (here the paper turned 90 degrees)."""
    area = WritingArea(centre=(0.5, 0.1, 0.2), right=(1.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))
    plan = place_on_paper([np.array([[10.0, 20.0], [30.0, 20.0]])], area=area, height_m=0.02, lift_m=0.01)
    d = plan.stroke_points(0)[-1] - plan.stroke_points(0)[0]
    np.testing.assert_allclose(d / np.linalg.norm(d), [1, 0, 0], atol=1e-12)
    assert np.all(plan.points[:, 2] >= 0.2 - 1e-15)


def test_same_input_same_plan(rng):
    s = random_stroke(rng)
    a, b = _plan([s]), _plan([s.copy()])
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.breaks, b.breaks)


def test_from_points_marks_pen_events():
    pts = np.array([[0.5, 0, 0.02], [0.5, 0, 0.001], [0.51, 0, 0.001], [0.51, 0, 0.02]])
    plan = PenPlan.from_points(pts, pen_down=[False, True, True, False])
    np.testing.assert_array_equal(plan.breaks, [0, 1, 2, 3])
    np.testing.assert_array_equal(PenPlan.from_points(pts, breaks=np.array([1])).breaks, [0, 1, 3])
    assert plan.piece_pen_down() == [False, True, False]
    with pytest.raises(InvalidPathError):
        PenPlan.from_points(np.zeros((3, 2)))
