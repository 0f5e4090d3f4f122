"""What every trained model is, whatever runs its network: the model-file constants, the shipped
files' paths, the style codes and their checks, the check of a batch of network inputs, and
:class:`TrainedModel` (the fields both models hold and the predictions they make from their
network's scaled outputs).

NumPy only. :class:`handwriting.inference.NumpyModel` (the network in NumPy, the run path) and
:class:`handwriting.models.HandwritingModel` (torch, training) are the two kinds; both import
this module, ``models`` never imports ``inference``, and ``inference`` imports ``models`` only to
read a ``.pt``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from handwriting import dmp as dmpmod
from handwriting.dmp import DMPConfig
from handwriting.errors import ImageError, ModelError
from handwriting.numpy_net import IMAGE_SIZE
from handwriting.scaling import ParamScaler

__all__ = [
    "MODEL_FORMAT",
    "PAPER_STYLE",
    "HUMAN_STYLE",
    "default_model_path",
    "default_weights_path",
    "style_code",
    "model_styles",
    "TrainedModel",
    "check_images",
    "check_model_file",
]


MODEL_FORMAT = "handwrite-model"
PAPER_STYLE = "paper"
"""The pen conventions of the paper's generator (the five synthetic test sets)."""
HUMAN_STYLE = "human"
"""The conventions people write with (:mod:`handwriting.human_digits`, real handwriting)."""


def default_model_path() -> Path:
    """The shipped model file, ``handwriting/weights/default.pt``."""
    return Path(__file__).resolve().parent / "weights" / "default.pt"


def default_weights_path() -> Path:
    """The shipped model's weights for NumPy, ``handwriting/weights/default.npz``."""
    return default_model_path().with_suffix(".npz")


def style_code(styles: list[str], default_style: str | None, style: str | None) -> int | None:
    """The code index of ``style`` (None: ``default_style``) among a model's ``styles``; None for
    a model without styles (the NumPy and the torch model share it).

    Raises
    ------
    ModelError
        An unknown style (the message lists the valid ones), or a named style for a model
        without styles.
    """
    if not styles:
        if style is None:
            return None
        raise ModelError(f"this model has no style codes; it cannot follow style {style!r} (pass no style)")
    name = default_style if style is None else style
    if not isinstance(name, str) or name not in styles:
        raise ModelError(f"unknown style {name!r} (choose from {', '.join(styles)})")
    return styles.index(name)


def model_styles(styles: Sequence[str], n_codes: int, default_style: str | None) -> tuple[list[str], str | None]:
    """A model's style names and default style, checked against its network's ``n_codes`` style
    inputs (the NumPy and the torch model share it).

    Returns the names (as str, in code order) and the default style: ``default_style``, or when
    None ``"human"`` if the model has it, else its first style; None for a model without styles.

    Raises
    ------
    ModelError
        The names do not match the network's style input or repeat, or ``default_style`` is not
        one of them (or is given for a model without styles).
    """
    names = [str(s) for s in styles]
    if len(names) != n_codes:
        raise ModelError(f"the network takes {n_codes} style codes but the model names {len(names)} styles")
    if len(set(names)) != len(names):
        raise ModelError(f"style names repeat: {names}")
    if not names:
        if default_style is not None:
            raise ModelError("a model without styles has no default style")
        return names, None
    if default_style is None:
        default_style = HUMAN_STYLE if HUMAN_STYLE in names else names[0]
    if default_style not in names:
        raise ModelError(f"default style {default_style!r} is not one of the model's styles ({', '.join(names)})")
    return names, default_style


@dataclass
class TrainedModel:
    """What both models hold and predict: :class:`handwriting.inference.NumpyModel` and
    :class:`handwriting.models.HandwritingModel` differ only in their network (``net``: NumPy or
    torch) and its :meth:`predict_scaled`; the DMPs, the paths and the style codes follow from
    it here, the same for both.

    Attributes
    ----------
    net : the network (outputs 54 scaled parameters; ``n_styles`` style inputs, 0 without)
    arch : str
        ``"imednet"`` or ``"cimednet"``.
    arch_kwargs : dict
        Keyword arguments of the network's constructor.
    scaler : ParamScaler
    dmp_config : DMPConfig
    info : dict
        Training data description, training settings and measured metrics (plain values).
    styles : list of str
        Names of the network's style codes, in code order (e.g. ``["paper", "human"]``); empty
        for a network without a style input.
    default_style : str, optional
        The style used when a prediction names none (one of ``styles``; None without styles).

    Raises
    ------
    ModelError
        ``styles`` does not match the network's style input, repeats a name, or
        ``default_style`` is not one of them (:func:`model_styles`).
    """

    net: Any
    arch: str
    arch_kwargs: dict
    scaler: ParamScaler
    dmp_config: DMPConfig = field(default_factory=DMPConfig)
    info: dict = field(default_factory=dict)
    styles: list[str] = field(default_factory=list)
    default_style: str | None = None

    def __post_init__(self) -> None:
        n = int(getattr(self.net, "n_styles", 0))
        self.styles, self.default_style = model_styles(self.styles, n, self.default_style)

    def predict_scaled(self, images: np.ndarray, style: str | None = None, *, batch_size: int = 1024) -> np.ndarray:
        """(N, 40, 40) -> (N, 54) network outputs (scaled parameters), float64."""
        raise NotImplementedError

    def style_index(self, style: str | None = None) -> int | None:
        """The code index of ``style`` (None: the default style); None for a model without styles.

        Raises
        ------
        ModelError
            An unknown style (the message lists the valid ones), or a named style for a model
            without styles.
        """
        return style_code(self.styles, self.default_style, style)

    def predict_dmp(self, images: np.ndarray, style: str | None = None, *, batch_size: int = 1024) -> np.ndarray:
        """DMP parameters of each image.

        Parameters
        ----------
        images : (N, 40, 40) float32 array (or one (40, 40) image)
            Preprocessed network inputs (:func:`handwriting.preprocess`), white ink on black.
        style : str, optional
            The pen convention to write in, one of :attr:`styles` (None: :attr:`default_style`,
            ``"human"`` for the shipped model: how people write; ``"paper"``: the paper's
            generator). A model without styles takes None only.
        batch_size : int
            Images per forward pass.

        Returns
        -------
        (N, 55) float64 array (or (55,) for one image) in network-input pixels, tau in s.

        Raises
        ------
        ImageError
            Wrong shape, NaN or infinite pixels.
        ModelError
            An unknown style (the message lists the valid ones).
        """
        single = np.ndim(images) == 2
        p = self.scaler.unscale(self.predict_scaled(images, style, batch_size=batch_size), self.dmp_config)
        return p[0] if single else p

    def predict_trajectories(
        self, images: np.ndarray, style: str | None = None, *, batch_size: int = 1024
    ) -> np.ndarray:
        """Pen paths of each image: (N, 40, 40) -> (N, 301, 2) pixel coordinates (x right, y down).

        The DMP's accurate (RK4) roll-out at t_k = k tau / 300; (301, 2) for one (40, 40) image.
        ``style`` as in :meth:`predict_dmp`.
        """
        return dmpmod.rollout(self.predict_dmp(images, style, batch_size=batch_size), self.dmp_config)


def check_images(images: np.ndarray) -> np.ndarray:
    """Preprocessed network inputs as float32 (N, 40, 40) (one (40, 40) image gets N = 1).

    Raises
    ------
    ImageError
        Another shape, NaN or infinite pixels.
    """
    x = np.asarray(images, dtype=np.float32)
    if x.ndim == 2:
        x = x[None]
    if x.ndim != 3 or x.shape[1:] != (IMAGE_SIZE, IMAGE_SIZE):
        raise ImageError(f"expected preprocessed images of shape (N, 40, 40) or (40, 40), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ImageError("images contain NaN or infinite values")
    return x


def check_model_file(p: Path, name: str, shipped: bool = False) -> None:
    """Raise ModelError unless ``p`` is a regular file (``name`` says what it is; ``shipped``:
    the package's own file, whose absence means a broken install)."""
    if not p.exists():
        raise ModelError(
            f"{name} does not exist" + (" (the shipped model is missing: reinstall the package)" if shipped else "")
        )
    if not p.is_file():
        raise ModelError(f"{name} is not a regular file")
