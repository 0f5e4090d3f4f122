"""Training of the image-to-DMP networks (``handwrite train``).

One function does the work, :func:`train`, driven by a :class:`TrainConfig`:

1. Data: dataset files (:func:`handwriting.datasets.load_dataset`) and/or sets generated on the
   spot (:class:`GenSpec`: s-MNIST digits of a given seed, count and :class:`DigitStyle`, or
   the ``human`` set of :mod:`handwriting.human_digits`), concatenated, then split 70/15/15
   (:func:`handwriting.datasets.split_indices`); the network trains on the 70 %, early stopping
   watches the 15 % validation part, the last 15 % is unused (test sets are generated fresh by
   :mod:`handwriting.evaluate`).
   Each source carries its pen convention, its *style*: the paper's variants are ``"paper"``,
   the ``human`` variant is ``"human"`` (:func:`source_style`). With more than one style in
   the pool (or ``styles`` given) the network gets a one-hot style code beside the image
   (:mod:`handwriting.models`), each sample the code of its source; validation reports each
   style's error and early stopping watches their unweighted mean.
2. CIMEDNet's convolutions are pre-trained as a digit classifier (:mod:`handwriting.mnist`) on
   MNIST IDX files (``mnist_dir``), or taken from a saved classifier, or, without either, on
   the labelled synthetic training digits (recorded in the model file).
3. Loss on each batch: ``"params"``, the authors' MSE on the min-max scaled parameters;
   ``"trajectory"``, the mean Euclidean distance in px between the differentiable roll-out of
   the predicted DMP (:func:`handwriting.dmp.rollout_torch`) and the true pen path; ``"both"``,
   their sum (trajectory term weighted by ``traj_weight``).
4. AdamW (or Adam), linear warm-up then cosine decay per step, optional on-the-fly image
   augmentation (:func:`augment_batch`), validation after every epoch (mean point distance of
   the roll-out, px), best-validation weights kept, early stop after ``patience`` epochs
   without improvement.
5. Optionally (``ink_mnist``), real images without pen paths: MNIST training images (the
   evaluation indices left out) passed through :func:`handwriting.images.preprocess`, each step
   a batch of them beside the synthetic batch, in the ``human`` style, with the *ink loss*:
   the symmetric chamfer distance between the predicted path (resampled by arc length) and
   the points of the image's medial axis (:func:`handwriting.images.medial_axis_points`). It
   teaches the shapes of real digits; where a stroke starts and which way it runs still come
   from the synthetic paths. Validation adds the same distance on held-out MNIST *test*
   images as one more term of the early-stopping mean.
6. A checkpoint after every epoch (``run_dir/checkpoint.pt``: weights, optimiser, schedule,
   RNG state, history, config), so ``resume=True`` continues a run exactly where it stopped.

Determinism: the epoch's shuffling and augmentation draw from generators seeded by
``(seed, epoch)``; dropout from torch's global generator, saved in the checkpoint.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import torch
from torch import nn

from handwriting import argtypes
from handwriting import dmp as dmpmod
from handwriting.datasets import HUMAN_VARIANT
from handwriting.errors import DatasetError, ModelError
from handwriting.models import (
    HUMAN_STYLE,
    PAPER_STYLE,
    CIMEDNet,
    HandwritingModel,
    ParamScaler,
    atomic_torch_save,
    build_network,
    count_parameters,
    save_model,
)

__all__ = [
    "GenSpec",
    "STYLES",
    "source_style",
    "TrainConfig",
    "TrainResult",
    "AUGMENTATIONS",
    "augment_batch",
    "load_training_data",
    "InkData",
    "ink_targets",
    "load_ink_data",
    "ink_distance",
    "model_ink_distances",
    "train",
    "model_from_checkpoint",
    "cli_train",
]

AUGMENTATIONS = ("saltpepper", "awgn", "blur", "contrast", "stroke", "clutter")
LOSSES = ("params", "trajectory", "both", "path")
PATH_TIME_WEIGHT = 0.25
"""Weight of the equal-time point distance inside the ``"path"`` loss (keeps the timing regular)."""
CHECKPOINT_NAME = "checkpoint.pt"
CLASSIFIER_NAME = "classifier.pt"
STYLES = (PAPER_STYLE, HUMAN_STYLE)
"""The style codes a training source can carry, in the order a model lists them."""


def source_style(variant: str) -> str:
    """The pen convention of a dataset variant: ``"human"`` for ``human``, else ``"paper"``."""
    return HUMAN_STYLE if variant == HUMAN_VARIANT else PAPER_STYLE


# --------------------------------------------------------------------------------------------
# Settings
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GenSpec:
    """A training set generated on the spot: ``per_digit`` x 10 digits of one variant.

    Attributes
    ----------
    per_digit : int
    seed : int
        Generation seed (keep it apart from the evaluation seed,
        :data:`handwriting.evaluate.DEFAULT_EVAL_SEED`).
    style : dict
        Generator options: :class:`handwriting.digits.DigitStyle` fields for the paper's
        variants (empty: the authors' style), :class:`handwriting.human_digits.HumanStyle`
        fields for ``human`` (empty: its defaults).
    variant : str
        ``"s-mnist"`` (default), another of the paper's sets, or ``"human"``
        (:func:`handwriting.datasets.make_dataset`); its style code is :func:`source_style`.
    augment : float
        ``human`` only: the share of samples given one of the paper's noise models at
        generation (``make_dataset(..., augment=...)``).
    workers : int
        ``human`` only: generation processes (the arrays do not depend on it; not part of the
        spec's identity).
    """

    per_digit: int = 2000
    seed: int = 0
    style: dict = field(default_factory=dict)
    variant: str = "s-mnist"
    augment: float = 0.0
    workers: int = field(default=1, compare=False)

    @classmethod
    def parse(cls, text: str) -> "GenSpec":
        """From ``"per_digit=2000,seed=0,width=1.5,width_jitter=0.5,sigma=0.5"`` or
        ``"variant=human,per_digit=2000,seed=7,augment=0.3,workers=2"`` (HumanStyle ranges as
        ``low:high``, e.g. ``width_px=2:5``)."""
        from handwriting.datasets import ALL_VARIANTS

        kv: dict[str, Any] = {}
        for part in [p.strip() for p in text.split(",") if p.strip()]:
            if "=" not in part:
                raise DatasetError(f"bad generation spec {text!r}: expected key=value items")
            k, v = (s.strip() for s in part.split("=", 1))
            kv[k.replace("-", "_")] = v
        variant = kv.pop("variant", "s-mnist")
        if variant not in ALL_VARIANTS:
            raise DatasetError(f"bad generation spec {text!r}: unknown variant {variant!r} (choose from {', '.join(ALL_VARIANTS)})")
        try:
            per_digit = int(kv.pop("per_digit", 2000))
            seed = int(kv.pop("seed", 0))
            augment = float(kv.pop("augment", 0.0))
            workers = int(kv.pop("workers", 1))
        except ValueError:
            raise DatasetError(f"bad generation spec {text!r}: per_digit, seed and workers must be integers, augment a number") from None
        human = variant == HUMAN_VARIANT
        if not human and (augment != 0.0 or workers != 1):
            raise DatasetError(f"bad generation spec {text!r}: augment and workers apply to variant=human only")
        if not (0.0 <= augment <= 1.0) or workers < 1:
            raise DatasetError(f"bad generation spec {text!r}: augment must be in [0, 1] and workers >= 1")
        style = _parse_style_options(text, kv, human)
        if per_digit < 1 or seed < 0:
            raise DatasetError(f"bad generation spec {text!r}: per_digit >= 1 and seed >= 0 needed")
        spec = cls(per_digit, seed, style, variant, augment, workers)
        try:
            spec.generator_style()  # validates
        except (TypeError, ValueError, DatasetError) as exc:
            raise DatasetError(f"bad generation spec {text!r}: {exc}") from None
        return spec

    def generator_style(self) -> Any:
        """The ``style`` argument of :func:`handwriting.datasets.make_dataset` (None: defaults)."""
        if self.variant == HUMAN_VARIANT:
            from handwriting.human_digits import HumanStyle

            kw = {k: tuple(v) if isinstance(v, (list, tuple)) else v for k, v in self.style.items()}
            return HumanStyle(**kw) if kw else None
        from handwriting.digits import DigitStyle

        return DigitStyle(**self.style)

    @property
    def code(self) -> str:
        """The style code of this source (:func:`source_style`)."""
        return source_style(self.variant)

    def to_dict(self) -> dict:
        return {"variant": self.variant, "per_digit": self.per_digit, "seed": self.seed, "style": _plain_style(self.style),
                "augment": self.augment}

    @classmethod
    def from_dict(cls, d: dict) -> "GenSpec":
        style = {k: tuple(v) if isinstance(v, list) else v for k, v in dict(d.get("style", {})).items()}
        return cls(int(d["per_digit"]), int(d["seed"]), style, str(d.get("variant", "s-mnist")), float(d.get("augment", 0.0)))


def _plain_style(style: dict) -> dict:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in style.items()}


def _parse_style_options(text: str, kv: dict[str, str], human: bool) -> dict[str, Any]:
    """Typed generator options from ``key=value`` texts (DigitStyle or HumanStyle fields)."""
    if human:
        from handwriting.human_digits import HumanStyle as cls_
    else:
        from handwriting.digits import DigitStyle as cls_
    fields = {f.name: str(f.type) for f in dataclasses.fields(cls_) if f.name != "preprocess"}
    style: dict[str, Any] = {}
    for k, v in kv.items():
        if k not in fields:
            extra = "augment, workers, " if human else ""
            raise DatasetError(
                f"bad generation spec {text!r}: unknown key {k!r} (choose from variant, per_digit, seed, {extra}{', '.join(fields)})"
            )
        kind = fields[k]
        try:
            if kind.startswith("tuple"):
                lo, hi = (float(t) for t in v.split(":"))
                style[k] = (lo, hi)
            elif "bool" in kind:
                if v.lower() not in ("1", "0", "true", "false", "yes", "no", "on", "off"):
                    raise DatasetError(f"bad generation spec {text!r}: {k} must be true or false")
                style[k] = v.lower() in ("1", "true", "yes", "on")
            elif "float" in kind or "int" in kind:
                style[k] = float(v) if "float" in kind else int(v)
            else:  # strings and other options are passed through as text
                style[k] = v
        except ValueError:
            what = "low:high" if kind.startswith("tuple") else "a number"
            raise DatasetError(f"bad generation spec {text!r}: {k} must be {what}") from None
    return style


@dataclass
class TrainConfig:
    """Everything that defines a training run (stored in checkpoints and model files).

    Attributes
    ----------
    arch : {"imednet", "cimednet"}
    pooling : bool
        CIMEDNet with max-pooling (0.7 M parameters) or the authors' unpooled encoder (12.4 M).
    hidden : list of int, optional
        Hidden sizes (default: the paper's).
    activation : str
        Fully connected hidden activation (the paper: tanh).
    dropout : float
    batchnorm : bool
    freeze_conv : bool
        Keep the pre-trained convolutions fixed (the paper's "frozen" regime).
    conv_lr_scale : float
        Learning rate of the convolutions relative to ``lr`` (end-to-end training only; 1 =
        the same rate everywhere, below 1 keeps the pre-trained filters closer to where they
        started).
    pretrain : {"auto", "none"}
        ``"auto"``: pre-train CIMEDNet's convolutions (MNIST if ``mnist_dir``, a saved
        classifier if ``pretrained_conv``, else the labelled synthetic training digits).
    mnist_dir, pretrained_conv : str, optional
    pretrain_epochs : int
    data : list of str
        Dataset files (``handwrite dataset``).
    gen : list of GenSpec
        Sets generated on the spot (default, when ``data`` is empty: 2000 per digit, seed 0).
    split_seed : int
        Seed of the 70/15/15 split.
    epochs, patience, batch_size : int
    lr, weight_decay, warmup_epochs, min_lr_ratio : float
    optimizer : {"adamw", "adam"}
    schedule : {"cosine", "constant"}
    loss : {"params", "trajectory", "both", "path"}
        ``"path"``: the roll-out and the true path compared after resampling both by arc length
        (their shape, whatever the timing), plus :data:`PATH_TIME_WEIGHT` times the equal-time
        distance; validation then measures by arc length too.
    traj_weight : float
    augment : list of str
        On-the-fly augmentations (:data:`AUGMENTATIONS`).
    aug_prob : float
        Probability of each augmentation per sample.
    seed : int
        Weights initialisation, shuffling, augmentation, dropout.
    threads : int
        torch intra-op threads.
    styles : list of str, optional
        The network's style codes, in order (a subset of :data:`STYLES` covering every
        source's style). None: automatic, the sources' styles in the order of :data:`STYLES`
        when there are two or more, no style input when all sources share one. ``[]``: no
        style input whatever the sources (styles pooled blindly).
    default_style : str, optional
        The model's default style (None: ``"human"`` when it is one of the styles, else the
        first).
    augment_styles : list of str, optional
        Styles whose samples get the on-the-fly ``augment`` (None: all). The ``human`` set
        brings its own generation-time noise (``GenSpec.augment``).
    init_model : str, optional
        Start from the weights and parameter scaling of this model file (fine-tuning) instead
        of a fresh network; its architecture and styles must match the run's. No convolution
        pre-training then. Give it data it was not trained on, or its training samples may land
        in this run's validation split.
    ink_mnist : str, optional
        MNIST IDX folder: train also on real images without pen paths, with the ink loss (module
        docstring, step 5). ``ink_count`` training images (drawn with ``seed`` from the MNIST
        training images left after excluding the evaluation indices), ``ink_val_count`` held-out
        MNIST test images for validation, ``ink_batch`` of them per step, the loss weighted by
        ``ink_weight`` (px, like the path loss).
    """

    arch: str = "cimednet"
    pooling: bool = True
    hidden: list[int] | None = None
    activation: str = "tanh"
    dropout: float = 0.0
    batchnorm: bool = False
    freeze_conv: bool = False
    conv_lr_scale: float = 1.0
    pretrain: str = "auto"
    mnist_dir: str | None = None
    pretrained_conv: str | None = None
    pretrain_epochs: int = 10
    data: list[str] = field(default_factory=list)
    gen: list[GenSpec] = field(default_factory=list)
    split_seed: int = 0
    epochs: int = 300
    patience: int = 60
    batch_size: int = 128
    lr: float = 1e-3
    weight_decay: float = 1e-4
    warmup_epochs: float = 3.0
    min_lr_ratio: float = 0.01
    optimizer: str = "adamw"
    schedule: str = "cosine"
    loss: str = "trajectory"
    traj_weight: float = 1.0
    augment: list[str] = field(default_factory=list)
    aug_prob: float = 0.5
    seed: int = 0
    threads: int = 2
    styles: list[str] | None = None
    default_style: str | None = None
    augment_styles: list[str] | None = None
    init_model: str | None = None
    ink_mnist: str | None = None
    ink_count: int = 20000
    ink_val_count: int = 1000
    ink_batch: int = 64
    ink_weight: float = 1.0

    def __post_init__(self) -> None:
        if self.arch not in ("imednet", "cimednet"):
            raise ModelError(f"unknown architecture {self.arch!r} (choose from imednet, cimednet)")
        if self.loss not in LOSSES:
            raise ModelError(f"unknown loss {self.loss!r} (choose from {', '.join(LOSSES)})")
        if self.optimizer not in ("adamw", "adam"):
            raise ModelError(f"unknown optimizer {self.optimizer!r} (choose from adamw, adam)")
        if self.schedule not in ("cosine", "constant"):
            raise ModelError(f"unknown schedule {self.schedule!r} (choose from cosine, constant)")
        if self.pretrain not in ("auto", "none"):
            raise ModelError(f"unknown pretrain mode {self.pretrain!r} (choose from auto, none)")
        bad = [a for a in self.augment if a not in AUGMENTATIONS]
        if bad:
            raise ModelError(f"unknown augmentation {', '.join(bad)} (choose from {', '.join(AUGMENTATIONS)})")
        self.gen = [g if isinstance(g, GenSpec) else GenSpec.from_dict(g) for g in self.gen]
        for name, vals in (("styles", self.styles), ("augment_styles", self.augment_styles)):
            bad = [v for v in (vals or []) if v not in STYLES]
            if bad:
                raise ModelError(f"unknown style {', '.join(map(repr, bad))} in {name} (choose from {', '.join(STYLES)})")
            if vals is not None and len(set(vals)) != len(vals):
                raise ModelError(f"{name} repeats a style: {vals}")
        if self.default_style is not None and self.default_style not in STYLES:
            raise ModelError(f"unknown default style {self.default_style!r} (choose from {', '.join(STYLES)})")
        if self.epochs < 1 or self.batch_size < 1 or self.patience < 1:
            raise ModelError("epochs, batch size and patience must be positive")
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise ModelError(f"learning rate must be positive, got {self.lr}")
        if not (self.conv_lr_scale > 0 and math.isfinite(self.conv_lr_scale)):
            raise ModelError(f"conv_lr_scale must be positive, got {self.conv_lr_scale}")
        if self.ink_count < 1 or self.ink_val_count < 1 or self.ink_batch < 1:
            raise ModelError("ink_count, ink_val_count and ink_batch must be positive")
        if not (self.ink_weight > 0 and math.isfinite(self.ink_weight)):
            raise ModelError(f"ink_weight must be positive, got {self.ink_weight}")

    def arch_kwargs(self, n_styles: int = 0) -> dict:
        """Keyword arguments of :func:`handwriting.models.build_network` (``n_styles``: the
        number of style codes, 0 for none)."""
        kw: dict[str, Any] = {"activation": self.activation, "dropout": float(self.dropout), "batchnorm": bool(self.batchnorm)}
        if self.hidden is not None:
            kw["hidden"] = [int(h) for h in self.hidden]
        if self.arch == "cimednet":
            kw["pooling"] = bool(self.pooling)
        if n_styles:
            kw["n_styles"] = int(n_styles)
        return kw

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["gen"] = [g.to_dict() for g in self.gen]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "TrainConfig":
        names = {f.name for f in dataclasses.fields(cls)}
        kw = {k: v for k, v in d.items() if k in names}
        kw["gen"] = [GenSpec.from_dict(g) for g in kw.get("gen", [])]
        return cls(**kw)

    def resolve_styles(self, source_styles: Sequence[str]) -> tuple[list[str], str | None]:
        """The network's style codes and the default style for sources of ``source_styles``.

        Raises
        ------
        ModelError
            ``styles`` leaves out a source's style, or ``default_style`` is not a code.
        """
        present = [s for s in STYLES if s in set(source_styles)]
        if self.styles is None:
            styles = present if len(present) > 1 else []
        else:
            styles = list(self.styles)
            missing = [s for s in present if s not in styles] if styles else []
            if missing:
                raise ModelError(f"styles {styles} leave out the style of some training data ({', '.join(missing)})")
        if not styles:
            if self.default_style is not None:
                raise ModelError("default_style needs style codes (styles)")
            return [], None
        default = self.default_style or (HUMAN_STYLE if HUMAN_STYLE in styles else styles[0])
        if default not in styles:
            raise ModelError(f"default style {default!r} is not one of the styles ({', '.join(styles)})")
        return styles, default


@dataclass
class TrainResult:
    """What :func:`train` returns.

    Attributes
    ----------
    model : HandwritingModel
        The best-validation weights.
    history : list of dict
        Per epoch: ``epoch``, ``train_loss``, ``val_px`` (the early-stopping criterion: the mean
        point distance, px, averaged per style and then over the styles without weights),
        ``val_px_by_style`` (``{style: px}``), ``lr``, ``seconds``.
    best_epoch : int
    best_val_px : float
    seconds : float
        Training time of this call (excluding data generation and pre-training).
    stopped_early : bool
    """

    model: HandwritingModel
    history: list[dict]
    best_epoch: int
    best_val_px: float
    seconds: float
    stopped_early: bool


# --------------------------------------------------------------------------------------------
# Data
# --------------------------------------------------------------------------------------------


@dataclass
class TrainingData:
    """Arrays of the whole pool and the split (images (N, 40, 40) float32, trajectories
    (N, 301, 2) float32, labels (N,), dmp (N, 55), sample_styles (N,) str: each sample's
    source style)."""

    images: np.ndarray
    trajectories: np.ndarray
    labels: np.ndarray
    dmp: np.ndarray
    train_idx: np.ndarray
    val_idx: np.ndarray
    description: list[dict]
    fingerprint: str
    sample_styles: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype="<U8"))

    def style_indices(self, styles: Sequence[str]) -> np.ndarray:
        """(N,) int64 code index of each sample in ``styles``."""
        lookup = {s: i for i, s in enumerate(styles)}
        return np.array([lookup[s] for s in self.sample_styles.tolist()], dtype=np.int64)


def _fingerprint(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def load_training_data(cfg: TrainConfig, *, progress: bool = False) -> TrainingData:
    """Read the dataset files and generate the sets of ``cfg``, concatenate, split.

    Each sample keeps its source's style (:func:`source_style` of the file's or spec's variant).

    Raises
    ------
    DatasetError
        A file is missing or malformed, or there are too few samples to split.
    """
    from handwriting.datasets import load_dataset, make_dataset, split_indices

    parts = []
    desc: list[dict] = []
    styles: list[str] = []
    for path in cfg.data:
        ds = load_dataset(path)
        parts.append(ds)
        style = source_style(str(ds.variant))
        styles += [style] * len(ds)
        desc.append({"file": Path(path).name, "variant": ds.variant, "seed": int(ds.seed), "n": len(ds), "style_code": style})
    gens = cfg.gen if (cfg.gen or cfg.data) else [GenSpec()]
    for g in gens:
        extra: dict[str, Any] = {"augment": g.augment, "workers": g.workers} if g.variant == HUMAN_VARIANT else {}
        ds = make_dataset(g.variant, per_digit=g.per_digit, seed=g.seed, progress=progress, style=g.generator_style(), **extra)
        parts.append(ds)
        styles += [g.code] * len(ds)
        d = g.to_dict()
        variant = d.pop("variant")
        if g.variant != HUMAN_VARIANT:
            d.pop("augment")
        desc.append({"generated": variant, **d, "n": len(ds), "style_code": g.code})
    images = np.concatenate([p.images for p in parts]).astype(np.float32)
    trajs = np.concatenate([p.trajectories for p in parts]).astype(np.float32)
    labels = np.concatenate([p.labels for p in parts]).astype(np.int64)
    params = np.concatenate([p.dmp for p in parts]).astype(np.float64)
    sample_styles = np.array(styles)
    n = len(labels)
    if n < 10:
        raise DatasetError(f"training needs at least 10 samples, got {n}")
    tr, va, _te = split_indices(n, seed=cfg.split_seed)
    if len(va) == 0:
        raise DatasetError(f"{n} samples leave no validation samples")
    fp_parts = [labels, images[:: max(1, n // 64)]]
    if len(set(styles)) > 1:  # pools of one style keep the fingerprint they always had
        fp_parts.append(np.array([STYLES.index(s) for s in styles], dtype=np.int64))
    return TrainingData(images, trajs, labels, params, tr, va, desc, _fingerprint(*fp_parts), sample_styles)


@dataclass
class InkData:
    """Real images without pen paths for the ink loss.

    ``images`` (N, 40, 40) float32 network inputs, ``points`` (N, K, 2) float32 medial-axis
    points in network pixels padded to the longest, ``mask`` (N, K) bool (True: a real point);
    ``val_*`` the same for the validation images; ``description`` what they are.
    """

    images: np.ndarray
    points: np.ndarray
    mask: np.ndarray
    val_images: np.ndarray
    val_points: np.ndarray
    val_mask: np.ndarray
    description: dict
    fingerprint: str


def ink_targets(raw: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Preprocess images and find their medial axes.

    Parameters
    ----------
    raw : (N, H, W) uint8 or float images (any polarity, as :func:`handwriting.images.preprocess`
        reads them).

    Returns
    -------
    images (M, 40, 40) float32, points (M, K, 2) float32, mask (M, K) bool, and the number of
    images skipped (blank after preprocessing, or fewer than 2 medial-axis points).
    """
    from handwriting.errors import BlankImageError
    from handwriting.images import medial_axis_points, preprocess

    xs, pts = [], []
    for img in raw:
        try:
            x = preprocess(img)
        except BlankImageError:
            continue
        p = medial_axis_points(x)
        if len(p) >= 2:
            xs.append(np.asarray(x, dtype=np.float32))
            pts.append(p)
    if not xs:
        raise DatasetError("no image gave ink to train on")
    k = max(len(p) for p in pts)
    points = np.zeros((len(pts), k, 2), dtype=np.float32)
    mask = np.zeros((len(pts), k), dtype=bool)
    for i, p in enumerate(pts):
        points[i, : len(p)] = p
        mask[i, : len(p)] = True
    return np.stack(xs), points, mask, len(raw) - len(xs)


def load_ink_data(cfg: TrainConfig) -> InkData:
    """The real images of ``cfg.ink_mnist`` for the ink loss (training: MNIST train images less
    the evaluation indices; validation: MNIST test images), drawn with ``cfg.seed``.

    Raises
    ------
    DatasetError
        The folder is missing or its files are malformed.
    """
    from handwriting.mnist import load_mnist

    assert cfg.ink_mnist is not None
    tr_img, _tr_lab, tr_idx = load_mnist(cfg.ink_mnist, "train", exclude_eval=True)
    te_img, _te_lab, te_idx = load_mnist(cfg.ink_mnist, "test")
    rng = np.random.default_rng([cfg.seed, 0x1A4C])
    pick = np.sort(rng.choice(len(tr_img), min(cfg.ink_count, len(tr_img)), replace=False))
    vpick = np.sort(rng.choice(len(te_img), min(cfg.ink_val_count, len(te_img)), replace=False))
    x, p, m, skipped = ink_targets(tr_img[pick])
    vx, vp, vm, vskipped = ink_targets(te_img[vpick])
    desc = {"mnist_train_images": int(len(x)), "mnist_test_images_for_validation": int(len(vx)),
            "skipped": int(skipped + vskipped), "excluded": "the evaluation indices (handwriting.mnist.EXCLUDED_TRAIN_RANGES)",
            "style_code": HUMAN_STYLE, "loss": "symmetric chamfer to the medial axis of the preprocessed image",
            "weight": cfg.ink_weight, "batch": cfg.ink_batch}
    return InkData(x, p, m, vx, vp, vm, desc, _fingerprint(tr_idx[pick], te_idx[vpick], x[:: max(1, len(x) // 64)]))


# --------------------------------------------------------------------------------------------
# Augmentation (on the fly, torch)
# --------------------------------------------------------------------------------------------


def _motion_kernels(length: torch.Tensor, angle: torch.Tensor, size: int = 9) -> torch.Tensor:
    """(B, size, size) normalised line kernels of the given lengths (px) and angles (rad)."""
    r = size // 2
    ys, xs = torch.meshgrid(torch.arange(-r, r + 1.0), torch.arange(-r, r + 1.0), indexing="ij")
    c, s = torch.cos(angle)[:, None, None], -torch.sin(angle)[:, None, None]  # y down
    along = xs[None] * c + ys[None] * s
    across = -xs[None] * s + ys[None] * c
    half = (length / 2)[:, None, None]
    k = torch.clamp(1 - across.abs(), min=0) * torch.clamp(half + 0.5 - along.abs(), min=0, max=1)
    return k / k.sum(dim=(1, 2), keepdim=True)


def _gauss_kernels(sigma: torch.Tensor, size: int = 7) -> torch.Tensor:
    r = size // 2
    ys, xs = torch.meshgrid(torch.arange(-r, r + 1.0), torch.arange(-r, r + 1.0), indexing="ij")
    s2 = (2 * sigma.clamp(min=1e-3) ** 2)[:, None, None]
    k = torch.exp(-(xs[None] ** 2 + ys[None] ** 2) / s2)
    return k / k.sum(dim=(1, 2), keepdim=True)


def _per_sample_conv(x: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """Convolve each (40, 40) image with its own kernel, replicate border. x (B, 40, 40), k (B, s, s)."""
    b, s = x.shape[0], k.shape[-1]
    xp = nn.functional.pad(x[None], (s // 2,) * 4, mode="replicate")
    return nn.functional.conv2d(xp, k[:, None], groups=b)[0]


def augment_batch(x: torch.Tensor, kinds: Sequence[str], gen: torch.Generator, prob: float = 0.5) -> torch.Tensor:
    """Random image corruptions, each applied to a sample with probability ``prob``.

    Parameters
    ----------
    x : (B, 40, 40) float32 tensor, clean images in [0, 1] (not modified).
    kinds : subset of :data:`AUGMENTATIONS`, applied in this order:
        ``"stroke"``: thicker or thinner ink (3 x 3 grey dilation or erosion) and a Gaussian
        blur of sigma U(0, 1.2) px (MNIST-like strokes);
        ``"saltpepper"``: a fraction U(0, 0.15) of the foreground pixels (>= 0.5) set to 0 or 1
        (the paper's s-MNIST generation);
        ``"contrast"``: ink scaled to a maximum U(0.25, 1) over a background U(0, 0.2);
        ``"blur"``: motion blur of length U(2, 7) px at a random angle;
        ``"clutter"``: a few short random line segments (ink that belongs to no stroke);
        ``"awgn"``: Gaussian noise of sigma U(0, 0.45) (covers SNR 19 to 7 dB).
    gen : torch.Generator
    prob : float

    Returns
    -------
    (B, 40, 40) float32 tensor (not clipped, like the noisy test sets).
    """
    b = x.shape[0]
    out = x.clone()

    def pick() -> torch.Tensor:
        return torch.rand(b, generator=gen) < prob

    def u(lo: float, hi: float, n: int = b) -> torch.Tensor:
        return lo + (hi - lo) * torch.rand(n, generator=gen)

    if "stroke" in kinds:
        m = pick()
        if m.any():
            sub = out[m][:, None]
            mode = torch.rand(int(m.sum()), generator=gen)
            dil = nn.functional.max_pool2d(sub, 3, stride=1, padding=1)
            ero = -nn.functional.max_pool2d(-sub, 3, stride=1, padding=1)
            # A half-step dilation too (average of original and dilated): 0.5 px thicker.
            half = 0.5 * (sub + dil)
            sel = torch.where((mode < 0.4)[:, None, None, None], dil, torch.where((mode < 0.75)[:, None, None, None], half, torch.where((mode < 0.85)[:, None, None, None], ero, sub)))
            sel = sel[:, 0]
            blurred = _per_sample_conv(sel, _gauss_kernels(u(0.05, 1.2, len(sel))))
            out[m] = blurred
    if "saltpepper" in kinds:
        m = pick()
        frac = u(0.0, 0.15)
        fg = out >= 0.5
        hit = (torch.rand(out.shape, generator=gen) < frac[:, None, None]) & fg & m[:, None, None]
        val = (torch.rand(out.shape, generator=gen) < 0.5).float()
        out = torch.where(hit, val, out)
    if "contrast" in kinds:
        m = pick()
        hi = u(0.25, 1.0)
        lo = u(0.0, 0.2) * hi
        scaled = lo[:, None, None] + (hi - lo)[:, None, None] * out
        out = torch.where(m[:, None, None], scaled, out)
    if "blur" in kinds:
        m = pick()
        if m.any():
            n = int(m.sum())
            k = _motion_kernels(u(2.0, 7.0, n), u(0.0, math.pi, n))
            out[m] = _per_sample_conv(out[m], k)
    if "clutter" in kinds:
        m = pick() & (torch.rand(b, generator=gen) < 0.5)
        if m.any():
            idx = torch.nonzero(m)[:, 0]
            ys, xs = torch.meshgrid(torch.arange(40.0) + 0.5, torch.arange(40.0) + 0.5, indexing="ij")
            for i in idx.tolist():
                for _ in range(int(torch.randint(1, 3, (1,), generator=gen))):
                    p0 = torch.rand(2, generator=gen) * 40
                    ang = float(torch.rand(1, generator=gen)) * math.pi
                    ln = 2 + float(torch.rand(1, generator=gen)) * 6
                    d = torch.tensor([math.cos(ang), math.sin(ang)])
                    rel_x, rel_y = xs - p0[0], ys - p0[1]
                    t = (rel_x * d[0] + rel_y * d[1]).clamp(0, ln)
                    dist = torch.hypot(rel_x - t * d[0], rel_y - t * d[1])
                    ink = (dist <= 0.9).float() * float(out[i].max().clamp(min=0.3))
                    out[i] = torch.maximum(out[i], ink)
    if "awgn" in kinds:
        m = pick()
        sigma = u(0.0, 0.45) * m.float()
        out = out + sigma[:, None, None] * torch.randn(out.shape, generator=gen)
    return out


# --------------------------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------------------------


def _pretrain_conv(cfg: TrainConfig, data: TrainingData | None, run_dir: Path, log: Callable[[str], None]) -> dict:
    """Pre-trained classifier dict (:meth:`handwriting.mnist.PretrainResult.to_dict`)."""
    from handwriting import mnist

    if cfg.pretrained_conv:
        d = mnist.load_classifier_file(cfg.pretrained_conv)
        log(f"pre-trained convolutions from {cfg.pretrained_conv} ({d.get('source')}, accuracy {d.get('test_accuracy')})")
        return d
    pcfg = mnist.PretrainConfig(epochs=cfg.pretrain_epochs, seed=cfg.seed)
    if cfg.mnist_dir:
        imgs, labels, _ = mnist.load_mnist(cfg.mnist_dir, "train", exclude_eval=True)
        timgs, tlabels, _ = mnist.load_mnist(cfg.mnist_dir, "test")
        log(f"pre-training the convolutions as an MNIST classifier on {len(imgs)} images, {pcfg.epochs} epochs")
        res = mnist.pretrain_classifier(mnist.pad_to_40(imgs), labels, pcfg, test=(mnist.pad_to_40(timgs), tlabels), source="mnist")
    else:
        log("no MNIST folder given: pre-training the convolutions on the labelled synthetic training digits")
        assert data is not None
        tr, va = data.train_idx, data.val_idx
        res = mnist.pretrain_classifier(
            np.clip(data.images[tr], 0, 1), data.labels[tr], pcfg, test=(np.clip(data.images[va], 0, 1), data.labels[va]), source="synthetic"
        )
    log(f"classifier: {res.source}, {res.n_train} images, held-out accuracy {res.test_accuracy:.4f}, {res.seconds:.0f} s")
    d = res.to_dict()
    atomic_torch_save(d, run_dir / CLASSIFIER_NAME)
    return d


def _lr_lambda(cfg: TrainConfig, steps_per_epoch: int) -> Callable[[int], float]:
    total = cfg.epochs * steps_per_epoch
    warm = max(1, int(cfg.warmup_epochs * steps_per_epoch))

    def f(step: int) -> float:
        if step < warm:
            return (step + 1) / warm
        if cfg.schedule == "constant":
            return 1.0
        t = min(1.0, (step - warm) / max(1, total - warm))
        return cfg.min_lr_ratio + (1 - cfg.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * t))

    return f


def _traj_distance(pred_traj: torch.Tensor, true_traj: torch.Tensor) -> torch.Tensor:
    """(B,) mean Euclidean point distance, px (smoothed at 0 for a finite gradient)."""
    return torch.sqrt(((pred_traj - true_traj) ** 2).sum(-1) + 1e-6).mean(-1)


def resample_arclength_torch(traj: torch.Tensor, n: int = 301) -> torch.Tensor:
    """Differentiable resampling of paths to ``n`` points equally spaced along their arc length.

    Parameters
    ----------
    traj : (B, K, D) tensor, K >= 2
    n : int >= 2

    Returns
    -------
    (B, n, D) tensor from each path's first point to its last (the torch counterpart of
    :func:`handwriting.evaluate.resample_arclength`; gradients flow through the positions, the
    segment each sample falls in is chosen without gradient).
    """
    seg = torch.sqrt(((traj[:, 1:] - traj[:, :-1]) ** 2).sum(-1) + 1e-12)  # (B, K-1)
    cum = torch.cat([torch.zeros_like(seg[:, :1]), torch.cumsum(seg, dim=1)], dim=1)  # (B, K)
    s = torch.linspace(0.0, 1.0, n, dtype=traj.dtype, device=traj.device)[None, :] * cum[:, -1:]  # (B, n)
    idx = (torch.searchsorted(cum.detach().contiguous(), s.detach().contiguous(), right=True) - 1).clamp(0, traj.shape[1] - 2)
    c0 = torch.gather(cum, 1, idx)
    length = torch.gather(seg, 1, idx)
    w = ((s - c0) / length).clamp(0.0, 1.0)[..., None]
    gi = idx[..., None].expand(-1, -1, traj.shape[2])
    p0 = torch.gather(traj, 1, gi)
    p1 = torch.gather(traj, 1, gi + 1)
    return p0 + w * (p1 - p0)


def _path_distance(pred_traj: torch.Tensor, true_traj: torch.Tensor, true_path: torch.Tensor | None = None) -> torch.Tensor:
    """(B,) mean point distance, px, between the two paths resampled by arc length (the shape of
    the motion, whatever its timing: what the real-handwriting measure compares). ``true_path``:
    ``true_traj`` already resampled (training resamples its targets once, not every batch)."""
    n = true_traj.shape[1]
    if true_path is None:
        true_path = resample_arclength_torch(true_traj, n)
    return _traj_distance(resample_arclength_torch(pred_traj, n), true_path)


def ink_distance(pred_traj: torch.Tensor, points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Symmetric chamfer distance between predicted paths and the ink's medial axis.

    Parameters
    ----------
    pred_traj : (B, T, 2) tensor, px
        Roll-outs; resampled by arc length to T points first (so slow parts do not weigh more).
    points : (B, K, 2) tensor, px
        Medial-axis points (:func:`handwriting.images.medial_axis_points`), padded.
    mask : (B, K) bool tensor
        True for real points (at least one per row).

    Returns
    -------
    (B,) tensor, px: half the mean distance from the path's points to the nearest ink point
    plus half the mean distance from the ink points to the nearest path point. It does not see
    where the path starts or which way it runs.
    """
    path = resample_arclength_torch(pred_traj, pred_traj.shape[1])
    # Squared distances as |p|^2 + |q|^2 - 2 p.q (one batched matrix product, no (B, T, K, 2)
    # tensor), about each path's centre for precision; the square root only of the minima.
    c = path.detach().mean(dim=1, keepdim=True)
    p, q = path - c, points - c
    d2 = (p * p).sum(-1)[:, :, None] + (q * q).sum(-1)[:, None, :] - 2.0 * torch.bmm(p, q.transpose(1, 2))  # (B, T, K)
    d2 = d2.clamp(min=0.0) + (~mask)[:, None, :].to(d2.dtype) * 1e12
    to_ink = torch.sqrt(d2.min(dim=2).values + 1e-6).mean(dim=1)
    m = mask.to(d2.dtype)
    to_path = (torch.sqrt(d2.min(dim=1).values + 1e-6) * m).sum(dim=1) / m.sum(dim=1).clamp(min=1.0)
    return 0.5 * (to_ink + to_path)


def _loss(out: torch.Tensor, target_scaled: torch.Tensor, true_traj: torch.Tensor, scaler: ParamScaler, cfg: TrainConfig,
          true_path: torch.Tensor | None = None) -> torch.Tensor:
    terms = []
    if cfg.loss in ("params", "both"):
        terms.append(((out - target_scaled) ** 2).mean())
    if cfg.loss in ("trajectory", "both"):
        roll = _rollout(out, scaler)
        terms.append(cfg.traj_weight * _traj_distance(roll, true_traj).mean())
    if cfg.loss == "path":
        roll = _rollout(out, scaler)
        path = _path_distance(roll, true_traj, true_path)
        terms.append(cfg.traj_weight * (path + PATH_TIME_WEIGHT * _traj_distance(roll, true_traj)).mean())
    return sum(terms)  # type: ignore[return-value]


def _forward(net: nn.Module, x: torch.Tensor, codes: torch.Tensor | None) -> torch.Tensor:
    return net(x) if codes is None else net(x, codes)


def _rollout(out: torch.Tensor, scaler: ParamScaler) -> torch.Tensor:
    """(B, 301, 2) roll-outs of the network's scaled outputs ``out``, px."""
    return dmpmod.rollout_torch(scaler.unscale_torch(out))


@dataclass
class _InkBatch:
    """Real images of one training step for the ink loss: images (B, 40, 40), medial-axis points
    (B, K, 2) and their mask (B, K), and the style code index they are read in (None: no codes)."""

    images: torch.Tensor
    points: torch.Tensor
    mask: torch.Tensor
    code: int | None


def _batch_loss(net: nn.Module, scaler: ParamScaler, cfg: TrainConfig, x: torch.Tensor, codes: torch.Tensor | None,
                target_scaled: torch.Tensor, true_traj: torch.Tensor, true_path: torch.Tensor | None = None,
                ink: _InkBatch | None = None) -> torch.Tensor:
    """The training loss of one batch (:func:`_loss`), plus ``cfg.ink_weight`` times the mean
    :func:`ink_distance` of ``ink``'s images, all in one forward pass."""
    if ink is None:
        return _loss(_forward(net, x, codes), target_scaled, true_traj, scaler, cfg, true_path)
    if codes is not None:
        codes = torch.cat([codes, torch.full((len(ink.images),), int(ink.code), dtype=codes.dtype)])
    both = _forward(net, torch.cat([x, ink.images]), codes)
    out, out_ink = both[: len(x)], both[len(x) :]
    loss = _loss(out, target_scaled, true_traj, scaler, cfg, true_path)
    return loss + cfg.ink_weight * ink_distance(_rollout(out_ink, scaler), ink.points, ink.mask).mean()


@torch.no_grad()
def _batched(net: nn.Module, x: torch.Tensor, scaler: ParamScaler, codes: torch.Tensor | None, bs: int,
             distance: Callable[[torch.Tensor, slice], torch.Tensor]) -> np.ndarray:
    """(N,) ``distance(roll-outs, rows)`` of ``x``'s predictions, ``bs`` images at a time (eval mode)."""
    net.eval()
    out = []
    for i in range(0, len(x), bs):
        rows = slice(i, i + bs)
        roll = _rollout(_forward(net, x[rows], None if codes is None else codes[rows]), scaler)
        out.append(distance(roll, rows).double().numpy())
    return np.concatenate(out) if out else np.zeros(0)


def _validate(net: nn.Module, x: torch.Tensor, traj: torch.Tensor, scaler: ParamScaler, codes: torch.Tensor | None = None,
              bs: int = 1000, paths: torch.Tensor | None = None) -> np.ndarray:
    """(N,) mean point distance of each validation sample's roll-out, px; with ``paths`` (``traj``
    resampled by arc length) between the paths resampled by arc length: the ``"path"`` loss's
    criterion."""
    if paths is None:
        return _batched(net, x, scaler, codes, bs, lambda roll, r: _traj_distance(roll, traj[r]))
    return _batched(net, x, scaler, codes, bs, lambda roll, r: _path_distance(roll, traj[r], paths[r]))


def _validate_ink(net: nn.Module, x: torch.Tensor, points: torch.Tensor, mask: torch.Tensor, scaler: ParamScaler,
                  codes: torch.Tensor | None, bs: int = 500) -> np.ndarray:
    """(N,) :func:`ink_distance` of each validation image's prediction, px."""
    return _batched(net, x, scaler, codes, bs, lambda roll, r: ink_distance(roll, points[r], mask[r]))


def model_ink_distances(model: HandwritingModel, images: np.ndarray, points: np.ndarray, mask: np.ndarray,
                        style: str | None = HUMAN_STYLE) -> np.ndarray:
    """(N,) :func:`ink_distance` of a model's predictions for ``images`` (the output of
    :func:`ink_targets`), px; ``style`` is used when the model has style codes."""
    pred = model.predict_trajectories(images, style if model.styles else None).astype(np.float32)
    with torch.no_grad():
        return ink_distance(torch.from_numpy(pred), torch.from_numpy(points), torch.from_numpy(mask)).double().numpy()


def _val_by_style(dist: np.ndarray, styles: np.ndarray) -> tuple[float, dict[str, float]]:
    """The early-stopping criterion (the unweighted mean of the styles' mean distances) and each
    style's mean distance, px."""
    by = {s: float(dist[styles == s].mean()) for s in STYLES if np.any(styles == s)}
    return (float(np.mean(list(by.values()))) if by else math.inf), by


def _check_resume_compatible(saved: TrainConfig, cfg: TrainConfig) -> None:
    keys = ("arch", "pooling", "hidden", "activation", "dropout", "batchnorm", "freeze_conv", "conv_lr_scale", "data", "gen",
            "loss", "batch_size", "seed", "styles", "default_style", "augment_styles", "init_model",
            "ink_mnist", "ink_count", "ink_val_count", "ink_batch", "ink_weight")
    a, b = saved.to_dict(), cfg.to_dict()
    diff = [k for k in keys if a[k] != b[k]]
    if diff:
        raise ModelError(f"the checkpoint was made with other settings ({', '.join(diff)}); resume with the same options or start afresh")


def _load_init_model(cfg: TrainConfig, arch_kwargs: dict, styles: list[str]) -> HandwritingModel:
    """The model file ``cfg.init_model``, checked against the run's architecture and styles."""
    from handwriting.models import load_model

    path = Path(cfg.init_model)
    if not path.is_file():
        raise ModelError(f"model file to start from {str(path)!r} does not exist")
    init = load_model(path)
    want, have = dict(arch_kwargs), dict(init.arch_kwargs)
    if cfg.hidden is None:  # the default sizes: compare with what the network really has
        have.pop("hidden", None)
        want.pop("hidden", None)
    diff = sorted(k for k in set(want) | set(have) if want.get(k) != have.get(k))
    if init.arch != cfg.arch or diff:
        raise ModelError(f"cannot start from {str(path)!r}: it is a {init.arch} with other settings "
                         f"({', '.join(diff) or 'arch'}) than this run")
    if list(init.styles) != list(styles):
        raise ModelError(f"cannot start from {str(path)!r}: its styles ({', '.join(init.styles) or 'none'}) differ "
                         f"from this run's ({', '.join(styles) or 'none'})")
    return init


def train(
    cfg: TrainConfig,
    *,
    run_dir: Path | str,
    resume: bool = False,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
    log_every: int = 10,
) -> TrainResult:
    """Train a network as ``cfg`` says; checkpoints go to ``run_dir``.

    Parameters
    ----------
    cfg : TrainConfig
    run_dir : path
        Folder of ``checkpoint.pt`` (written after every epoch), ``classifier.pt`` and
        ``log.jsonl`` (one line of metrics per epoch).
    resume : bool
        Continue from ``run_dir/checkpoint.pt`` (its settings must match ``cfg``; ``epochs``
        and ``patience`` may differ).
    progress : bool
        A progress bar on stderr when it is a terminal.
    log : callable(str), optional
        Receives status lines (default: print to stderr).
    log_every : int
        Epochs between status lines.

    Raises
    ------
    DatasetError, ModelError
        Bad data, a missing or incompatible checkpoint.
    """
    from handwriting.progress import Progress

    say = log or (lambda s: print(s, file=sys.stderr, flush=True))
    run_dir = Path(run_dir)
    ckpt_path = run_dir / CHECKPOINT_NAME
    ckpt = None
    if resume:
        if not ckpt_path.is_file():
            raise ModelError(f"no checkpoint to resume from at {str(ckpt_path)!r}")
        try:
            ckpt = torch.load(ckpt_path, map_location="cpu", weights_only=True)
            saved_cfg = TrainConfig.from_dict(ckpt["config"])
        except Exception as exc:  # noqa: BLE001
            raise ModelError(f"checkpoint {str(ckpt_path)!r} cannot be read ({type(exc).__name__})") from None
        _check_resume_compatible(saved_cfg, cfg)
    run_dir.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(max(1, int(cfg.threads)))
    torch.manual_seed(cfg.seed)

    data = load_training_data(cfg, progress=progress)
    if ckpt is not None and ckpt.get("data_fingerprint") != data.fingerprint:
        raise ModelError("the training data differ from the checkpoint's (files changed?)")
    ink = load_ink_data(cfg) if cfg.ink_mnist else None
    if ckpt is not None and ink is not None and ckpt.get("ink_fingerprint") != ink.fingerprint:
        raise ModelError("the real images for the ink loss differ from the checkpoint's (MNIST files changed?)")
    if ink is not None:
        say(f"ink loss on {len(ink.images)} MNIST training images ({ink.description['skipped']} skipped), "
            f"validated on {len(ink.val_images)} MNIST test images")
    dcfg = dmpmod.DEFAULT
    tr, va = data.train_idx, data.val_idx
    styles, default_style = cfg.resolve_styles(data.sample_styles.tolist())
    arch_kwargs = cfg.arch_kwargs(len(styles))
    if ink is not None and styles and HUMAN_STYLE not in styles:
        raise ModelError(f"the ink loss reads real images in the {HUMAN_STYLE!r} style, which is not one of the styles "
                         f"({', '.join(styles)})")
    init = _load_init_model(cfg, arch_kwargs, styles) if cfg.init_model and ckpt is None else None
    if ckpt is not None:
        scaler = ParamScaler.from_dict(ckpt["scaler"])
    elif init is not None:
        scaler = init.scaler  # the output layer keeps the meaning it was trained with
    else:
        scaler = ParamScaler.fit(data.dmp[tr], dcfg)

    net = build_network(cfg.arch, **arch_kwargs)
    pre_info: dict | None = None
    if init is not None:
        net.load_state_dict(init.net.state_dict())
        for p in net.parameters():
            p.requires_grad_(True)
        pre_info = {"initialised_from": Path(cfg.init_model).name, "its_pretraining": init.info.get("pretraining"),
                    "its_data": (init.info.get("data") or {}).get("sources"),
                    "its_training": {k: (init.info.get("training") or {}).get(k) for k in ("epochs_run", "best_epoch", "seconds")}}
        say(f"initialised from {cfg.init_model} (fine-tuning; no convolution pre-training)")
    elif isinstance(net, CIMEDNet) and ckpt is None and cfg.pretrain == "auto":
        pre = _pretrain_conv(cfg, data, run_dir, say)
        net.load_conv_from(pre["state_dict"])
        pre_info = {k: v for k, v in pre.items() if k != "state_dict"}
    elif ckpt is not None:
        pre_info = ckpt.get("pretraining")
    if isinstance(net, CIMEDNet) and cfg.freeze_conv:
        for p in net.conv_parameters():
            p.requires_grad_(False)
    # One parameter group, or two when the convolutions learn at their own rate.
    conv_ids = {id(p) for p in net.conv_parameters()} if isinstance(net, CIMEDNet) and cfg.conv_lr_scale != 1.0 else set()
    groups = [{"params": [p for p in net.parameters() if p.requires_grad and id(p) not in conv_ids], "lr": cfg.lr}]
    conv_trainable = [p for p in net.parameters() if p.requires_grad and id(p) in conv_ids]
    if conv_trainable:
        groups.append({"params": conv_trainable, "lr": cfg.lr * cfg.conv_lr_scale})
    opt_cls = torch.optim.AdamW if cfg.optimizer == "adamw" else torch.optim.Adam
    opt = opt_cls(groups, lr=cfg.lr, weight_decay=cfg.weight_decay)
    x_tr = torch.from_numpy(data.images[tr])
    t_tr = torch.from_numpy(data.trajectories[tr])
    s_tr = torch.from_numpy(scaler.scale(data.dmp[tr], dcfg).astype(np.float32))
    x_va = torch.from_numpy(np.ascontiguousarray(data.images[va]))
    t_va = torch.from_numpy(np.ascontiguousarray(data.trajectories[va]))
    codes_all = torch.from_numpy(data.style_indices(styles)) if styles else None
    c_tr = None if codes_all is None else codes_all[torch.from_numpy(tr)]
    c_va = None if codes_all is None else codes_all[torch.from_numpy(va)]
    va_styles = data.sample_styles[va]
    # The "path" loss compares with the targets resampled by arc length: once, here.
    p_tr = resample_arclength_torch(t_tr) if cfg.loss == "path" else None
    p_va = resample_arclength_torch(t_va) if cfg.loss == "path" else None
    if ink is not None:
        ink_x, ink_p, ink_m = (torch.from_numpy(a) for a in (ink.images, ink.points, ink.mask))
        ink_vx, ink_vp, ink_vm = (torch.from_numpy(a) for a in (ink.val_images, ink.val_points, ink.val_mask))
        ink_code = styles.index(HUMAN_STYLE) if styles else None
        ink_vc = None if ink_code is None else torch.full((len(ink_vx),), ink_code, dtype=torch.int64)
    # Which training samples the on-the-fly augmentation may touch (None: all).
    aug_mask = None
    if cfg.augment and cfg.augment_styles is not None:
        aug_mask = torch.from_numpy(np.isin(data.sample_styles[tr], cfg.augment_styles))
    steps_per_epoch = math.ceil(len(tr) / cfg.batch_size)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, _lr_lambda(cfg, steps_per_epoch))

    history: list[dict] = []
    start_epoch = 0
    best_val, best_epoch, bad_epochs = math.inf, -1, 0
    best_state = {k: v.clone() for k, v in net.state_dict().items()}
    prior_seconds = 0.0
    if ckpt is not None:
        net.load_state_dict(ckpt["net"])
        opt.load_state_dict(ckpt["optimizer"])
        sched.load_state_dict(ckpt["scheduler"])
        history = list(ckpt["history"])
        start_epoch = int(ckpt["epoch"])
        best_val, best_epoch, bad_epochs = float(ckpt["best_val"]), int(ckpt["best_epoch"]), int(ckpt["bad_epochs"])
        best_state = ckpt["best_state"]
        prior_seconds = float(ckpt.get("seconds", 0.0))
        torch.set_rng_state(ckpt["torch_rng"])
        say(f"resuming {str(ckpt_path)!r} after epoch {start_epoch} (best val {best_val:.4f} px at epoch {best_epoch})")

    n_params = count_parameters(net)
    say(
        f"training {cfg.arch}{' pooled' if cfg.arch == 'cimednet' and cfg.pooling else ''}"
        f"{' (frozen convolutions)' if cfg.freeze_conv else ''}: {n_params} parameters "
        f"({count_parameters(net, trainable_only=True)} trainable), {len(tr)} train / {len(va)} val samples, "
        f"loss {cfg.loss}, augment {','.join(cfg.augment) or 'none'}"
        f"{' (' + ','.join(cfg.augment_styles) + ' samples only)' if cfg.augment and cfg.augment_styles is not None else ''}, "
        f"styles {','.join(styles) + ' (default ' + str(default_style) + ')' if styles else 'none'}"
    )
    t_start = time.perf_counter()
    stopped_early = False
    log_file = run_dir / "log.jsonl"
    with Progress(cfg.epochs, "train", enabled=None if progress else False) as bar:
        bar.update(start_epoch)
        for epoch in range(start_epoch, cfg.epochs):
            if bad_epochs >= cfg.patience:
                stopped_early = True
                break
            t_ep = time.perf_counter()
            net.train()
            gen = torch.Generator().manual_seed(cfg.seed * 100003 + epoch)
            perm = torch.randperm(len(tr), generator=gen)
            total, count = 0.0, 0
            for i in range(0, len(perm), cfg.batch_size):
                idx = perm[i : i + cfg.batch_size]
                if len(idx) < 2 and cfg.batchnorm:
                    continue
                xb = x_tr[idx]
                if cfg.augment:
                    aug = augment_batch(xb, cfg.augment, gen, cfg.aug_prob)
                    xb = aug if aug_mask is None else torch.where(aug_mask[idx][:, None, None], aug, xb)
                ink_batch = None
                if ink is not None:
                    j = torch.randint(len(ink_x), (cfg.ink_batch,), generator=gen)
                    ink_batch = _InkBatch(ink_x[j], ink_p[j], ink_m[j], ink_code)
                loss = _batch_loss(net, scaler, cfg, xb, None if c_tr is None else c_tr[idx], s_tr[idx], t_tr[idx],
                                   None if p_tr is None else p_tr[idx], ink_batch)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                sched.step()
                total += float(loss.detach()) * len(idx)
                count += len(idx)
            val, val_by = _val_by_style(_validate(net, x_va, t_va, scaler, c_va, paths=p_va), va_styles)
            val_ink = None
            if ink is not None:  # one more term of the early-stopping mean
                val_ink = float(_validate_ink(net, ink_vx, ink_vp, ink_vm, scaler, ink_vc).mean())
                val = float(np.mean([*val_by.values(), val_ink]))
            if not math.isfinite(val):
                raise ModelError(f"training diverged at epoch {epoch + 1} (validation distance {val}); lower the learning rate")
            if val < best_val:
                best_val, best_epoch, bad_epochs = val, epoch + 1, 0
                best_state = {k: v.detach().clone() for k, v in net.state_dict().items()}
            else:
                bad_epochs += 1
            rec = {
                "epoch": epoch + 1,
                "train_loss": total / max(count, 1),
                "val_px": val,
                "val_px_by_style": val_by,
                **({} if val_ink is None else {"val_ink_px": val_ink}),
                "lr": opt.param_groups[0]["lr"],
                "seconds": time.perf_counter() - t_ep,
            }
            history.append(rec)
            elapsed = prior_seconds + time.perf_counter() - t_start
            atomic_torch_save(
                {
                    "config": cfg.to_dict(),
                    "epoch": epoch + 1,
                    "net": net.state_dict(),
                    "optimizer": opt.state_dict(),
                    "scheduler": sched.state_dict(),
                    "history": history,
                    "best_val": best_val,
                    "best_epoch": best_epoch,
                    "bad_epochs": bad_epochs,
                    "best_state": best_state,
                    "scaler": scaler.to_dict(),
                    "styles": styles,
                    "default_style": default_style,
                    "torch_rng": torch.get_rng_state(),
                    "data_fingerprint": data.fingerprint,
                    "ink_fingerprint": None if ink is None else ink.fingerprint,
                    "pretraining": pre_info,
                    "seconds": elapsed,
                },
                ckpt_path,
            )
            with open(log_file, "a") as fh:
                fh.write(json.dumps(rec) + "\n")
            bar.set_postfix(f"loss {rec['train_loss']:.4f} val {val:.4f} px best {best_val:.4f}@{best_epoch}")
            bar.update(1)
            if log_every and ((epoch + 1) % log_every == 0 or epoch + 1 == cfg.epochs):
                terms = {**val_by, **({} if val_ink is None else {"ink": val_ink})}
                per = " (" + ", ".join(f"{k} {v:.4f}" for k, v in terms.items()) + ")" if len(terms) > 1 else ""
                say(
                    f"epoch {epoch + 1}/{cfg.epochs}: loss {rec['train_loss']:.5f}, val {val:.4f} px{per}, "
                    f"best {best_val:.4f} px @ {best_epoch}, lr {rec['lr']:.2e}, {rec['seconds']:.1f} s/epoch"
                )
        else:
            stopped_early = bad_epochs >= cfg.patience and len(history) < cfg.epochs
    seconds = prior_seconds + time.perf_counter() - t_start
    best_rec = next((h for h in history if h["epoch"] == best_epoch), {})
    best_by = best_rec.get("val_px_by_style", {})
    net.load_state_dict(best_state)
    for p in net.parameters():
        p.requires_grad_(False)
    epoch_times = [h["seconds"] for h in history]
    info = {
        "training": {
            "config": cfg.to_dict(),
            "epochs_run": len(history),
            "best_epoch": best_epoch,
            "stopped_early": bool(stopped_early),
            "seconds": round(seconds, 1),
            "median_epoch_seconds": round(float(np.median(epoch_times)), 3) if epoch_times else None,
            "torch_threads": torch.get_num_threads(),
        },
        "data": {
            "sources": data.description,
            "n_train": int(len(tr)),
            "n_val": int(len(va)),
            "split": "70/15/15, seed %d (test part unused)" % cfg.split_seed,
            "augment": list(cfg.augment),
            **({} if ink is None else {"ink": ink.description}),
        },
        "pretraining": pre_info,
        "metrics": {
            "val_mean_point_distance_px": round(best_val, 5),
            "val_distance": "paths resampled by arc length" if cfg.loss == "path" else "equal-time points",
            "val_mean_point_distance_px_by_style": {k: round(v, 5) for k, v in best_by.items()},
            "early_stopping": ("unweighted mean of the styles' validation mean point distances" if len(best_by) > 1
                               else "validation mean point distance")
            + (" and the ink distance on held-out MNIST test images" if ink is not None else ""),
            **({} if ink is None else {"val_ink_px": round(float(best_rec.get("val_ink_px", math.nan)), 5)}),
        },
        "n_parameters": count_parameters(net),
    }
    if styles:
        info["styles"] = {"codes": styles, "default": default_style,
                          "augment_styles": list(cfg.augment_styles) if cfg.augment_styles is not None else list(styles)}
    model = HandwritingModel(net, cfg.arch, arch_kwargs, scaler, dcfg, info, styles, default_style)
    return TrainResult(model, history, best_epoch, best_val, seconds, stopped_early)


def model_from_checkpoint(path: Path | str) -> HandwritingModel:
    """The best-validation weights of a (possibly still running) training checkpoint.

    Raises
    ------
    ModelError
        Missing or unreadable checkpoint.
    """
    p = Path(path)
    if not p.is_file():
        raise ModelError(f"checkpoint {str(p)!r} does not exist")
    try:
        ck = torch.load(p, map_location="cpu", weights_only=True)
        cfg = TrainConfig.from_dict(ck["config"])
        styles = [str(x) for x in ck.get("styles") or []]
        default_style = ck.get("default_style")
        kwargs = cfg.arch_kwargs(len(styles))
        net = build_network(cfg.arch, **kwargs)
        net.load_state_dict(ck["best_state"])
        scaler = ParamScaler.from_dict(ck["scaler"])
    except ModelError:
        raise
    except Exception as exc:  # noqa: BLE001
        raise ModelError(f"checkpoint {str(p)!r} cannot be read ({type(exc).__name__})") from None
    for q in net.parameters():
        q.requires_grad_(False)
    info = {"checkpoint": {"epoch": int(ck["epoch"]), "best_epoch": int(ck["best_epoch"]), "best_val": float(ck["best_val"])}}
    return HandwritingModel(net, cfg.arch, kwargs, scaler, dmpmod.DEFAULT, info, styles, default_style)


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------


def _augment_list(text: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    if text.strip().lower() == "none":
        return []
    bad = [n for n in names if n not in AUGMENTATIONS]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown augmentation {', '.join(bad) or text!r} (choose from {', '.join(AUGMENTATIONS)}, or none)")
    return names


def _hidden_list(text: str) -> list[int]:
    try:
        v = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated layer sizes, got {text!r}") from None
    if not v or any(h <= 0 for h in v):
        raise argparse.ArgumentTypeError(f"expected positive layer sizes, got {text!r}")
    return v


def _style_names(text: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    bad = [n for n in names if n not in STYLES]
    if bad or not names or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"bad style list {text!r} (comma-separated, each once, from {', '.join(STYLES)})")
    return names


def _style_list_or_auto(text: str) -> list[str] | None:
    low = text.strip().lower()
    if low == "auto":
        return None
    if low == "none":
        return []
    return _style_names(text)


def _style_list_or_all(text: str) -> list[str] | None:
    return None if text.strip().lower() == "all" else _style_names(text)


def _gen_spec(text: str) -> GenSpec:
    try:
        return GenSpec.parse(text)
    except DatasetError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def train_parser(parser_cls: type) -> argparse.ArgumentParser:
    p = parser_cls(
        prog="handwrite train",
        description="Train IMEDNet or CIMEDNet to map digit images to DMPs; writes one self-describing model file.",
    )
    p.add_argument("--out", type=Path, required=True, help="model file to write (.pt)")
    p.add_argument("--run-dir", type=Path, default=None, help="checkpoints and logs (default runs/<out stem>)")
    p.add_argument("--resume", action="store_true", help="continue from the run folder's checkpoint")
    p.add_argument("--arch", choices=("imednet", "cimednet"), default="cimednet")
    p.add_argument("--pooling", dest="pooling", action="store_true", default=True,
                   help="CIMEDNet with max-pooling after each convolution (default; ~0.7 M parameters)")
    p.add_argument("--no-pooling", dest="pooling", action="store_false",
                   help="the authors' unpooled CIMEDNet (12.4 M parameters, ~10x slower)")
    p.add_argument("--freeze-conv", action="store_true", help="keep the pre-trained convolutions fixed")
    p.add_argument("--conv-lr-scale", type=argtypes.positive_float, default=1.0,
                   help="learning rate of the convolutions relative to --lr (end to end; default 1)")
    p.add_argument("--hidden", type=_hidden_list, default=None, help="hidden layer sizes, e.g. 600,200,20,35")
    p.add_argument("--activation", choices=("tanh", "relu", "gelu", "silu", "elu"), default="tanh")
    p.add_argument("--dropout", type=argtypes.fraction, default=0.0)
    p.add_argument("--batchnorm", action="store_true")
    p.add_argument("--mnist", type=Path, default=None, help="MNIST IDX folder for pre-training the convolutions")
    p.add_argument("--pretrained-conv", type=Path, default=None, help="classifier file of an earlier run (runs/*/classifier.pt)")
    p.add_argument("--no-pretrain", action="store_true", help="random convolutions, no pre-training")
    p.add_argument("--init", type=Path, default=None, metavar="MODEL",
                   help="start from this model file's weights (fine-tuning; same architecture and styles)")
    p.add_argument("--pretrain-epochs", type=argtypes.positive_int, default=10)
    p.add_argument("--pretrain-only", action="store_true",
                   help="only pre-train the digit classifier (MNIST with --mnist, else synthetic) and write it to --out")
    p.add_argument("--data", type=Path, nargs="+", default=[], help="dataset files (handwrite dataset) to train on")
    p.add_argument("--gen", type=_gen_spec, action="append", default=[],
                   help="generate a training set: 'per_digit=2000,seed=0[,width=..,width_jitter=..,sigma=..,"
                   "salt_pepper=..,antialias=..]' (s-MNIST, paper style) or 'variant=human,per_digit=2000,seed=7"
                   "[,augment=0.3,workers=2]' (human style) (repeatable; default, without --data: per_digit=2000,seed=0)")
    p.add_argument("--split-seed", type=argtypes.seed, default=0, help="seed of the 70/15/15 split")
    p.add_argument("--epochs", type=argtypes.positive_int, default=300)
    p.add_argument("--patience", type=argtypes.positive_int, default=60, help="early stop after this many epochs without improvement")
    p.add_argument("--batch-size", type=argtypes.positive_int, default=128)
    p.add_argument("--lr", type=argtypes.positive_float, default=1e-3)
    p.add_argument("--weight-decay", type=argtypes.nonneg_float, default=1e-4)
    p.add_argument("--warmup-epochs", type=argtypes.nonneg_float, default=3.0)
    p.add_argument("--optimizer", choices=("adamw", "adam"), default="adamw")
    p.add_argument("--schedule", choices=("cosine", "constant"), default="cosine")
    p.add_argument("--loss", choices=LOSSES, default="trajectory",
                   help="params: MSE on scaled parameters (the authors); trajectory: mean px distance of the roll-out; "
                   "both; path: mean px distance of the roll-out and the true path both resampled by arc length "
                   f"(+ {PATH_TIME_WEIGHT} x trajectory; validation by arc length too)")
    p.add_argument("--traj-weight", type=argtypes.positive_float, default=1.0)
    p.add_argument("--augment", type=_augment_list, default=[],
                   help=f"on-the-fly augmentations, comma-separated: {', '.join(AUGMENTATIONS)}")
    p.add_argument("--aug-prob", type=argtypes.fraction, default=0.5, help="probability of each augmentation per sample")
    p.add_argument("--augment-styles", type=_style_list_or_all, default=None,
                   help=f"styles whose samples get --augment, comma-separated ({', '.join(STYLES)}; default all)")
    p.add_argument("--styles", type=_style_list_or_auto, default=None,
                   help="the network's style codes, comma-separated in order, 'none' for no style input, or 'auto' "
                   "(default: the sources' styles when they differ; files and sets of variant human are 'human', "
                   "the paper's variants 'paper')")
    p.add_argument("--default-style", choices=STYLES, default=None,
                   help="the model's default style (default: human when it is a code, else the first)")
    p.add_argument("--ink-mnist", type=Path, default=None, metavar="DIR",
                   help="MNIST IDX folder: also train on real images without pen paths, with the ink loss (chamfer "
                   "distance to the ink's medial axis; evaluation indices left out)")
    p.add_argument("--ink-count", type=argtypes.positive_int, default=20000, help="MNIST training images for the ink loss")
    p.add_argument("--ink-val-count", type=argtypes.positive_int, default=1000,
                   help="MNIST test images validating the ink loss")
    p.add_argument("--ink-batch", type=argtypes.positive_int, default=64, help="real images per step")
    p.add_argument("--ink-weight", type=argtypes.positive_float, default=1.0, help="weight of the ink loss")
    p.add_argument("--seed", type=argtypes.seed, default=0)
    p.add_argument("--threads", type=argtypes.positive_int, default=None, help="torch threads (default min(2, CPUs))")
    p.add_argument("--log-every", type=argtypes.positive_int, default=10, help="epochs between status lines")
    p.add_argument("--debug", action="store_true")
    return p


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    pretrain = "none" if args.no_pretrain else "auto"
    return TrainConfig(
        arch=args.arch,
        pooling=args.pooling,
        hidden=args.hidden,
        activation=args.activation,
        dropout=args.dropout,
        batchnorm=args.batchnorm,
        freeze_conv=args.freeze_conv,
        conv_lr_scale=args.conv_lr_scale,
        pretrain=pretrain,
        mnist_dir=str(args.mnist) if args.mnist else None,
        pretrained_conv=str(args.pretrained_conv) if args.pretrained_conv else None,
        pretrain_epochs=args.pretrain_epochs,
        data=[str(d) for d in args.data],
        gen=list(args.gen),
        split_seed=args.split_seed,
        epochs=args.epochs,
        patience=args.patience,
        batch_size=args.batch_size,
        lr=args.lr,
        weight_decay=args.weight_decay,
        warmup_epochs=args.warmup_epochs,
        optimizer=args.optimizer,
        schedule=args.schedule,
        loss=args.loss,
        traj_weight=args.traj_weight,
        augment=list(args.augment),
        aug_prob=args.aug_prob,
        seed=args.seed,
        threads=args.threads or max(1, min(2, os.cpu_count() or 1)),
        styles=args.styles,
        default_style=args.default_style,
        augment_styles=args.augment_styles,
        init_model=str(args.init) if args.init else None,
        ink_mnist=str(args.ink_mnist) if args.ink_mnist else None,
        ink_count=args.ink_count,
        ink_val_count=args.ink_val_count,
        ink_batch=args.ink_batch,
        ink_weight=args.ink_weight,
    )


def cli_train(argv: Sequence[str], parser_cls: type) -> int:
    """``handwrite train``: returns the exit status (errors raise typed exceptions)."""
    from handwriting.datasets import load_dataset
    from handwriting.errors import OutputError

    args = train_parser(parser_cls).parse_args(list(argv))
    out: Path = args.out
    if out.is_dir():
        raise OutputError(f"model path {str(out)!r} is a folder, expected a file")
    parent = out.parent
    if parent.exists() and not os.access(parent, os.W_OK):
        raise OutputError(f"cannot write {str(out)!r}: folder {str(parent)!r} is not writable")
    variants = [str(load_dataset(d).variant) for d in args.data]  # fail fast, before any pre-training
    for folder in (args.mnist, args.ink_mnist):
        if folder is not None and not folder.is_dir():
            raise DatasetError(f"MNIST folder {str(folder)!r} does not exist")
    if args.pretrained_conv is not None and not args.pretrained_conv.is_file():
        raise ModelError(f"pre-trained classifier file {str(args.pretrained_conv)!r} does not exist")
    if args.init is not None and not args.init.is_file():
        raise ModelError(f"model file to start from {str(args.init)!r} does not exist")
    cfg = config_from_args(args)
    gens = cfg.gen if (cfg.gen or cfg.data) else [GenSpec()]
    cfg.resolve_styles([source_style(v) for v in variants] + [g.code for g in gens])  # fail fast too
    run_dir = args.run_dir or Path("runs") / out.stem
    if args.pretrain_only:
        torch.set_num_threads(cfg.threads)
        data = None if cfg.mnist_dir else load_training_data(cfg, progress=True)
        d = _pretrain_conv(dataclasses.replace(cfg, pretrained_conv=None), data, run_dir, lambda s: print(s, file=sys.stderr, flush=True))
        atomic_torch_save(d, out)
        print(f"wrote {out} (digit classifier, {d['source']}, held-out accuracy {d['test_accuracy']:.4f})")
        return 0
    res = train(cfg, run_dir=run_dir, resume=args.resume, progress=True, log_every=args.log_every)
    save_model(res.model, out)
    by = res.model.info["metrics"].get("val_mean_point_distance_px_by_style", {})
    per = " (" + ", ".join(f"{k} {v:.4f}" for k, v in by.items()) + ")" if len(by) > 1 else ""
    styles = f"; styles {', '.join(res.model.styles)}, default {res.model.default_style}" if res.model.styles else ""
    print(
        f"wrote {out} ({res.model.arch}, {res.model.n_parameters} parameters): best validation "
        f"{res.best_val_px:.4f} px mean point distance{per} at epoch {res.best_epoch}, {len(res.history)} epochs, "
        f"{res.seconds:.0f} s{' (stopped early)' if res.stopped_early else ''}{styles}"
    )
    return 0
