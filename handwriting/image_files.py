"""Reading any image a person makes: files, pages, arrays -> a grey work image.

:func:`decode` reads a path (PNG, JPEG, BMP, TIFF: anything Pillow reads; refused from its
header when too large, before decoding), a PIL image or an array, applies a JPEG's EXIF
orientation and picks a multi-page file's first inked page; :func:`to_grey` makes the grey
(H, W) float32 work image in [0, 1] (alpha composited over white, or the alpha alone when it
holds the ink; a large image cropped to its ink and halved to ``work_size``, a small one
upsampled) and the map from its pixels to the input image's. :func:`read_image` is both at
full size. The module notes of :mod:`handwriting.images` describe the inputs accepted.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, UnidentifiedImageError

from handwriting.affine import to_homogeneous
from handwriting.errors import (
    BlankImageError,
    ImageNotFoundError,
    ImageTooLargeError,
    ImageUnreadableError,
    NotAnImageError,
)
from handwriting.image_settings import DEFAULT_SETTINGS, ImageSource, PreprocessSettings

__all__ = ["Decoded", "block_mean", "decode", "to_grey", "read_image"]

_JPEG_FORMATS = ("JPEG", "MPO")


# EXIF orientation: raw (x, y), raw size (W, H) -> upright (x, y), as 3 x 3 matrices.
def _orientation_matrix(orientation: int, w: float, h: float) -> np.ndarray:
    m = {
        1: [[1, 0, 0], [0, 1, 0]],
        2: [[-1, 0, w], [0, 1, 0]],
        3: [[-1, 0, w], [0, -1, h]],
        4: [[1, 0, 0], [0, -1, h]],
        5: [[0, 1, 0], [1, 0, 0]],
        6: [[0, -1, h], [1, 0, 0]],
        7: [[0, -1, h], [-1, 0, w]],
        8: [[0, 1, 0], [-1, 0, w]],
    }[orientation]
    return to_homogeneous(np.array(m, dtype=np.float64))


def _apply_orientation(arr: np.ndarray, orientation: int) -> np.ndarray:
    """Turn a raw decoded array upright (the numpy twin of :func:`_orientation_matrix`)."""
    if orientation == 2:
        arr = arr[:, ::-1]
    elif orientation == 3:
        arr = arr[::-1, ::-1]
    elif orientation == 4:
        arr = arr[::-1]
    elif orientation == 5:
        arr = arr.swapaxes(0, 1)
    elif orientation == 6:
        arr = arr.swapaxes(0, 1)[:, ::-1]
    elif orientation == 7:
        arr = arr.swapaxes(0, 1)[::-1, ::-1]
    elif orientation == 8:
        arr = arr.swapaxes(0, 1)[::-1]
    return np.ascontiguousarray(arr)


@dataclass
class Decoded:
    """A decoded image before grey conversion: colour (H, W) or (H, W, 3) in its own dtype,
    optional alpha (H, W), the value of full intensity, and the map from these pixels to the
    upright full-size image's pixels."""

    colour: np.ndarray
    alpha: np.ndarray | None
    full_scale: float
    to_input: np.ndarray  # (3, 3)
    input_size: tuple[int, int]  # (W, H) of the upright full-size image
    name: str


def _check_size(w: int, h: int, name: str, settings: PreprocessSettings) -> None:
    if w * h > settings.max_pixels:
        raise ImageTooLargeError(
            f"image {name} is {w} x {h} px ({w * h / 1e6:.0f} MP), more than the limit of "
            f"{settings.max_pixels / 1e6:g} MP"
        )
    if min(w, h) < settings.min_side_px:
        raise BlankImageError(
            f"image {name} is {w} x {h} px, too small to hold a digit (each side needs at least "
            f"{settings.min_side_px} px)"
        )


def _open_file(path: Path):
    """Open ``path`` for binary reading (a seam for tests)."""
    return open(path, "rb")


def _decode_path(path: Path, settings: PreprocessSettings, work_size: int | None) -> Decoded:
    name = repr(str(path))
    try:
        st = path.stat()
    except FileNotFoundError:
        raise ImageNotFoundError(f"image file {name} does not exist") from None
    except PermissionError:
        raise ImageUnreadableError(f"cannot read image file {name}: permission denied") from None
    except OSError as exc:
        raise ImageNotFoundError(f"cannot reach image file {name}: {exc.strerror or exc}") from None
    if path.is_dir():
        raise ImageNotFoundError(f"{name} is a folder, not an image file")
    if not path.is_file():
        raise ImageNotFoundError(f"{name} is not a regular file")
    if st.st_size == 0:
        raise NotAnImageError(f"image file {name} is empty")
    try:
        fh = _open_file(path)
    except PermissionError:
        raise ImageUnreadableError(f"cannot read image file {name}: permission denied") from None
    except OSError as exc:
        raise ImageUnreadableError(f"cannot read image file {name}: {exc.strerror or exc}") from None
    with fh:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            try:
                im = Image.open(fh)
            except UnidentifiedImageError:
                raise NotAnImageError(
                    f"{name} is not an image file that can be read (PNG, JPEG, BMP, TIFF, ...)"
                ) from None
            except (Image.DecompressionBombError, Image.DecompressionBombWarning):
                raise ImageTooLargeError(
                    f"image {name} is absurdly large (more than the limit of {settings.max_pixels / 1e6:g} MP)"
                ) from None
            except (OSError, SyntaxError, ValueError, EOFError) as exc:
                raise NotAnImageError(f"{name} is not a readable image: {exc}") from None
            with im:
                return _decode_pil(im, name, settings, work_size)


def _decode_pil(im: Image.Image, name: str, settings: PreprocessSettings, work_size: int | None) -> Decoded:
    raw_w, raw_h = im.size
    _check_size(raw_w, raw_h, name, settings)
    # A large JPEG decodes at 1/2, 1/4 or 1/8 scale directly (DCT scaling): much faster.
    draft_scale = 1.0
    if work_size is not None and im.format in _JPEG_FORMATS and max(raw_w, raw_h) > 2 * work_size:
        f = max(raw_w, raw_h) / work_size
        target = (max(1, int(raw_w / f)), max(1, int(raw_h / f)))
        mode = "L" if im.mode in ("L", "RGB", "YCbCr") else None
        try:
            res = im.draft(mode, target)
        except (OSError, ValueError):
            res = None
        if res is not None:
            draft_scale = raw_w / float(res[1][2])
    try:
        _first_inked_frame(im, settings.min_contrast)
        im.load()
        colour, alpha, full = _pil_planes(im)
    except (OSError, SyntaxError, ValueError, EOFError) as exc:
        text = str(exc) or type(exc).__name__
        raise NotAnImageError(f"{name} cannot be decoded (truncated or corrupt image: {text})") from None
    # (after load: Pillow's PNG reader would otherwise load, and swallow errors, inside getexif)
    try:
        orientation = int(im.getexif().get(0x0112, 1) or 1)
    except Exception:  # noqa: BLE001 - a broken EXIF block only loses the orientation
        orientation = 1
    if orientation not in range(1, 9):
        orientation = 1
    input_size = (raw_h, raw_w) if orientation >= 5 else (raw_w, raw_h)
    dh, dw = colour.shape[:2]
    colour = _apply_orientation(colour, orientation)
    if alpha is not None:
        alpha = _apply_orientation(alpha, orientation)
    # decoded-upright -> decoded-raw -> full-raw -> full-upright (upright already: the scaling alone,
    # the same floats as the product with identities)
    to_input = np.diag([draft_scale, draft_scale, 1.0])
    if orientation != 1:
        to_input = (
            _orientation_matrix(orientation, raw_w, raw_h)
            @ to_input
            @ np.linalg.inv(_orientation_matrix(orientation, dw, dh))
        )
    return Decoded(colour, alpha, full, to_input, input_size, name)


def _first_inked_frame(im: Image.Image, min_contrast: float, max_frames: int = 64) -> None:
    """Seek a multi-page image (TIFF, GIF) to its first page that holds ink (a blank cover page
    is skipped); a single page, or all blank, stays on the first."""
    n = int(getattr(im, "n_frames", 1) or 1)
    if n < 2:
        return
    for k in range(min(n, max_frames)):
        im.seek(k)
        grey = np.asarray(im.convert("L"), dtype=np.float32) / 255.0
        if grey.size and float(np.ptp(grey)) >= min_contrast:
            return
    im.seek(0)


def _pil_planes(im: Image.Image) -> tuple[np.ndarray, np.ndarray | None, float]:
    """Colour plane(s), alpha plane and full-scale value of a loaded PIL image."""
    mode = im.mode
    if mode == "1":
        return np.asarray(im.convert("L")), None, 255.0
    if mode in ("L", "RGB"):
        return np.asarray(im), None, 255.0
    if mode == "LA":
        a = np.asarray(im)
        return a[..., 0], a[..., 1], 255.0
    if mode in ("I;16", "I;16L", "I;16B", "I;16N"):
        return np.asarray(im).astype(np.uint16, copy=False), None, 65535.0
    if mode == "I":
        a = np.asarray(im)
        full = 255.0 if a.size and int(a.max()) <= 255 and int(a.min()) >= 0 else 65535.0
        return np.clip(a, 0, full).astype(np.float32), None, full
    if mode == "F":
        a = np.asarray(im, dtype=np.float32)
        if not np.all(np.isfinite(a)):
            raise ValueError("float image holds NaN or infinite values")
        hi = float(a.max()) if a.size else 1.0
        full = 1.0 if hi <= 1.0 else (255.0 if hi <= 255.0 else 65535.0)
        return np.clip(a, 0, full), None, full
    has_alpha = mode in ("RGBA", "PA", "La", "RGBa") or (mode == "P" and "transparency" in im.info)
    if has_alpha:
        a = np.asarray(im.convert("RGBA"))
        return a[..., :3], a[..., 3], 255.0
    return np.asarray(im.convert("RGB")), None, 255.0


def _decode_array(arr: np.ndarray, settings: PreprocessSettings) -> Decoded:
    name = f"(array of shape {arr.shape}, dtype {arr.dtype})"
    if arr.ndim == 3 and arr.shape[2] in (1, 2, 3, 4):
        planes = arr.shape[2]
    elif arr.ndim == 2:
        planes = 1
    else:
        raise NotAnImageError(
            f"image array {name} must have shape (H, W), (H, W, 1), (H, W, 2), (H, W, 3) or (H, W, 4)"
        )
    h, w = arr.shape[:2]
    _check_size(w, h, name, settings)
    if arr.dtype == np.bool_:
        arr = arr.astype(np.uint8) * 255
        full = 255.0
    elif arr.dtype == np.uint8:
        full = 255.0
    elif arr.dtype == np.uint16:
        full = 65535.0
    elif np.issubdtype(arr.dtype, np.integer):
        lo, hi = int(arr.min()), int(arr.max())
        if lo < 0 or hi > 65535:
            raise NotAnImageError(f"integer image array {name} has values in [{lo}, {hi}], expected [0, 65535]")
        full = 255.0 if hi <= 255 else 65535.0
        arr = arr.astype(np.float32)
    elif np.issubdtype(arr.dtype, np.floating):
        arr = arr.astype(np.float32, copy=False)
        if not np.all(np.isfinite(arr)):
            raise NotAnImageError(f"float image array {name} holds NaN or infinite values")
        flo, fhi = float(arr.min()), float(arr.max())
        if flo < -1e-3 or fhi > 1.0 + 1e-3:
            raise NotAnImageError(f"float image array {name} has values in [{flo:.3g}, {fhi:.3g}], expected [0, 1]")
        arr = np.clip(arr, 0.0, 1.0)
        full = 1.0
    else:
        raise NotAnImageError(f"image array {name} has an unsupported dtype (use uint8, uint16, bool or float)")
    if planes == 1:
        colour, alpha = arr.reshape(h, w), None
    elif planes == 2:
        colour, alpha = arr[..., 0], arr[..., 1]
    elif planes == 3:
        colour, alpha = arr, None
    else:
        colour, alpha = arr[..., :3], arr[..., 3]
    return Decoded(
        np.ascontiguousarray(colour),
        None if alpha is None else np.ascontiguousarray(alpha),
        full,
        np.eye(3),
        (w, h),
        name,
    )


def decode(source: ImageSource, settings: PreprocessSettings, work_size: int | None) -> Decoded:
    if isinstance(source, np.ndarray):
        return _decode_array(source, settings)
    if isinstance(source, Image.Image):
        try:
            source.load()
        except (OSError, SyntaxError, ValueError, EOFError) as exc:
            raise NotAnImageError(f"image cannot be decoded: {exc}") from None
        return _decode_pil(source, "(PIL image)", settings, None)
    if isinstance(source, (str, os.PathLike)):
        text = os.fspath(source)
        if isinstance(text, bytes):
            text = os.fsdecode(text)
        if not text:
            raise ImageNotFoundError("empty image path")
        return _decode_path(Path(text), settings, work_size)
    raise NotAnImageError(f"expected an image path, a NumPy array or a PIL image, got {type(source).__name__}")


_MIN_WORK = 160  # smaller images are upsampled to about this size before the ink is traced


def _halve(a: np.ndarray, limit: int | None) -> tuple[np.ndarray, int]:
    """Halve ``a`` (area averaging) until its longer side is at most ``limit``.

    Factor-2 area averaging is OpenCV's fastest resampling path; an odd last row or column is
    dropped first, which leaves the coordinate map a pure scaling by ``2 ** n``.
    """
    n = 0
    if limit is None:
        return a, 0
    while max(a.shape[:2]) > limit and min(a.shape[:2]) >= 8:
        h, w = a.shape[:2]
        a = cv2.resize(a[: h // 2 * 2, : w // 2 * 2], (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        n += 1
    return a, n


def _median(v: np.ndarray) -> float:
    """``float(np.median(v))`` of a 1-D float32 array, bit for bit (its partition alone: ~4x faster)."""
    h = v.size // 2
    if v.size % 2:
        return float(np.partition(v, h)[h])
    p = np.partition(v, (h - 1, h))
    return float(p[h - 1] + p[h]) * 0.5  # the float32 sum, halved: np.median's mean of the two


def _pairwise_sum(parts: list[np.ndarray]) -> np.ndarray:
    """The element-wise float sum of ``parts`` (at most 128) in NumPy's pairwise order for a
    reduction over that many elements: in turn below 8, else 8 running sums added as a tree,
    then the rest in turn."""
    if len(parts) < 8:
        out = parts[0].copy()
        for p in parts[1:]:
            out += p
        return out
    acc = [p.copy() for p in parts[:8]]
    i = 8
    while i + 8 <= len(parts):
        for j in range(8):
            acc[j] += parts[i + j]
        i += 8
    out = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
    for p in parts[i:]:
        out += p
    return out


def block_mean(a: np.ndarray, k: int) -> np.ndarray:
    """Means of the k x k blocks of float32 ``a`` (h and w multiples of k): bit for bit
    ``a.reshape(h / k, k, w / k, k).mean(axis=(1, 3))`` as NumPy computes it for at least 2 x 2
    blocks (each block row summed in NumPy's pairwise order, the k row sums added in turn, the
    total divided by k * k), without its reduction machinery, which is slow over short axes
    (4-40x)."""
    h, w = a.shape
    if k > 128:
        return a.reshape(h // k, k, w // k, k).mean(axis=(1, 3))
    r = a.reshape(h // k, k, w // k, k)
    rows = [_pairwise_sum([r[:, i, :, j] for j in range(k)]) for i in range(k)]
    total = rows[0]
    for row in rows[1:]:
        total += row
    return total / np.float32(k * k)


def _block_min_max(a: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Least and greatest value of each k x k block of float32 ``a`` (h and w multiples of k): an
    erosion and a dilation whose k x k window starts at each pixel, read at the blocks' corners."""
    square = np.ones((k, k), np.uint8)
    lo = cv2.erode(a, square, anchor=(0, 0), borderType=cv2.BORDER_REPLICATE)[::k, ::k]
    hi = cv2.dilate(a, square, anchor=(0, 0), borderType=cv2.BORDER_REPLICATE)[::k, ::k]
    return lo, hi


def _ink_window(
    grey: np.ndarray, alpha: np.ndarray | None, full: float, work_size: int, min_contrast: float
) -> tuple[int, int, int, int] | None:
    """Where the ink of a large image lies, found at full resolution: (x0, y0, x1, y1) decoded
    pixels with a margin, or None when it spans most of the image (nothing to gain).

    Halving a 5000 x 100 strip to ``work_size`` would shrink its digit to a few pixels; so the
    image is first reduced by block minimum and maximum (a thin stroke survives both, dark or
    light), the ink is what differs from the median level by more than half the largest
    difference (and ``min_contrast``), and the image is cropped to it. Specks anywhere keep
    the whole image (the same as without the crop).
    """
    h, w = grey.shape
    f = int(np.ceil(max(h, w) / float(work_size)))
    if f < 2:
        return None
    hh, ww = h // f * f, w // f * f
    if hh < f or ww < f:
        return None
    g = grey[:hh, :ww].astype(np.float32) * np.float32(1.0 / full)
    if alpha is not None:  # composited over white, or the alpha alone when it holds the ink
        a = alpha[:hh, :ww].astype(np.float32) * np.float32(1.0 / full)
        g = g * a + (1.0 - a)
        if float(np.ptp(g)) < min_contrast:
            g = 1.0 - a
    lo, hi = _block_min_max(g, f)
    if hh // f >= 2 and ww // f >= 2:
        level = _median(block_mean(g, f).ravel())
    else:  # a single row or column of blocks: NumPy sums those in another order
        level = float(np.median(g.reshape(hh // f, f, ww // f, f).mean(axis=(1, 3))))
    dev = np.maximum(level - lo, hi - level)
    top = float(dev.max())
    if top < min_contrast:
        return None
    rows, cols = np.nonzero(dev > max(0.5 * top, min_contrast))
    x0, x1, y0, y1 = cols.min() * f, (cols.max() + 1) * f, rows.min() * f, (rows.max() + 1) * f
    m = max(x1 - x0, y1 - y0) // 2 + 2 * f  # a margin: the paper around the ink sets its level
    x0, y0, x1, y1 = max(0, x0 - m), max(0, y0 - m), min(w, x1 + m), min(h, y1 + m)
    if max(x1 - x0, y1 - y0) > 0.6 * max(h, w):
        return None
    return int(x0), int(y0), int(x1), int(y1)


def to_grey(dec: Decoded, settings: PreprocessSettings, work_size: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Grey float32 (h, w) in [0, 1], downscaled to ``work_size``, and the (3, 3) map from its
    pixels to the input image's pixels. A large image is first cropped to its ink
    (:func:`_ink_window`), so a small digit on a big page or a long strip keeps its pixels."""
    colour, alpha = dec.colour, dec.alpha
    inv_full = np.float32(1.0 / dec.full_scale)
    if colour.ndim == 3:
        colour = cv2.cvtColor(colour, cv2.COLOR_RGB2GRAY)
    crop = np.eye(3)
    win = None if work_size is None else _ink_window(colour, alpha, dec.full_scale, work_size, settings.min_contrast)
    if win is not None:
        x0, y0, x1, y1 = win
        colour = colour[y0:y1, x0:x1]
        alpha = None if alpha is None else alpha[y0:y1, x0:x1]
        crop[:2, 2] = (x0, y0)
    if alpha is None:
        g, n = _halve(colour, work_size)
        grey = np.multiply(g, inv_full, dtype=np.float32)  # one pass: g converted exactly, then scaled
        if g.dtype != np.uint8 and g.dtype != np.uint16:
            np.clip(grey, 0.0, 1.0, out=grey)
    else:
        a = alpha.astype(np.float32) * inv_full
        pre, n = _halve(colour.astype(np.float32) * inv_full * a, work_size)
        a, _ = _halve(a, work_size)
        grey = pre + (1.0 - a)
        # Ink drawn only in the alpha channel (e.g. white strokes on a transparent page).
        if float(np.ptp(grey)) < settings.min_contrast and float(np.ptp(a)) >= settings.min_contrast:
            grey = 1.0 - a
        grey = np.clip(grey, 0.0, 1.0).astype(np.float32, copy=False)
    f = float(2**n)
    if work_size is not None and max(grey.shape) < _MIN_WORK:
        # Small images (MNIST's 28 x 28): work on a smooth, upsampled copy so that edges and
        # the medial axis fall between the original pixels.
        u = int(np.ceil(_MIN_WORK / max(grey.shape)))
        grey = np.asarray(
            cv2.resize(grey, (grey.shape[1] * u, grey.shape[0] * u), interpolation=cv2.INTER_LINEAR), dtype=np.float32
        )
        f /= u
    return np.ascontiguousarray(grey), dec.to_input @ crop @ np.diag([f, f, 1.0])


def read_image(source: ImageSource, *, settings: PreprocessSettings | None = None) -> np.ndarray:
    """Read and validate an image: grey, full size.

    Parameters
    ----------
    source : str, os.PathLike, np.ndarray or PIL.Image.Image
        An image file (PNG, JPEG, BMP, TIFF, ...) or an image array (see the module notes).
    settings : PreprocessSettings, optional
        Only ``max_pixels``, ``min_side_px`` and ``min_contrast`` (alpha-only ink) are used.

    Returns
    -------
    np.ndarray, shape (H, W), float32
        Grey levels in [0, 1] (0 black, 1 white) of the upright image, alpha composited over
        white. Polarity is left as it is.

    Raises
    ------
    ImageNotFoundError
        The path does not exist or is not a regular file.
    ImageUnreadableError
        The file cannot be opened (permissions).
    NotAnImageError
        The file is empty, truncated, corrupt or not an image; or the array is malformed.
    ImageTooLargeError
        More than ``max_pixels`` pixels (refused from the header, before decoding).
    BlankImageError
        A side shorter than ``min_side_px``.
    """
    s = settings or DEFAULT_SETTINGS
    dec = decode(source, s, None)
    grey, _ = to_grey(dec, s, None)
    return grey
