"""Reading any image and preprocessing it into the network input (handwriting.images)."""

from __future__ import annotations

import gzip
import importlib.util
import io
import os
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from handwriting import digits as D, image_files, images as I, segment as S
from handwriting.errors import (
    BlankImageError,
    HandwriteError,
    ImageNotFoundError,
    ImageTooLargeError,
    ImageUnreadableError,
    NoDigitsError,
    NotAnImageError,
)

REPO = Path(__file__).resolve().parents[2]
MNIST = REPO.parent / "shared" / "data" / "mnist" / "t10k-images-idx3-ubyte.gz"
TARGET_H = I.DIGIT_HEIGHT_PX


# ------------------------------------------------------------------------------------------
# Making images a person might make
# ------------------------------------------------------------------------------------------


def digit_path(
    digit: int,
    seed: int,
    *,
    size: int,
    height: float,
    angle_deg: float = 0.0,
    centre: tuple[float, float] | None = None,
) -> np.ndarray:
    """A synthetic digit's pen path (301, 2), scaled so its 40 x 40 frame becomes ``height``
    digit-heights..., i.e. scaled about (20, 20) by height / 22.86, rotated, placed at centre."""
    traj = D.digit_trajectory(digit, np.random.default_rng(seed))
    k = height / TARGET_H
    th = np.deg2rad(angle_deg)
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    c = np.array(centre if centre is not None else (size / 2, size / 2))
    return (traj - 20.0) @ R.T * k + c


def draw(
    path: np.ndarray, shape: tuple[int, int], width: float, *, ink: int = 0, paper: int = 255, channels: int = 3
) -> np.ndarray:
    """A round pen of ``width`` px along ``path`` (pixel centres at c + 0.5), anti-aliased with
    exact distances (the package's renderer), on a uint8 page of ``shape`` (H, W)."""
    h, w = shape
    cover = D.render_trajectories(
        np.asarray(path, dtype=np.float64)[None], width / 2.0, size=max(h, w), antialias=True
    )[0, :h, :w]
    img = np.round(paper + (ink - paper) * cover).astype(np.uint8)
    return np.repeat(img[..., None], channels, axis=2) if channels > 1 else img


def along(x: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Bilinear samples of image ``x`` at continuous pixel points ``pts`` (N, 2)."""
    p = (pts - 0.5).astype(np.float32)
    return cv2.remap(x, p[:, 0], p[:, 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT).ravel()


def path_length(p: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def to_network(A: np.ndarray, path: np.ndarray) -> np.ndarray:
    return I.map_points(I.invert_affine(A), path)


def same_transform(A: np.ndarray, B: np.ndarray, tol_px: float) -> bool:
    """Do A and B map the network frame to the same place, within ``tol_px`` network pixels?"""
    grid = np.stack(np.meshgrid([0.0, 20.0, 40.0], [0.0, 20.0, 40.0]), axis=-1).reshape(-1, 2)
    d = np.linalg.norm(I.map_points(A, grid) - I.map_points(B, grid), axis=1) / abs(A[0, 0])
    return bool(d.max() <= tol_px)


def write(tmp_path: Path, name: str, arr: np.ndarray, **kw) -> Path:
    p = tmp_path / name
    Image.fromarray(arr).save(p, **kw)
    return p


@pytest.fixture(scope="module")
def three() -> tuple[np.ndarray, np.ndarray]:
    """A 600 x 600 RGB black-on-white '3', 24 px pen, rotated 5 degrees, and its path."""
    path = digit_path(3, 7, size=600, height=400, angle_deg=5.0)
    return draw(path, (600, 600), 24), path


# ------------------------------------------------------------------------------------------
# Bad input: every kind raises a typed error with one line, exit code 2
# ------------------------------------------------------------------------------------------


def png_header_only(w: int, h: int) -> bytes:
    """A PNG whose header claims w x h pixels, followed by garbage image data."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", b"not really deflate") + chunk(b"IEND", b"")


def png_bytes(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(arr).save(buf, format="PNG")
    return buf.getvalue()


def put(d: Path, name: str, data: bytes | str) -> Path:
    p = d / name
    p.write_bytes(data) if isinstance(data, bytes) else p.write_text(data)
    return p


def folder(d: Path) -> Path:
    (d / "folder.png").mkdir()
    return d / "folder.png"


BAD_FILES = {
    "missing": (lambda d: d / "nope.png", ImageNotFoundError),
    "directory": (folder, ImageNotFoundError),
    "empty": (lambda d: put(d, "empty.png", b""), NotAnImageError),
    "text": (lambda d: put(d, "text.png", "hello, not a picture\n"), NotAnImageError),
    "truncated": (
        lambda d: put(
            d, "cut.png", png_bytes(np.random.default_rng(0).integers(0, 255, (200, 200), dtype=np.uint8))[:5000]
        ),
        NotAnImageError,
    ),
    "1x1": (lambda d: write(d, "dot.png", np.zeros((1, 1), np.uint8)), BlankImageError),
    "blank-white": (lambda d: write(d, "white.png", np.full((300, 400, 3), 255, np.uint8)), BlankImageError),
    "blank-black": (lambda d: write(d, "black.png", np.zeros((300, 400), np.uint8)), BlankImageError),
    "constant-grey": (lambda d: write(d, "grey.png", np.full((300, 400), 128, np.uint8)), BlankImageError),
    "huge-30000": (lambda d: put(d, "huge.png", png_header_only(30000, 30000)), ImageTooLargeError),
    "over-cap-8000": (lambda d: put(d, "big.png", png_header_only(8000, 8000)), ImageTooLargeError),
}


@pytest.mark.parametrize("kind", sorted(BAD_FILES))
def test_bad_files_raise_typed_one_line_errors(tmp_path, kind):
    make, exc = BAD_FILES[kind]
    path = make(tmp_path)
    if kind.startswith("blank") or kind == "constant-grey":
        assert I.read_image(path).shape == (300, 400)  # a valid image, only blank
    blank_page = kind.startswith("blank") or kind == "constant-grey"
    for call in (I.preprocess,) if blank_page else (I.preprocess, I.read_image, I.ink_mask):
        with pytest.raises(exc) as info:
            call(path)
        assert isinstance(info.value, HandwriteError) and info.value.exit_code == 2
        msg = str(info.value)
        assert msg and "\n" not in msg
        assert str(path) in msg


def test_huge_image_is_refused_from_the_header_before_decoding(tmp_path):
    # The IDAT data is garbage: decoding would raise NotAnImageError, so TooLarge proves the
    # refusal came from the header. 10000 x 10000 also trips PIL's decompression-bomb warning
    # (89 MP) when our own cap is set above it.
    p = tmp_path / "bomb.png"
    p.write_bytes(png_header_only(10000, 10000))
    with pytest.raises(ImageTooLargeError, match="MP"):
        I.preprocess(p)
    with pytest.raises(ImageTooLargeError):
        I.preprocess(p, settings=I.PreprocessSettings(max_pixels=200_000_000))
    # A small garbage PNG is decoded and fails as not an image.
    q = tmp_path / "small_garbage.png"
    q.write_bytes(png_header_only(100, 100))
    with pytest.raises(NotAnImageError):
        I.preprocess(q)


def test_unreadable_file(tmp_path, monkeypatch, three):
    p = write(tmp_path, "secret.png", three[0])
    if os.geteuid() != 0:  # root reads anything: simulate below as well
        p.chmod(0)
        try:
            with pytest.raises(ImageUnreadableError, match="permission"):
                I.preprocess(p)
        finally:
            p.chmod(0o644)

    def deny(path):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(image_files, "_open_file", deny)
    with pytest.raises(ImageUnreadableError, match="permission denied") as info:
        I.preprocess(p)
    assert info.value.exit_code == 2 and isinstance(info.value, PermissionError)


@pytest.mark.parametrize(
    "arr, exc",
    [
        (np.zeros((50, 50, 5), np.uint8), NotAnImageError),
        (np.zeros((50,), np.uint8), NotAnImageError),
        (np.full((50, 50), np.nan, np.float32), NotAnImageError),
        (np.full((50, 50), 3.0), NotAnImageError),
        (np.full((50, 50), -7, np.int32), NotAnImageError),
        (np.zeros((50, 50), object), NotAnImageError),
        (np.zeros((5, 500), np.uint8), BlankImageError),
        (np.full((64, 64), 0.5, np.float32), BlankImageError),
    ],
    ids=["5-channels", "1-d", "nan", "float>1", "negative-int", "object", "too-thin", "constant-float"],
)
def test_bad_arrays(arr, exc):
    with pytest.raises(exc) as info:
        I.preprocess(arr)
    assert "\n" not in str(info.value) and info.value.exit_code == 2


def test_not_an_image_object():
    with pytest.raises(NotAnImageError, match="expected an image path"):
        I.preprocess(12345)  # type: ignore[arg-type]
    with pytest.raises(ImageNotFoundError):
        I.preprocess("")


def test_blank_pages_with_texture_noise_and_light_gradients(rng):
    yy, xx = np.mgrid[0:480, 0:640] / 640.0
    pages = {
        "noisy-white": 0.92 + rng.normal(0, 0.04, yy.shape),
        "lighting-gradient": 0.95 - 0.5 * xx,
        "gradient-and-noise": 0.95 - 0.4 * yy + rng.normal(0, 0.03, yy.shape),
        "vignette": 0.95 - 0.35 * ((xx - 0.5) ** 2 + (yy - 0.375) ** 2) * 2,
        "dark-noisy": 0.08 + rng.normal(0, 0.04, yy.shape),
    }
    for page in pages.values():
        img = (np.clip(page, 0, 1) * 255).astype(np.uint8)
        with pytest.raises(BlankImageError):
            I.preprocess(img)
        # and as a JPEG, with its block noise
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 60])
        with pytest.raises(BlankImageError):
            I.preprocess(cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE))


def test_only_specks_is_blank(rng):
    img = np.full((400, 400), 255, np.uint8)
    for x, y in rng.integers(20, 380, size=(6, 2)):
        cv2.circle(img, (int(x), int(y)), 2, 0, -1)
    with pytest.raises(BlankImageError, match="specks"):
        I.preprocess(img)


def test_settings_are_validated():
    with pytest.raises(ValueError, match="target_height_px"):
        I.PreprocessSettings(target_height_px=45.0)
    with pytest.raises(ValueError, match="stroke_width_px"):
        I.PreprocessSettings(stroke_width_px=0.0)
    with pytest.raises(ValueError, match="supersample"):
        I.PreprocessSettings(supersample=0)
    with pytest.raises(ValueError, match="min_contrast"):
        I.PreprocessSettings(min_contrast=1.5)


# ------------------------------------------------------------------------------------------
# Geometry: the known pen path comes back through the transform
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("digit", range(10))
def test_known_path_lies_on_the_ink_and_has_the_target_height(digit):
    angle = (-1) ** digit * (3.0 + digit * 0.5)
    path = digit_path(digit, 100 + digit, size=600, height=380, angle_deg=angle, centre=(310, 290))
    img = draw(path, (600, 600), 22)
    x, A = I.preprocess(img, return_transform=True)
    assert x.shape == (40, 40) and x.dtype == np.float32
    assert 0.0 <= x.min() and x.max() <= 1.0 and x.max() > 0.9
    q = to_network(A, path)
    vals = along(x, q)
    assert vals.mean() > 0.85, vals.mean()
    assert np.quantile(vals, 0.05) > 0.5
    lo, hi = q.min(axis=0), q.max(axis=0)
    assert abs((hi[1] - lo[1]) - TARGET_H) < 0.6  # the pen path is the target height
    assert np.allclose((lo + hi) / 2, 20.0, atol=0.5)  # centred on its bounding box
    # and nothing far from the path is inked
    dist = (
        cv2.distanceTransform(
            (draw(q * 4, (160, 160), 1, ink=0, paper=255, channels=1) > 127).astype(np.uint8), cv2.DIST_L2, 5
        )
        / 4.0
    )
    far = dist.reshape(40, 4, 40, 4).min(axis=(1, 3)) > 2.0
    assert x[far].max() < 0.05


@pytest.mark.parametrize("pen", [3, 12, 40])
def test_same_digit_any_size_and_pen_gives_the_training_image(pen):
    """A big digit written with any pen comes back as the synthetic digit at 40 x 40."""
    traj = D.digit_trajectory(5, np.random.default_rng(11))  # the network's own frame
    path = (traj - 20.0) * (300 / TARGET_H) + np.array([400.0, 260.0])
    img = draw(path, (520, 800), pen)
    x, A = I.preprocess(img, return_transform=True)
    q = to_network(A, path)
    # preprocess sizes every digit to the mean synthetic height: compare with that digit
    lo, hi = traj.min(axis=0), traj.max(axis=0)
    want = (traj - (lo + hi) / 2) * (TARGET_H / (hi[1] - lo[1])) + 20.0
    err = np.linalg.norm(q - want, axis=1)
    assert err.mean() < 0.3 and err.max() < 0.6, (err.mean(), err.max())
    ref = D.render_trajectory(want, width=1.0, sigma=0.1)  # the training look
    inter = np.minimum(x, ref).sum()
    union = np.maximum(x, ref).sum()
    assert inter / union > 0.6
    assert abs(x.sum() - ref.sum()) / ref.sum() < 0.15


def test_stroke_width_of_the_output_follows_the_setting(three):
    img, path = three
    for w in (1.5, 2.0, 3.0, 4.0):
        x, A = I.preprocess(img, return_transform=True, settings=I.PreprocessSettings(stroke_width_px=w))
        width = x.sum() / path_length(to_network(A, path))
        assert abs(width - w) < 0.12 * w + 0.1, (w, width)


def test_keep_stroke_mode_scales_the_input_stroke():
    traj = D.digit_trajectory(2, np.random.default_rng(3))
    path = (traj - 20.0) * (300 / TARGET_H) + 300.0
    thin, thick = draw(path, (600, 600), 8), draw(path, (600, 600), 50)
    keep = I.PreprocessSettings(stroke_width_px=None)
    w_thin = I.preprocess(thin, settings=keep).sum()
    w_thick = I.preprocess(thick, settings=keep).sum()
    assert w_thick > 3.0 * w_thin
    # the default re-strokes both to the same width
    a, b = I.preprocess(thin), I.preprocess(thick)
    assert abs(a.sum() - b.sum()) / a.sum() < 0.1


def test_binary_and_blurred_looks(three):
    img, _ = three
    x = I.preprocess(img, settings=I.PreprocessSettings(antialias=False))
    assert set(np.unique(x)) <= {0.0, 1.0}
    soft = I.preprocess(img)
    assert ((soft > 0.05) & (soft < 0.95)).sum() > 10
    blurred = I.preprocess(img, settings=I.PreprocessSettings(blur_sigma_px=0.8))
    assert blurred.max() < soft.max() and abs(blurred.sum() - soft.sum()) / soft.sum() < 0.05


def test_narrow_one_stays_narrow_and_wide_digits_are_capped():
    one = np.array([[300.0, 100.0], [300.0, 500.0]])
    x, A = I.preprocess(draw(one, (600, 600), 20), return_transform=True)
    q = to_network(A, one)
    assert abs(np.ptp(q[:, 1]) - TARGET_H) < 0.6 and np.ptp(q[:, 0]) < 0.5
    assert np.allclose(q.mean(axis=0), 20.0, atol=0.5)
    cols = np.flatnonzero(x.max(axis=0) > 0.5)
    assert cols.size <= 4  # a 2 px stroke, not a blob
    # an ellipse twice as wide as high: width capped at the target height
    t = np.linspace(0, 2 * np.pi, 200)
    wide = np.stack([300 + 200 * np.cos(t), 300 + 100 * np.sin(t)], axis=1)
    x, A = I.preprocess(draw(wide, (600, 600), 16), return_transform=True)
    q = to_network(A, wide)
    assert abs(np.ptp(q[:, 0]) - TARGET_H) < 0.6 and abs(np.ptp(q[:, 1]) - TARGET_H / 2) < 0.6
    cap = I.PreprocessSettings(max_width_px=15.0)
    q = to_network(I.preprocess(draw(wide, (600, 600), 16), return_transform=True, settings=cap)[1], wide)
    assert abs(np.ptp(q[:, 0]) - 15.0) < 0.6


def test_transform_round_trip_and_structure(three):
    img, _ = three
    r = I.preprocess_details(img)
    A = r.transform
    assert A.shape == (2, 3)
    pts = np.random.default_rng(5).uniform(0, 40, size=(50, 2))
    back = I.map_points(I.invert_affine(A), I.map_points(A, pts))
    assert np.allclose(back, pts, atol=1e-9)
    # the network centre maps to the centre of the ink's bounding box
    x0, y0, x1, y1 = r.ink_bbox
    assert np.allclose(I.map_points(A, [20.0, 20.0]), [(x0 + x1) / 2, (y0 + y1) / 2], atol=1.0)
    # pixel-centre convention: network pixel (0, 0)'s centre is (0.5, 0.5)
    s = A[0, 0]
    assert np.allclose(I.map_points(A, [0.5, 0.5]), A[:, 2] + 0.5 * s)
    assert r.polarity == "dark-on-light" and r.input_size == (600, 600)
    assert 18 < r.stroke_width_px < 30  # the 24 px pen


def test_determinism(three):
    img, _ = three
    a, A = I.preprocess(img, return_transform=True)
    b, B = I.preprocess(img.copy(), return_transform=True)
    assert a.tobytes() == b.tobytes() and np.array_equal(A, B)


# ------------------------------------------------------------------------------------------
# Polarity and image kinds
# ------------------------------------------------------------------------------------------


def test_polarity_dark_on_light_and_light_on_dark_match(three):
    img, path = three
    a, A = I.preprocess(img, return_transform=True)
    b, B = I.preprocess(255 - img, return_transform=True)
    assert np.abs(a - b).mean() < 0.01 and np.abs(a - b).max() < 0.25
    assert same_transform(A, B, 0.05)
    assert I.preprocess_details(255 - img).polarity == "light-on-dark"
    # chalk on a grey board: light ink, mid-grey page
    board = (90 + (img < 128) * 140).astype(np.uint8)
    c = I.preprocess(board)
    assert np.abs(a - c).mean() < 0.02


def kinds(img_rgb: np.ndarray):
    """The same drawing as every kind of image file a person makes."""
    grey = cv2.cvtColor(img_rgb, cv2.COLOR_RGB2GRAY)
    ink = 255 - grey
    rgba_black = np.dstack([np.zeros_like(img_rgb), ink])  # black strokes, alpha = ink
    rgba_white = np.dstack([np.full_like(img_rgb, 255), ink])  # white strokes on transparency
    blue = img_rgb.copy()
    blue[..., 0] = grey // 3
    blue[..., 1] = grey // 2  # blue ink
    return {
        "grey.png": (grey, {}),
        "rgb.png": (img_rgb, {}),
        "blue-ink.png": (blue, {}),
        "rgba.png": (rgba_black, {}),
        "alpha-only.png": (rgba_white, {}),
        "la.png": (np.dstack([np.zeros_like(grey), ink]), {}),
        "grey16.png": ((grey.astype(np.uint16) * 257), {}),
        "grey16.tif": ((grey.astype(np.uint16) * 257), {}),
        "rgb.tif": (img_rgb, {}),
        "rgb.bmp": (img_rgb, {}),
        "q70.jpg": (img_rgb, {"quality": 70}),
        "grey-q50.jpg": (grey, {"quality": 50}),
        "bilevel.png": (grey > 127, {}),
        "palette.gif": (img_rgb, {}),
    }


def test_every_image_kind_gives_the_same_input(tmp_path, three):
    img, path = three
    ref, A_ref = I.preprocess(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY), return_transform=True)
    for name, (arr, kw) in kinds(img).items():
        p = tmp_path / name
        pil = Image.fromarray(arr)
        if name.endswith(".gif"):
            pil = pil.convert("P", palette=Image.Palette.ADAPTIVE, colors=16)
        pil.save(p, **kw)
        x, A = I.preprocess(p, return_transform=True)
        assert np.abs(x - ref).mean() < 0.02, name
        assert same_transform(A, A_ref, 0.25), name
        g = I.read_image(p)
        assert g.shape == (600, 600) and g.dtype == np.float32 and 0 <= g.min() <= g.max() <= 1, name
        # arrays of the same thing work as well (grey16, rgba, ...)
        if arr.dtype != np.bool_:
            xa = I.preprocess(arr)
            assert np.abs(xa - ref).mean() < 0.02, name


def test_read_image_composites_alpha_over_white():
    rgba = np.zeros((20, 30, 4), np.uint8)
    rgba[..., 3] = 128  # half-transparent black
    rgba[5:10, 5:10] = (255, 0, 0, 255)
    g = I.read_image(rgba)
    assert g.shape == (20, 30)
    assert abs(g[0, 0] - (1 - 128 / 255)) < 1e-6
    assert abs(g[7, 7] - 0.299) < 0.01  # opaque red, luma


def test_pil_image_and_path_and_array_agree(tmp_path, three):
    img, _ = three
    p = write(tmp_path, "d.png", img)
    a = I.preprocess(p)
    assert np.array_equal(a, I.preprocess(str(p)))
    assert np.array_equal(a, I.preprocess(img))
    assert np.array_equal(a, I.preprocess(Image.open(p)))


def test_ink_mask_and_stroke_width():
    img = np.zeros((120, 200), np.uint8)
    for w in (3, 4, 7, 15, 31):
        bar = np.zeros_like(img)
        bar[60 - w // 2 : 60 - w // 2 + w, 20:180] = 255
        cv2.circle(bar, (100, 60), w, 255, -1)  # a blob does not change the typical width
        m = I.ink_mask(bar)
        assert m.shape == bar.shape and m.dtype == np.bool_
        assert abs(m.sum() - (bar > 127).sum()) / (bar > 127).sum() < 0.25
        est = I.stroke_width(bar > 127)
        assert abs(est - w) <= 0.2 * w + 0.5, (w, est)
        img = np.maximum(img, bar)
    assert I.stroke_width(np.zeros((10, 10), bool)) == 0.0


# ------------------------------------------------------------------------------------------
# Photos: lighting, texture, noise, specks, EXIF orientation, big JPEGs
# ------------------------------------------------------------------------------------------


def photo(
    path: np.ndarray, shape: tuple[int, int], pen: float, rng: np.random.Generator, *, light: str = "gradient"
) -> np.ndarray:
    """A phone-photo look: uneven light, paper texture, sensor noise, dust specks."""
    h, w = shape
    ink = 1.0 - draw(path, shape, pen, channels=1).astype(np.float32) / 255.0
    yy, xx = np.mgrid[0:h, 0:w] / max(h, w)
    shade = {
        "gradient": 1.0 - 0.45 * xx - 0.15 * yy,
        "vignette": 1.0 - 0.8 * ((xx - 0.5 * w / max(h, w)) ** 2 + (yy - 0.5 * h / max(h, w)) ** 2),
    }[light]
    texture = cv2.GaussianBlur(rng.normal(0, 1, shape).astype(np.float32), (0, 0), 3) * 0.03
    page = (0.92 + texture) * shade
    img = page * (1.0 - 0.7 * ink) + rng.normal(0, 0.015, shape)
    for x, y in rng.integers(0, min(h, w), size=(25, 2)):
        cv2.circle(img, (int(x), int(y)), 1, float(page[y, x] * 0.4), -1)
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)


@pytest.mark.parametrize("light", ["gradient", "vignette"])
def test_photo_with_uneven_light_texture_noise_and_specks(rng, light):
    path = digit_path(8, 21, size=900, height=420, angle_deg=-4, centre=(520, 330))
    img = photo(path, (675, 900), 14, rng, light=light)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 75])
    for im in (img, cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)):
        x, A = I.preprocess(im, return_transform=True)
        q = to_network(A, path)
        assert along(x, q).mean() > 0.85
        assert abs(np.ptp(q[:, 1]) - TARGET_H) < 0.8
        assert np.allclose((q.min(0) + q.max(0)) / 2, 20.0, atol=0.6)


def test_specks_do_not_move_the_digit(three, rng):
    img, path = three
    dirty = img.copy()
    for x, y in [(30, 30), (570, 40), (50, 560), (560, 570), (300, 20)]:
        cv2.circle(dirty, (x, y), 3, (0, 0, 0), -1)
    a, A = I.preprocess(img, return_transform=True)
    b, B = I.preprocess(dirty, return_transform=True)
    assert np.allclose(A, B, atol=1e-6)
    assert np.abs(a - b).max() < 0.1 and np.abs(a - b).mean() < 0.005


@pytest.mark.parametrize("orientation", [3, 6, 8])
def test_jpeg_exif_orientation_is_applied(tmp_path, orientation):
    upright_path = digit_path(4, 5, size=480, height=300, centre=(200, 260))
    upright = draw(upright_path, (420, 480), 18)  # H 420, W 480
    # store the raw (sensor) pixels and the tag that turns them upright
    raw = {3: np.rot90(upright, 2), 6: np.rot90(upright, 1), 8: np.rot90(upright, -1)}[orientation]
    exif = Image.Exif()
    exif[0x0112] = orientation
    p = tmp_path / f"exif{orientation}.jpg"
    Image.fromarray(np.ascontiguousarray(raw)).save(p, quality=92, exif=exif)
    x, A = I.preprocess(p, return_transform=True)
    ref, A_ref = I.preprocess(upright, return_transform=True)
    assert I.read_image(p).shape == (420, 480)
    assert np.abs(x - ref).mean() < 0.02
    q = to_network(A, upright_path)
    assert along(x, q).mean() > 0.85


@pytest.mark.parametrize("orientation", range(1, 9))
def test_orientation_matrices_match_the_array_operations(orientation):
    raw = np.zeros((5, 7), np.uint8)
    raw[1, 4] = 1  # pixel centre (4.5, 1.5)
    up = image_files._apply_orientation(raw, orientation)
    r, c = np.argwhere(up)[0]
    M = image_files._orientation_matrix(orientation, 7, 5)
    assert np.allclose(M[:2] @ [4.5, 1.5, 1.0], [c + 0.5, r + 0.5])
    # and Pillow agrees on what each tag means
    im = Image.fromarray(raw * 255)
    exif = im.getexif()
    exif[0x0112] = orientation
    buf = io.BytesIO()
    im.save(buf, format="PNG", exif=exif)
    from PIL import ImageOps

    ref = np.asarray(ImageOps.exif_transpose(Image.open(io.BytesIO(buf.getvalue())))) > 0
    assert np.array_equal(ref, up > 0)


def test_big_jpeg_decodes_at_reduced_scale_with_an_exact_transform(tmp_path, rng):
    path = digit_path(2, 9, size=2000, height=700, angle_deg=3, centre=(1100, 700))
    big = photo(path, (1500, 2000), 30, rng)
    p = tmp_path / "photo.jpg"
    Image.fromarray(big).save(p, quality=85)
    x, A = I.preprocess(p, return_transform=True)
    q = to_network(A, path)
    assert along(x, q).mean() > 0.85
    assert abs(np.ptp(q[:, 1]) - TARGET_H) < 0.8
    ref, A_ref = I.preprocess(big, return_transform=True)  # no JPEG draft for arrays
    assert np.abs(x - ref).mean() < 0.03 and same_transform(A, A_ref, 0.2)


@pytest.mark.parametrize("pen", [2, 5])
def test_small_images_work(pen):
    """40 x 40 light-on-dark inputs (MNIST-sized) are traced between their pixels."""
    for digit in range(10):
        path = digit_path(digit, 3, size=40, height=26, centre=(20, 20))
        small = draw(path, (40, 40), pen, ink=255, paper=0, channels=1)
        x, A = I.preprocess(small, return_transform=True)
        q = to_network(A, path)
        assert along(x, q).mean() > 0.8, digit
        assert abs(np.ptp(q[:, 1]) - TARGET_H) < 0.6, digit


@pytest.mark.skipif(not MNIST.exists(), reason="MNIST test images not available")
def test_mnist_digits_are_centred_and_sized_like_the_training_digits():
    with gzip.open(MNIST) as f:
        images = np.frombuffer(f.read(), np.uint8, offset=16).reshape(-1, 28, 28)[:60]
    heights = []
    for im in images:
        x = I.preprocess(im)
        rows = np.flatnonzero(x.max(axis=1) > 0.5)
        cols = np.flatnonzero(x.max(axis=0) > 0.5)
        heights.append(rows[-1] - rows[0] + 1)
        assert abs((rows[0] + rows[-1] + 1) / 2 - 20) <= 1.5
        assert abs((cols[0] + cols[-1] + 1) / 2 - 20) <= 1.5
        # the thick MNIST stroke becomes the thin training stroke
        assert x.sum() / (x > 0.5).sum() > 0.7 and (x > 0.5).sum() < 0.12 * 1600
    assert abs(np.median(heights) - (TARGET_H + 1)) <= 1.0  # path height + the pen's half-covered ends


# ------------------------------------------------------------------------------------------
# Numbers: several digits in one image
# ------------------------------------------------------------------------------------------


def test_number_is_split_into_its_digits_left_to_right():
    img = np.full((300, 900), 255, np.uint8)
    paths = []
    for i, d in enumerate([2, 0, 7, 4]):
        p = digit_path(d, 40 + i, size=300, height=200, angle_deg=4, centre=(130 + 200 * i, 150 + 10 * (-1) ** i))
        paths.append(p)
        img = np.minimum(img, draw(p, (300, 900), 14, channels=1))
    found = S.preprocess_digits(img)
    assert len(found) == 4
    for r, p in zip(found, paths):
        q = to_network(r.transform, p)
        assert along(r.image, q).mean() > 0.85
        assert abs(np.ptp(q[:, 1]) - TARGET_H) < 0.6
    lefts = [r.ink_bbox[0] for r in found]
    assert lefts == sorted(lefts)


def test_digit_in_pieces_stays_one_digit_and_one_digit_matches_preprocess(three):
    traj = D.digit_trajectory(5, np.random.default_rng(2))
    path = (traj - 20.0) * (250 / TARGET_H) + 200.0
    bar_end = int(np.argmax(path[:, 1] > path[0, 1] + 25))  # the top bar, lifted off the page
    img = np.minimum(
        draw(path[: bar_end - 8], (400, 400), 12, channels=1), draw(path[bar_end:], (400, 400), 12, channels=1)
    )
    assert cv2.connectedComponents((img < 128).astype(np.uint8))[0] == 3  # two pieces of ink
    found = S.preprocess_digits(img)
    assert len(found) == 1
    img3, _ = three
    (only,) = S.preprocess_digits(img3)
    x, A = I.preprocess(img3, return_transform=True)
    assert np.array_equal(only.image, x) and np.array_equal(only.transform, A)


def test_too_many_pieces_is_not_a_number():
    img = np.full((200, 1200), 255, np.uint8)
    for i in range(15):
        cv2.line(img, (40 + 75 * i, 60), (60 + 75 * i, 140), 0, 8)
    with pytest.raises(NoDigitsError, match="15 separate pieces"):
        S.preprocess_digits(img)
    assert len(S.preprocess_digits(img, max_digits=20)) == 15


# ------------------------------------------------------------------------------------------
# With the shipped model: the predicted pen path follows the written digit
# ------------------------------------------------------------------------------------------

SHIPPED_MODEL = Path(os.environ.get("HANDWRITE_TEST_MODEL", REPO / "handwriting" / "weights" / "default.pt"))


def test_predicted_path_follows_a_big_rotated_digit():  # the model ships: a missing file fails, never skips
    from handwriting.evaluate import paper_measure
    from handwriting.models import load_model

    model = load_model(SHIPPED_MODEL)
    batch, truths, transforms = [], [], []
    for digit in range(10):
        path = digit_path(digit, 500 + digit, size=600, height=400, angle_deg=(-1) ** digit * 4.0)
        x, A = I.preprocess(draw(path, (600, 600), 20), return_transform=True)
        batch.append(x)
        truths.append(path)
        transforms.append(A)
    # the paper's digits, so the paper's pen conventions (a model with style codes is told so)
    style = "paper" if "paper" in model.styles else None
    pred = model.predict_trajectories(np.stack(batch), style)  # (10, 301, 2) network pixels
    errs = []
    for traj, path, A in zip(pred, truths, transforms):
        on_image = I.map_points(A, traj)
        errs.append(float(paper_measure(on_image, path)) / A[0, 0])  # DTW, in network pixels
    # the same digits as the synthetic renderer draws them, straight into the network frame
    native = np.stack([D.render_trajectory(to_network(A, p)) for A, p in zip(transforms, truths)])
    native_errs = [
        float(paper_measure(t, to_network(A, p)))
        for t, A, p in zip(model.predict_trajectories(native, style), transforms, truths)
    ]
    # measured with the shipped model: worst 0.39 px, mean 0.129 (native 0.150)
    assert max(errs) < 0.6 and np.mean(errs) < 0.2, errs
    assert np.mean(errs) < 1.3 * np.mean(native_errs) + 0.1, (errs, native_errs)


# ------------------------------------------------------------------------------------------
# Package surface and examples
# ------------------------------------------------------------------------------------------


def test_lazy_export_does_not_import_opencv():
    code = (
        "import sys, handwriting; assert 'cv2' not in sys.modules; "
        "from handwriting import images; assert handwriting.preprocess is images.preprocess; print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def load_examples_module():
    spec = importlib.util.spec_from_file_location("make_examples", REPO / "examples" / "make_examples.py")
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(mod)
    return mod


def test_examples_are_committed_small_regenerable_and_preprocess_well():
    mod = load_examples_module()
    for name, (image, path) in mod.examples().items():
        f = REPO / "examples" / name
        assert f.exists() and f.stat().st_size < 50_000, name
        on_disk = np.asarray(Image.open(f))
        if name.endswith(".png"):
            assert np.array_equal(on_disk, image), name  # the script made exactly this file
        x, A = I.preprocess(f, return_transform=True)
        q = to_network(A, path)
        assert along(x, q).mean() > 0.8, name
        assert abs(np.ptp(q[:, 1]) - TARGET_H) < 1.0, name


# ------------------------------------------------------------------------------------ medial axis


def test_medial_axis_points_follow_the_pen_path():
    from handwriting.datasets import make_dataset

    ds = make_dataset("human", per_digit=4, seed=55)
    to_ink, to_path = [], []
    for img, path in zip(ds.images, ds.trajectories):
        pts = I.medial_axis_points(img)
        assert pts.dtype == np.float32 and pts.ndim == 2 and pts.shape[1] == 2 and len(pts) > 20
        d = np.sqrt(((path[:, None, :] - pts[None, :, :]) ** 2).sum(-1))
        to_ink.append(d.min(1).mean())
        to_path.append(d.min(0).mean())
        # at most one point per 0.5 px cell
        cells = np.floor(pts / 0.5).astype(int)
        assert len(np.unique(cells, axis=0)) == len(pts)
    # measured over 200 digits: 0.33 px from path to points, 0.23 px from points to path
    assert np.mean(to_ink) < 0.5 and np.mean(to_path) < 0.35, (np.mean(to_ink), np.mean(to_path))
    assert max(to_path) < 0.8


def test_medial_axis_of_a_drawn_line_is_the_line():
    img = np.zeros((40, 40), np.float32)
    img[19:22, 8:32] = 1.0  # a bar 3 px thick from x = 8 to 32: its centre line y = 20.5
    pts = I.medial_axis_points(img)
    assert np.abs(pts[:, 1] - 20.5).max() <= 0.25
    assert pts[:, 0].min() < 10.0 and pts[:, 0].max() > 30.0  # to within 2 px (half the bar's width + 0.5) of its ends
    assert np.all(np.diff(np.sort(pts[:, 0])) <= 0.5 + 1e-6)  # no gaps along it
    assert I.medial_axis_points(np.zeros((40, 40), np.float32)).shape == (0, 2)
    with pytest.raises(ValueError, match="2-D"):
        I.medial_axis_points(np.zeros((2, 40, 40), np.float32))
