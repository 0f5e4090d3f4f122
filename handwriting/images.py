"""Reading any image a person makes and preprocessing it into the network's 40 x 40 input.

Pipeline (:func:`preprocess`; :func:`handwriting.segment.preprocess_digits` does it for each
digit of a number)::

    file or array ──read──▶ grey (H, W) ──halve / upsample──▶ work image (max side ``work_size``)
        ──polarity, paper level (median), threshold, specks──▶ ink (ink = high)
        ──stroke width, pen-path box──▶ scale + centre ──▶ supersampled canvas
        ──re-stroke along the medial axis (or keep the stroke)──▶ (40, 40) float32, white on black

Where each step lives: :mod:`handwriting.image_files` reads and decodes (files, pages, arrays
-> the grey work image, :func:`read_image`); :mod:`handwriting.ink` finds the ink and its medial
axis (:func:`ink_mask`, :func:`stroke_width`, :func:`medial_axis_points`); this module draws the
network input (:func:`preprocess`, :func:`preprocess_details`); :mod:`handwriting.image_settings`
holds :class:`PreprocessSettings` and :class:`Preprocessed`, :mod:`handwriting.affine` the 2 x 3
maps (:func:`map_points`, :func:`invert_affine`). Every public name is importable from here.

Polarity: the paper is what a large median filter sees; the ink is what stands out from it,
darker (dark on light) or lighter (light on dark); when both stand out alike, the page's border
decides. The paper level is estimated twice, the second time with the ink found the first time
left out, so uneven light, paper texture and bold strokes do not count as ink.

Conventions (CONTRACT.md): x = column (right), y = row (down), origin at the top-left corner;
pixel (row r, col c) has its centre at (c + 0.5, r + 0.5). Every affine here maps such
continuous coordinates: a 2 x 3 matrix ``A`` maps ``p`` to ``A[:, :2] @ p + A[:, 2]``.

The output sits the way the synthetic training digits sit (REFERENCE.md): the pen path's
bounding box is ``target_height_px`` high (4 digit units at 40/7 px per unit = 22.86 px),
its width is kept in proportion (capped at ``max_width_px``), the box is centred at (20, 20),
and the stroke is ``stroke_width_px`` wide. The pen path is estimated as the ink's medial axis,
so a thick marker digit and a thin pencil digit give the same network input.

Images: PNG, JPEG, BMP, TIFF (anything Pillow reads), any size from ``min_side_px`` up to
``max_pixels``, 1-bit, grey, palette, RGB, RGBA, grey+alpha, 8 or 16 bit or float, dark ink on
light paper or light on dark. Alpha is composited over white; ink drawn only in the alpha
channel (a transparent page with opaque white strokes) is read from the alpha channel. A JPEG's
EXIF orientation is applied (coordinates refer to the image as viewers show it). Arrays are
RGB(A) in the channel order of Pillow and matplotlib (convert OpenCV's BGR first); integer
arrays are scaled by their type's range (uint8 / 255, uint16 / 65535), float arrays must lie in
[0, 1].
"""

from __future__ import annotations

from typing import Literal, overload

import cv2
import numpy as np

from handwriting.affine import invert_affine, map_points
from handwriting.errors import BlankImageError
from handwriting.image_files import block_mean, decode, read_image, to_grey
from handwriting.image_settings import (
    DEFAULT_SETTINGS,
    DIGIT_HEIGHT_PX,
    ImageSource,
    Polarity,
    Preprocessed,
    PreprocessSettings,
)
from handwriting.ink import (
    Ink,
    find_ink,
    ink_mask,
    mask_box,
    medial_axis_points,
    medial_ridge,
    stroke_width,
)

__all__ = [
    "PreprocessSettings",
    "Preprocessed",
    "Polarity",
    "ImageSource",
    "DIGIT_HEIGHT_PX",
    "read_image",
    "ink_mask",
    "stroke_width",
    "preprocess",
    "preprocess_details",
    "invert_affine",
    "map_points",
    "medial_axis_points",
]


# ------------------------------------------------------------------------------------------
# Drawing the network input
# ------------------------------------------------------------------------------------------


def _canvas(ink: Ink, s: PreprocessSettings, scale: float, cx: float, cy: float, thin_guard: bool) -> np.ndarray:
    """The soft ink resampled onto the supersampled canvas: canvas u = scale_c (x - cx) + C / 2.

    Returns float32 (C, C), ink strength in [0, 1] (1 at the ink's core).
    """
    k = s.supersample
    C = s.size * k
    sc = scale * k
    h, w = ink.ink.shape
    half = C / (2.0 * sc) + 2.0
    x0, x1 = max(0, int(np.floor(cx - half))), min(w, int(np.ceil(cx + half)))
    y0, y1 = max(0, int(np.floor(cy - half))), min(h, int(np.ceil(cy + half)))
    crop = ink.soft(y0, y1, x0, x1)
    if thin_guard and ink.width * sc < 3.0:
        # Too thin to survive resampling: widen (the medial axis stays where it is).
        d = int(np.ceil((3.0 / sc - ink.width) / 2.0))
        if d > 0:
            crop = cv2.dilate(crop, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * d + 1, 2 * d + 1)))
    ax = ay = 1.0
    if sc < 0.8:
        dsize = (max(1, round((x1 - x0) * sc)), max(1, round((y1 - y0) * sc)))
        ax, ay = dsize[0] / (x1 - x0), dsize[1] / (y1 - y0)
        crop = cv2.resize(crop, dsize, interpolation=cv2.INTER_AREA)
    # continuous: u = (sc / ax) * xp + sc * (x0 - cx) + C / 2, with xp the crop's coordinate
    a_x, a_y = sc / ax, sc / ay
    b_x, b_y = sc * (x0 - cx) + C / 2.0, sc * (y0 - cy) + C / 2.0
    M = np.array([[a_x, 0.0, 0.5 * a_x + b_x - 0.5], [0.0, a_y, 0.5 * a_y + b_y - 0.5]], dtype=np.float64)
    return cv2.warpAffine(crop, M, (C, C), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)


# Calibrated on digits of 100 - 1200 px drawn with pens of 0.5 - 15 % of their height: with it,
# the output's ink per unit path length is stroke_width_px (2.04 px on average for 2 px over
# 30 digits, each between 1.86 and 2.26).
_RIDGE_OFFSET = 0.3


def _restroke(canvas_mask: np.ndarray, radius: float, k: int) -> np.ndarray:
    """Re-draw binary ink along its medial axis with a pen of ``radius`` (canvas pixels) and
    average it over ``k`` x ``k`` blocks: the (C / k, C / k) output.

    Returns float32 coverage in [0, 1] (one-pixel soft edge), block-averaged: the same bits as
    :func:`_restroke_full`, computed on boxes around the ink (its distance transforms are exact
    integer chamfer sums, the same on a crop that holds every pixel they reach).
    """
    C = canvas_mask.shape[0]
    # the ink's box and 2 px of paper around it (the 5 x 5 mask's longest step)
    x0, y0, x1, y1 = mask_box(canvas_mask)
    x0, y0, x1, y1 = max(0, x0 - 2), max(0, y0 - 2), min(C, x1 + 2), min(C, y1 + 2)
    dt = cv2.distanceTransform(canvas_mask[y0:y1, x0:x1].view(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_5)
    ridge, _ = medial_ridge(dt)
    # Coverage falls from 1 to 0 over one canvas pixel at ``radius`` from the ridge (which is
    # itself one to two pixels thick, hence the calibrated offset). It is measured on the
    # ridge's box and as far around it as the pen reaches (further on, the chamfer distance,
    # at least the larger of |dx| and |dy|, exceeds the pen), in whole k x k blocks.
    reach = radius + _RIDGE_OFFSET
    rx0, ry0, rx1, ry1 = mask_box(ridge)
    ridge = ridge[ry0:ry1, rx0:rx1]
    rx0, ry0, rx1, ry1 = x0 + rx0, y0 + ry0, x0 + rx1, y0 + ry1  # on the canvas
    m = int(np.ceil(reach)) + 1
    # that box grown by m, clipped to the canvas, its edges moved out to multiples of k
    bx0, by0 = max(0, rx0 - m) // k * k, max(0, ry0 - m) // k * k
    bx1, by1 = -(-min(C, rx1 + m) // k) * k, -(-min(C, ry1 + m) // k) * k
    near = np.ones((by1 - by0, bx1 - bx0), dtype=np.uint8)  # 0 on the ridge
    near[ry0 - by0 : ry1 - by0, rx0 - bx0 : rx1 - bx0] = ~ridge
    dist = cv2.distanceTransform(near, cv2.DIST_L2, cv2.DIST_MASK_5)
    out = np.zeros((C // k, C // k), dtype=np.float32)
    out[by0 // k : by1 // k, bx0 // k : bx1 // k] = block_mean(np.clip(reach - dist, 0.0, 1.0), k)
    return out


def _restroke_full(canvas_mask: np.ndarray, radius: float, k: int) -> np.ndarray:
    """:func:`_restroke` on the whole canvas (the reference its crops are tested against)."""
    dt = cv2.distanceTransform(canvas_mask.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_5)
    ridge, _ = medial_ridge(dt)
    dist = cv2.distanceTransform((~ridge).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_5)
    canvas = np.clip(radius + _RIDGE_OFFSET - dist, 0.0, 1.0).astype(np.float32)
    return canvas.reshape(canvas.shape[0] // k, k, canvas.shape[1] // k, k).mean(axis=(1, 3))


def render(
    ink: Ink, s: PreprocessSettings, work_to_input: np.ndarray, input_size: tuple[int, int], name: str
) -> Preprocessed:
    """Scale, centre and draw the kept ink as the network input."""
    h, w = ink.labels.shape
    x0, y0, x1, y1 = ink.bbox
    # The pen path's box: the ink's box less half a stroke on each side, except where the ink
    # runs off the image (there the path may go on to the edge).
    # The pen path's box, two estimates averaged: (1) the ink's box less half a stroke on each
    # side, except where the ink runs off the image (there the path may go on to the edge);
    # (2) the box of the ink's medial axis. Over digits of 16 - 900 px with pens of 1 - 15 %
    # of their height, the average gets the path's height to about 0.1 px rms in the network
    # frame (0.2 px for digits under 50 px), better than either estimate alone.
    half = 0.5 * ink.width
    a0, b0, a1, b1 = ink.axis_box
    px0 = 0.5 * (x0 + (half if x0 > 0 else 0.0) + a0)
    py0 = 0.5 * (y0 + (half if y0 > 0 else 0.0) + b0)
    px1 = 0.5 * (x1 - (half if x1 < w else 0.0) + a1)
    py1 = 0.5 * (y1 - (half if y1 < h else 0.0) + b1)
    path_w, path_h = max(px1 - px0, 0.0), max(py1 - py0, 0.0)
    if max(path_w, path_h) < 1.0:
        raise BlankImageError(f"image {name} holds only a dot of ink, no digit")
    scale = min(
        s.target_height_px / path_h if path_h > 0 else np.inf,
        s.width_cap_px / path_w if path_w > 0 else np.inf,
    )
    cx, cy = 0.5 * (px0 + px1), 0.5 * (py0 + py1)
    k = s.supersample
    if s.stroke_width_px is None:
        out = block_mean(np.clip(_canvas(ink, s, scale, cx, cy, thin_guard=False), 0.0, 1.0), k)
    else:
        warped = _canvas(ink, s, scale, cx, cy, thin_guard=True)
        cmask = warped > ink.threshold / ink.level
        if not cmask.any():
            raise BlankImageError(f"image {name} holds no ink at the network's resolution")
        out = _restroke(cmask, 0.5 * s.stroke_width_px * k, k)
    if not s.antialias:
        out = (out >= 0.5).astype(np.float32)
    if s.blur_sigma_px > 0:
        out = cv2.GaussianBlur(out, (0, 0), s.blur_sigma_px, borderType=cv2.BORDER_CONSTANT)
    out = np.clip(out, 0.0, 1.0).astype(np.float32)

    # network (X, Y) -> work x = (X - size / 2) / scale + cx -> input image
    net_to_work = np.array(
        [[1.0 / scale, 0.0, cx - s.size / (2.0 * scale)], [0.0, 1.0 / scale, cy - s.size / (2.0 * scale)], [0, 0, 1.0]]
    )
    A = (work_to_input @ net_to_work)[:2]
    corners = map_points(work_to_input[:2], np.array([[x0, y0], [x1, y1]], dtype=np.float64))
    bx0, by0 = corners.min(axis=0)
    bx1, by1 = corners.max(axis=0)
    px_per_work = float(np.sqrt(abs(np.linalg.det(work_to_input[:2, :2]))))
    return Preprocessed(
        image=out,
        transform=A,
        polarity=ink.polarity,
        stroke_width_px=ink.width * px_per_work,
        ink_bbox=(float(bx0), float(by0), float(bx1), float(by1)),
        input_size=input_size,
    )


def preprocess_details(image: ImageSource, *, settings: PreprocessSettings | None = None) -> Preprocessed:
    """Preprocess an image into the network input and report what was found.

    Parameters
    ----------
    image : str, os.PathLike, np.ndarray or PIL.Image.Image
        See :func:`read_image`.
    settings : PreprocessSettings, optional
        Defaults match the synthetic training digits.

    Returns
    -------
    Preprocessed
        The input (size, size) float32 in [0, 1], white on black; the transform network pixel
        -> input pixel; the polarity; the input's stroke width; the ink's bounding box.

    Raises
    ------
    BlankImageError
        A blank or constant image, only specks of ink, or an image too small to hold a digit;
        and every error of :func:`read_image`.
    """
    s = settings or DEFAULT_SETTINGS
    dec = decode(image, s, s.work_size)
    grey, work_to_input = to_grey(dec, s, s.work_size)
    ink = find_ink(grey, s, dec.name)
    return render(ink, s, work_to_input, dec.input_size, dec.name)


@overload
def preprocess(
    image: ImageSource, *, return_transform: Literal[False] = ..., settings: PreprocessSettings | None = ...
) -> np.ndarray: ...


@overload
def preprocess(
    image: ImageSource, *, return_transform: Literal[True], settings: PreprocessSettings | None = ...
) -> tuple[np.ndarray, np.ndarray]: ...


def preprocess(
    image: ImageSource, *, return_transform: bool = False, settings: PreprocessSettings | None = None
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Turn any image of a digit into the network's input.

    Parameters
    ----------
    image : str, os.PathLike, np.ndarray or PIL.Image.Image
        An image file or array (see :func:`read_image`): any size, grey/RGB/RGBA, 8 or 16 bit,
        dark ink on light paper or light on dark.
    return_transform : bool
        Also return the affine map from network pixels to the input image's pixels.
    settings : PreprocessSettings, optional
        Target height, stroke width, look; defaults match the synthetic training digits.

    Returns
    -------
    x : np.ndarray, shape (size, size), float32
        In [0, 1], white ink on black, the digit's pen path ``target_height_px`` high and
        centred on its bounding box at (size / 2, size / 2).
    A : np.ndarray, shape (2, 3), float64
        Only with ``return_transform``: network pixel (x, y) -> input image pixel (x, y)
        (pixel centres at (c + 0.5, r + 0.5) in both). Map a predicted trajectory onto the
        image with ``map_points(A, traj)``.

    Raises
    ------
    ImageNotFoundError, ImageUnreadableError, NotAnImageError, ImageTooLargeError, BlankImageError
        See :func:`read_image` and :func:`preprocess_details`.
    """
    res = preprocess_details(image, settings=settings)
    if return_transform:
        return res.image, res.transform
    return res.image
