"""What preprocessing is asked to do and what it reports: :class:`PreprocessSettings` (the
network input's size, the digit's height and stroke, the limits on what is read) and
:class:`Preprocessed` (the input, its transform to the image, what was learnt on the way).

The steps that use them: :mod:`handwriting.image_files` (reading), :mod:`handwriting.ink`
(finding the ink), :mod:`handwriting.images` (drawing the network input, :func:`preprocess`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Literal

import numpy as np
from PIL import Image

__all__ = ["PreprocessSettings", "DEFAULT_SETTINGS", "Preprocessed", "Polarity", "ImageSource", "DIGIT_HEIGHT_PX"]

Polarity = Literal["dark-on-light", "light-on-dark"]
ImageSource = str | os.PathLike | np.ndarray | Image.Image

#: Height of a synthetic training digit's pen path in network pixels: 4 units at 40/7 px/unit.
DIGIT_HEIGHT_PX: float = 4.0 * 40.0 / 7.0


@dataclass(frozen=True)
class PreprocessSettings:
    """How :func:`handwriting.images.preprocess` reads an image and draws the network input.

    Attributes
    ----------
    size : int
        Side of the (square) network input in pixels.
    target_height_px : float
        Height of the digit's pen path (the ink's medial axis, not the ink's outer edge) in
        network pixels. The synthetic training digits are 4 digit units high at 40/7 px per
        unit: 22.86 px.
    max_width_px : float or None
        Cap on the pen path's width in network pixels (None: the target height). A digit
        wider than this is scaled down to fit, keeping its aspect ratio.
    stroke_width_px : float or None
        Stroke width of the output in network pixels (the synthetic digits: 2 px, ink within
        1 px of the path), measured as ink per unit length of path (within about 10 %). None
        keeps the input's own stroke, scaled with the digit.
    antialias : bool
        True: soft, area-sampled stroke edges. False: binary pixels (ink where the pixel is at
        least half covered), like the synthetic renderer's hard raster.
    blur_sigma_px : float
        Gaussian blur applied to the 40 x 40 output (0: none), in network pixels.
    supersample : int
        The digit is drawn on a canvas ``supersample`` times finer than the output.
    work_size : int
        Larger inputs are first downscaled (area averaging) so that their longer side is at
        most this many pixels; every later step runs at that resolution.
    max_pixels : int
        Images with more pixels are refused from their header, before decoding.
    min_side_px : int
        Images with a shorter side are refused (too small to hold a digit).
    min_contrast : float
        Least ink contrast against the local paper (grey levels in [0, 1]) for the image not
        to count as blank.
    speck_fraction : float
        Ink components smaller than this fraction of the largest component's area are specks
        and are ignored.
    """

    size: int = 40
    target_height_px: float = DIGIT_HEIGHT_PX
    max_width_px: float | None = None
    stroke_width_px: float | None = 2.0
    antialias: bool = True
    blur_sigma_px: float = 0.0
    supersample: int = 4
    work_size: int = 512
    max_pixels: int = 50_000_000
    min_side_px: int = 8
    min_contrast: float = 0.15
    speck_fraction: float = 0.05

    def __post_init__(self) -> None:
        def need(ok: bool, what: str) -> None:
            if not ok:
                raise ValueError(f"PreprocessSettings: {what}")

        need(isinstance(self.size, int) and self.size >= 8, f"size must be an integer >= 8, got {self.size!r}")
        need(
            0 < self.target_height_px < self.size,
            f"target_height_px must lie in (0, size={self.size}), got {self.target_height_px!r}",
        )
        need(
            self.max_width_px is None or 0 < self.max_width_px < self.size,
            f"max_width_px must be None or lie in (0, size={self.size}), got {self.max_width_px!r}",
        )
        need(
            self.stroke_width_px is None or 0 < self.stroke_width_px <= self.size / 4,
            f"stroke_width_px must be None or lie in (0, {self.size / 4}], got {self.stroke_width_px!r}",
        )
        need(self.blur_sigma_px >= 0, f"blur_sigma_px must be >= 0, got {self.blur_sigma_px!r}")
        need(
            isinstance(self.supersample, int) and 1 <= self.supersample <= 16,
            f"supersample must be an integer in [1, 16], got {self.supersample!r}",
        )
        need(
            isinstance(self.work_size, int) and self.work_size >= 64,
            f"work_size must be an integer >= 64, got {self.work_size!r}",
        )
        need(
            isinstance(self.max_pixels, int) and self.max_pixels >= 64,
            f"max_pixels must be an integer >= 64, got {self.max_pixels!r}",
        )
        need(
            isinstance(self.min_side_px, int) and self.min_side_px >= 2,
            f"min_side_px must be an integer >= 2, got {self.min_side_px!r}",
        )
        need(0 < self.min_contrast < 1, f"min_contrast must lie in (0, 1), got {self.min_contrast!r}")
        need(0 <= self.speck_fraction < 1, f"speck_fraction must lie in [0, 1), got {self.speck_fraction!r}")

    @property
    def width_cap_px(self) -> float:
        """The effective cap on the pen path's width (network pixels)."""
        return self.target_height_px if self.max_width_px is None else self.max_width_px


DEFAULT_SETTINGS = PreprocessSettings()


@dataclass(frozen=True)
class Preprocessed:
    """The network input and what was learnt about the image on the way.

    Attributes
    ----------
    image : np.ndarray
        float32 (size, size) in [0, 1], white ink on black.
    transform : np.ndarray
        float64 (2, 3): network pixel (x, y) -> input image pixel (x, y).
    polarity : {"dark-on-light", "light-on-dark"}
        What the input looked like.
    stroke_width_px : float
        The input's estimated stroke width, in input image pixels.
    ink_bbox : tuple of float
        (x0, y0, x1, y1) of the ink that was kept (specks dropped), in input image pixels.
    input_size : tuple of int
        (width, height) of the input image in pixels.
    """

    image: np.ndarray
    transform: np.ndarray
    polarity: Polarity
    stroke_width_px: float
    ink_bbox: tuple[float, float, float, float]
    input_size: tuple[int, int]
