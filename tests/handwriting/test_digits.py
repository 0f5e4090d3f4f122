"""Synthetic digit shapes, timing, rasterising and affine jitter (handwriting.digits)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from scipy import ndimage
from scipy.interpolate import PchipInterpolator

from handwriting import digits as D
from handwriting.errors import DatasetError

N_POINTS = (17, 5, 14, 17, 7, 16, 25, 5, 33, 26)


def _sample_bilinear(img: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Image values at pixel points (x, y) in the package convention (centres at c + 0.5)."""
    mx = (pts[:, 0] - 0.5).astype(np.float32)[None]
    my = (pts[:, 1] - 0.5).astype(np.float32)[None]
    return cv2.remap(np.ascontiguousarray(img, np.float32), mx, my, cv2.INTER_LINEAR)[0]


def _brute_render(traj: np.ndarray, width: np.ndarray, size: int, antialias: bool) -> np.ndarray:
    """Reference rasteriser: distance from every pixel centre to every segment."""
    c = np.stack(np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5), axis=-1).reshape(-1, 1, 2)
    p, q = traj[:-1], traj[1:]
    d = q - p
    u = np.clip(((c - p) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-300), 0, 1)
    dist = np.linalg.norm(c - (p + u[..., None] * d), axis=-1)
    w = width[:-1] + u * (width[1:] - width[:-1])
    if antialias:
        return np.clip(w + 0.5 - dist, 0, 1).max(axis=1).reshape(size, size)
    return (dist <= w).any(axis=1).astype(np.float32).reshape(size, size)


@pytest.mark.parametrize("digit", range(10))
def test_control_points_shape_and_centring(digit):
    rng = np.random.default_rng(digit)
    pts = D.control_points(digit, rng)
    assert pts.shape == (N_POINTS[digit], 2)
    np.testing.assert_allclose(pts.min(0) + pts.max(0), 0.0, atol=1e-12)  # centred on its box
    w, h = pts.max(0) - pts.min(0)
    assert 3.3 < h < 4.7, h  # about 4 units tall
    assert (0.3 if digit == 1 else 1.3) < w < 3.5, w


@pytest.mark.parametrize("digit", range(10))
def test_trajectory_in_frame_and_min_jerk_timed(digit):
    rng = np.random.default_rng(100 + digit)
    cp = D.control_points(digit, np.random.default_rng(100 + digit))
    tr = D.digit_trajectory(digit, rng)
    assert tr.shape == (301, 2) and tr.dtype == np.float64
    assert np.all(tr > 2) and np.all(tr < 38)
    # Starts and ends at the first and last control points, mapped to pixels (y flips).
    np.testing.assert_allclose(tr[0], D.units_to_pixels(cp[0]), atol=1e-12)
    np.testing.assert_allclose(tr[-1], D.units_to_pixels(cp[-1]), atol=1e-12)
    # Passes through every control point (dense samples: spacing below 0.5 px).
    step = np.linalg.norm(np.diff(tr, axis=0), axis=1)
    assert step.max() < 0.5
    gap = np.linalg.norm(tr[None] - D.units_to_pixels(cp)[:, None], axis=-1).min(1)
    assert gap.max() < 0.3, gap.max()
    # Minimum-jerk timing: starts and stops at rest, fastest in the middle.
    assert step[0] < 1e-3 and step[-1] < 1e-3
    assert step[:10].max() < 0.2 * step[100:200].mean()


def test_minimum_jerk_profile():
    s = D.minimum_jerk(301)
    assert s[0] == 0.0 and s[-1] == 1.0 and abs(s[150] - 0.5) < 1e-12
    assert np.all(np.diff(s) > 0)
    v = np.gradient(s, 1 / 300)
    assert abs(v[150] - 1.875) < 1e-3  # peak speed 15/8 of the mean
    with pytest.raises(DatasetError):
        D.minimum_jerk(1)


def test_units_to_pixels_mapping():
    np.testing.assert_allclose(D.units_to_pixels([0.0, 0.0]), [20.0, 20.0])
    np.testing.assert_allclose(D.units_to_pixels([[7.0, 3.5]]), [[60.0, 0.0]])  # y up -> rows down


def test_same_rng_same_digit_other_rng_other_digit():
    a = D.digit_trajectory(3, np.random.default_rng(7))
    b = D.digit_trajectory(3, np.random.default_rng(7))
    c = D.digit_trajectory(3, np.random.default_rng(8))
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.1


@pytest.mark.parametrize("bad", [-1, 10, 2.0, "3", True, None])
def test_bad_digit_raises(bad):
    with pytest.raises(DatasetError, match="0-9"):
        D.control_points(bad, np.random.default_rng(0))


def test_batched_pchip_equals_scipy(rng):
    """The vectorised pchip is MATLAB's / SciPy's Fritsch-Carlson pchip over chord length."""
    strokes = [D.control_points(d, rng) for d in range(10) for _ in range(5)]
    strokes += [rng.normal(size=(k, 2)) for k in (2, 3, 4, 9)]  # short strokes, sign changes
    strokes.append(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0]]))  # flat secants
    got = D.interpolate_strokes(strokes)
    s = D.minimum_jerk(301)
    for p, g in zip(strokes, got):
        want = PchipInterpolator(D.chord_parameter(p), p, axis=0)(s)
        np.testing.assert_allclose(g, want, atol=1e-12)


def test_duplicate_control_points_are_dropped():
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    tr = D.interpolate_stroke(pts, 50)
    assert tr.shape == (50, 2) and np.all(np.isfinite(tr))
    with pytest.raises(DatasetError):
        D.interpolate_stroke(np.zeros((3, 2)))


# --- rasterising ----------------------------------------------------------------------------


@pytest.mark.parametrize("antialias", [False, True])
def test_render_matches_brute_force_distance(rng, antialias):
    trajs = np.stack([D.digit_trajectory(d, rng) for d in (0, 4, 8)])
    trajs[1] += 0.37  # off the half-pixel grid
    widths = np.stack([np.full(301, 1.0), np.full(301, 1.7), 1.0 + 1.5 * np.linspace(0, 1, 301) ** 2])
    got = D.render_trajectories(trajs, widths, antialias=antialias)
    assert got.shape == (3, 40, 40) and got.dtype == np.float32
    for i in range(3):
        want = _brute_render(trajs[i], widths[i], 40, antialias)
        np.testing.assert_allclose(got[i], want, atol=1e-6)


def test_render_hard_edge_is_distance_le_width():
    # A horizontal segment on a row of pixel centres: width 1 inks exactly 3 rows (<= is inclusive).
    tr = np.array([[[5.5, 20.5], [30.5, 20.5]]])
    img = D.render_trajectories(tr, 1.0)[0]
    rows = np.nonzero(img.any(axis=1))[0]
    assert rows.tolist() == [19, 20, 21]
    cols = np.nonzero(img[20])[0]
    assert cols.min() == 4 and cols.max() == 31  # round caps of radius 1
    assert img.sum() == pytest.approx(3 * 26 + 2 * 1)  # 26 columns x 3 rows + the cap tips


def test_render_degenerate_paths():
    dot = D.render_trajectories(np.array([[[10.5, 10.5]]]), 1.0)[0]  # one sample: a disc
    assert dot.sum() == 5 and dot[10, 10] == 1
    still = D.render_trajectories(np.full((1, 301, 2), 10.5), 1.0)[0]  # zero-length segments
    np.testing.assert_array_equal(still, dot)
    outside = D.render_trajectories(np.array([[[-20.0, -20.0], [-10.0, -5.0]]]), 1.0)[0]
    assert outside.sum() == 0
    with pytest.raises(DatasetError):
        D.render_trajectories(np.zeros((301, 2)), 1.0)  # not a batch
    with pytest.raises(DatasetError):
        D.render_trajectories(np.zeros((1, 301, 2)), 0.0)
    with pytest.raises(DatasetError):
        D.render_trajectories(np.full((1, 3, 2), np.nan), 1.0)


def test_render_trajectory_single_and_variable_width(rng):
    tr = D.digit_trajectory(2, rng)
    img = D.render_trajectory(tr)
    assert img.shape == (40, 40) and img.dtype == np.float32
    assert 0.0 <= img.min() and img.max() <= 1.0
    thin_ink = (img > 0.5).sum()
    thick = D.render_variable_width(tr, np.random.default_rng(1), width_range=(1.5, 2.0))
    assert thick.shape == (40, 40) and 0.0 <= thick.min() and thick.max() <= 1.0
    # Strokes of radius 1.5-2 px hold 1.5-2.2 times the ink of radius 1 (ends and overlaps aside).
    assert 1.4 * thin_ink < (thick > 0.5).sum() < 2.6 * thin_ink
    # Per-sample width: a stroke that widens along the path has more ink near its end.
    widen = D.render_trajectory(np.array([[5.5, 20.5], [34.5, 20.5]]), width=np.array([0.6, 3.0]), sigma=0)
    assert widen[:, :10].sum() < widen[:, 30:].sum()
    with pytest.raises(DatasetError):
        D.render_variable_width(tr, rng, width_range=(2.0, 1.0))


def test_gaussian_filter_matches_matlab_sized_kernel(rng):
    img = rng.random((2, 40, 40)).astype(np.float32)
    got = D.gaussian_filter(img, 1.0)
    want = ndimage.gaussian_filter(img.astype(np.float64), (0, 1.0, 1.0), mode="nearest", truncate=2.0)
    np.testing.assert_allclose(got, want, atol=1e-5)
    np.testing.assert_array_equal(D.gaussian_filter(img, 0.0), img)
    # The authors' sigma 0.1 leaves a 0/1 image practically unchanged.
    ink = (img > 0.5).astype(np.float32)
    assert np.abs(D.gaussian_filter(ink, 0.1) - ink).max() < 1e-12


def test_salt_and_pepper_only_on_foreground():
    img = np.zeros((40, 40), np.float32)
    img[:, :20] = 1.0
    out = D.salt_and_pepper(img, np.random.default_rng(0), 0.3)
    np.testing.assert_array_equal(out[:, 20:], 0.0)  # background untouched
    frac_pepper = (out[:, :20] == 0).mean()
    assert abs(frac_pepper - 0.15) < 0.04  # half of 30 % become 0, half become (stay) 1
    np.testing.assert_array_equal(D.salt_and_pepper(img, np.random.default_rng(0), 0.0), img)
    with pytest.raises(DatasetError):
        D.salt_and_pepper(img, np.random.default_rng(0), 1.5)


# --- affine ---------------------------------------------------------------------------------


def test_random_affine_ranges():
    rng = np.random.default_rng(5)
    mats = np.stack([D.random_affine(rng) for _ in range(2000)])
    assert mats.shape == (2000, 2, 3)
    centre = np.array([20.0, 20.0])
    moved = np.stack([D.apply_affine(m, centre) for m in mats]) - centre
    assert np.abs(moved).max() <= 3.0 + 1e-12 and np.abs(moved).max() > 2.9  # translation U * 3 px
    det = np.linalg.det(mats[:, :, :2])
    assert det.min() >= 0.9**2 - 1e-12 and det.max() <= 1.1**2 + 1e-12
    # Rotation of the x axis: within 8 deg plus what shear and anisotropic scale add.
    ang = np.degrees(np.arctan2(mats[:, 1, 0], mats[:, 0, 0]))
    assert np.abs(ang).max() < 8.0 + 7.0 and np.abs(ang).max() > 7.0


def test_warp_moves_content_like_apply_affine():
    blob = np.zeros((40, 40), np.float32)
    p = np.array([14.3, 22.8])
    yy, xx = np.mgrid[0:40, 0:40] + 0.5
    blob = np.exp(-((xx - p[0]) ** 2 + (yy - p[1]) ** 2) / (2 * 1.5**2)).astype(np.float32)
    A = D.random_affine(np.random.default_rng(11))
    out = D.warp_images(blob, A)
    cen = np.array([(out * xx).sum(), (out * yy).sum()]) / out.sum()
    np.testing.assert_allclose(cen, D.apply_affine(A, p), atol=0.05)


def test_ink_lies_under_the_transformed_trajectory():
    """The affine moves image and path alike: the image is bright along the stored path,
    and not along the path before the transform."""
    seeds = [np.random.SeedSequence(3, spawn_key=(i,)) for i in range(60)]
    labels = np.arange(60) % 10
    imgs, trajs = D.digit_samples(labels, seeds)
    _, plain = D.digit_samples(labels, seeds, D.DigitStyle(affine=False))
    on = np.array([_sample_bilinear(i, t).mean() for i, t in zip(imgs, trajs)])
    off = np.array([_sample_bilinear(i, t).mean() for i, t in zip(imgs, plain)])
    assert on.mean() > 0.88 and on.min() > 0.8, (on.mean(), on.min())
    assert off.mean() < 0.5, off.mean()
    assert np.abs(trajs - plain).max() > 1.0


# --- whole samples --------------------------------------------------------------------------


def test_digit_samples_are_reproducible_and_batch_independent():
    seeds = [np.random.SeedSequence(9, spawn_key=(k,)) for k in range(12)]
    labels = np.arange(12) % 10
    imgs, trajs = D.digit_samples(labels, seeds)
    assert imgs.shape == (12, 40, 40) and imgs.dtype == np.float32
    assert trajs.shape == (12, 301, 2)
    assert imgs.min() >= 0.0 and imgs.max() == 1.0
    img5, tr5 = D.digit_sample(int(labels[5]), seeds[5])
    np.testing.assert_array_equal(img5, imgs[5])
    np.testing.assert_array_equal(tr5, trajs[5])
    again, _ = D.digit_samples(labels, seeds)
    np.testing.assert_array_equal(again, imgs)


def test_style_options_change_only_what_they_should():
    seeds = [np.random.SeedSequence(4, spawn_key=(k,)) for k in range(10)]
    labels = np.arange(10)
    base_img, base_tr = D.digit_samples(labels, seeds)
    sp_img, sp_tr = D.digit_samples(labels, seeds, D.DigitStyle(salt_pepper=0.2))
    np.testing.assert_array_equal(sp_tr, base_tr)  # noise never moves the path
    assert 0 < (np.abs(sp_img - base_img) > 0.5).mean() < 0.05
    wide_img, wide_tr = D.digit_samples(labels, seeds, D.DigitStyle(width=1.5, width_jitter=0.5, sigma=0.5))
    np.testing.assert_array_equal(wide_tr, base_tr)
    assert (wide_img > 0.5).sum() > (base_img > 0.5).sum()


@pytest.mark.parametrize(
    "kwargs",
    [dict(width=0.0), dict(width=1.0, width_jitter=1.0), dict(sigma=-1.0), dict(salt_pepper=2.0), dict(width=math.nan)],
)
def test_bad_style_raises(kwargs):
    with pytest.raises(DatasetError):
        D.DigitStyle(**kwargs)


def test_apply_affine_checks_shape():
    with pytest.raises(DatasetError):
        D.apply_affine(np.eye(3), np.zeros((4, 2)))
