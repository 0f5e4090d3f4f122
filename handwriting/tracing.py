"""The product's whole image-to-path step: image -> digits -> network -> roll-out -> refinement
-> pen paths in the image's pixels.

::

    image --preprocess_digits--> Preprocessed (one per digit, left to right)
          --model--> DMP (55) --refine (on the digit's ink)--> DMP (55)
          --rollout--> (301, 2) network px --transform--> (301, 2) image px

:func:`trace` is what ``handwrite`` uses (:func:`handwriting.pipeline.run` calls
:func:`trace_digits` on the digits it has preprocessed), so a path from ``trace`` is the path
the robot writes. (The module is ``tracing``, not ``trace``, so that importing it does not
shadow the function ``handwriting.trace``.)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from handwriting.refine import DEFAULT_REFINE, RefineSettings

if TYPE_CHECKING:  # pragma: no cover
    from handwriting.image_settings import ImageSource, Preprocessed

__all__ = ["Traced", "trace", "trace_details", "trace_digits", "trace_images", "trace_images_details"]


@dataclass(frozen=True)
class Traced:
    """What the image-to-path step found, one entry per digit (left to right).

    Attributes
    ----------
    digits : list of Preprocessed
        The network inputs and their transforms (network px -> image px).
    predicted : (N, 55) float64 array
        The network's DMPs (network px).
    params : (N, 55) float64 array
        The DMPs the paths come from: ``predicted`` refined on the ink (or ``predicted`` itself
        without refinement).
    paths_net : (N, 301, 2) float64 array
        Roll-outs of ``params`` in network px.
    predicted_net : (N, 301, 2) float64 array
        Roll-outs of ``predicted`` (the network's own paths) in network px.
    paths : list of (301, 2) float64 arrays
        The same paths in the input image's pixels (pixel (r, c) has its centre at
        (c + 0.5, r + 0.5)).
    refined : bool
    style : str or None
        The style code asked for (None: the model's default).
    """

    digits: list[Any]
    predicted: np.ndarray
    params: np.ndarray
    paths_net: np.ndarray
    predicted_net: np.ndarray
    paths: list[np.ndarray]
    refined: bool
    style: str | None

    @property
    def network_paths(self) -> list[np.ndarray]:
        """The network's own paths (``predicted_net``, before refinement) in the input image's
        pixels: what ``paths`` is without refinement."""
        from handwriting.affine import map_points

        return [map_points(d.transform, p) for d, p in zip(self.digits, self.predicted_net)]


_MODEL: list[Any] = []


def _shipped_model() -> Any:
    """The shipped model, loaded once."""
    if not _MODEL:
        import handwriting

        _MODEL.append(handwriting.load_model())
    return _MODEL[0]


def trace_digits(
    digits: Sequence[Preprocessed],
    model: Any,
    style: str | None = None,
    refine: bool = True,
    settings: RefineSettings = DEFAULT_REFINE,
) -> Traced:
    """Pen paths of preprocessed digits (:func:`handwriting.segment.preprocess_digits`).

    Parameters
    ----------
    digits : sequence of Preprocessed
        At least one.
    model : HandwritingModel
        Anything with ``predict_dmp(images, style)`` and ``dmp_config``.
    style : str, optional
        The pen convention (None: the model's default); an unknown one raises ModelError.
    refine : bool
        Refine each DMP on its digit's ink (:mod:`handwriting.refine`).
    settings : RefineSettings

    Returns
    -------
    Traced
    """
    from handwriting.affine import map_points
    from handwriting.dmp import rollout
    from handwriting.refine import refine_batch

    if len(digits) == 0:
        raise ValueError("trace_digits needs at least one digit")
    inputs = np.stack([np.asarray(d.image, dtype=np.float32) for d in digits])
    predicted = np.asarray(model.predict_dmp(inputs, style), dtype=np.float64).reshape(len(digits), -1)
    cfg = model.dmp_config
    predicted_net = np.asarray(rollout(predicted, cfg), dtype=np.float64).reshape(len(digits), -1, 2)
    if refine:
        params = refine_batch(predicted, inputs, cfg, settings)
        paths_net = np.asarray(rollout(params, cfg), dtype=np.float64).reshape(len(digits), -1, 2)
    else:
        params, paths_net = predicted.copy(), predicted_net.copy()
    paths = [map_points(d.transform, p) for d, p in zip(digits, paths_net)]
    return Traced(list(digits), predicted, params, paths_net, predicted_net, paths, bool(refine), style)


def trace_details(
    image: ImageSource,
    style: str | None = None,
    refine: bool = True,
    *,
    model: Any = None,
    settings: RefineSettings = DEFAULT_REFINE,
) -> Traced:
    """:func:`trace` with everything found on the way (:class:`Traced`)."""
    from handwriting.segment import preprocess_digits

    digits = preprocess_digits(image)
    return trace_digits(digits, model if model is not None else _shipped_model(), style, refine, settings)


def trace(
    image: ImageSource,
    style: str | None = None,
    refine: bool = True,
    *,
    model: Any = None,
    settings: RefineSettings = DEFAULT_REFINE,
) -> list[np.ndarray]:
    """The pen path of every digit of an image, as ``handwrite`` writes them.

    Parameters
    ----------
    image : str, os.PathLike, np.ndarray or PIL.Image.Image
        Any image :func:`handwriting.image_files.read_image` reads (a digit or a number).
    style : str, optional
        ``"human"`` (how people write; the shipped model's default) or ``"paper"``.
    refine : bool
        Shape refinement on the ink (default on; ``handwrite --no-refine`` turns it off).
    model : HandwritingModel, optional
        Default: the shipped model (loaded once).
    settings : RefineSettings
        The refinement's weights.

    Returns
    -------
    list of (301, 2) float64 arrays
        One path per digit, left to right, in the input image's pixel coordinates (x right,
        y down; pixel (r, c) has its centre at (c + 0.5, r + 0.5)), sampled at equal times
        t_k = k tau / 300 of the DMP.

    Raises
    ------
    The errors of :func:`handwriting.segment.preprocess_digits` (unreadable image, nothing
    digit-like: HandwriteError subclasses) and ModelError for an unknown style.
    """
    return trace_details(image, style, refine, model=model, settings=settings).paths


def trace_images(
    images: Sequence[Any] | np.ndarray,
    model: Any,
    style: str | None = None,
    refine: bool = True,
    settings: RefineSettings = DEFAULT_REFINE,
) -> tuple[list[np.ndarray], int]:
    """:func:`trace` of each of many single-digit images, as one path per image (what the robot
    would write; a digit the segmentation splits in two gives their paths joined, left to right).

    Returns the paths (image px) and how many images the product refused as holding no digit
    (:class:`handwriting.errors.HandwriteError`); those are traced as one digit through
    :func:`handwriting.images.preprocess_details` instead, so that every image has a path.
    """
    traced, refused = trace_images_details(images, model, style, refine, settings)
    return [np.concatenate(t.paths) for t in traced], refused


def trace_images_details(
    images: Sequence[Any] | np.ndarray,
    model: Any,
    style: str | None = None,
    refine: bool = True,
    settings: RefineSettings = DEFAULT_REFINE,
) -> tuple[list[Traced], int]:
    """:func:`trace_images` with each image's :class:`Traced` (its ``paths`` joined are the
    image's path; with refinement, ``network_paths`` joined are the path without it)."""
    from handwriting.errors import HandwriteError
    from handwriting.images import preprocess_details
    from handwriting.segment import preprocess_digits

    out: list[Traced] = []
    refused = 0
    for img in images:
        digits: Sequence[Any]
        try:
            digits = preprocess_digits(img)
        except HandwriteError:
            refused += 1
            digits = [preprocess_details(img)]
        out.append(trace_digits(digits, model, style, refine, settings))
    return out, refused
