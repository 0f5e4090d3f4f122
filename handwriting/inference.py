"""The trained networks without torch: their forward pass in NumPy, and their weights in a .npz.

Running the shipped CIMEDNet (0.72 M parameters) needs a few small matrix products; importing
torch to do them costs ~2 s, a hundred times the work. This module runs the same layers in
NumPy (float64, so its outputs are at least as exact as torch's float32 ones: they agree to
~1e-6 px after the roll-out, ``tests/handwriting/test_inference.py``) from a weights file that
NumPy reads alone:

* :func:`export_weights` reads a model file (``.pt``, torch needed) and writes its weights as a
  ``.npz`` (the state dict's tensors under their names, plus one JSON string ``__meta__``: the
  architecture, parameter scaler, DMP constants, styles, info and the SHA-256 of the ``.pt`` it
  came from). The shipped pair is ``handwriting/weights/default.pt`` and ``default.npz``;
  after shipping a new ``default.pt``, re-export with ``python -m handwriting.inference``
  (a test fails while the two disagree).
* ``python -m handwriting.inference`` also writes ``handwriting/weights/dmp_responses.npz``,
  the DMP roll-out's response matrices for the default configuration
  (:data:`handwriting.dmp.SHIPPED_RESPONSES`), so that the first roll-out in a process costs
  a file read, not ~0.1 s of RK4 integration.
* :func:`load_model` reads a ``.npz`` (or, with torch, a ``.pt``) into a :class:`NumpyModel`,
  which predicts like :class:`handwriting.models.HandwritingModel` (``predict_scaled``,
  ``predict_dmp``, ``predict_trajectories``, ``style_index``, ``styles``, ...).

The model-file constants and the style-code checks live here too, so that the prediction does
not import torch; :mod:`handwriting.models` re-exports them. The parameter scaler
(:class:`ParamScaler`, NumPy only) lives in :mod:`handwriting.scaling` (re-exported here).
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from handwriting import dmp as dmpmod
from handwriting.dmp import DMPConfig
from handwriting.errors import ImageError, ModelError
from handwriting.scaling import N_OUT, ParamScaler, drop_tau, insert_tau

__all__ = [
    "MODEL_FORMAT",
    "PAPER_STYLE",
    "HUMAN_STYLE",
    "IMAGE_SIZE",
    "N_OUT",
    "WEIGHTS_FORMAT",
    "ParamScaler",
    "drop_tau",
    "insert_tau",
    "default_model_path",
    "default_weights_path",
    "NumpyNetwork",
    "NumpyModel",
    "export_weights",
    "load_weights",
    "load_model",
    "file_sha256",
    "style_code",
    "model_styles",
    "check_images",
    "check_model_file",
]

MODEL_FORMAT = "handwrite-model"
PAPER_STYLE = "paper"
"""The pen conventions of the paper's generator (the five synthetic test sets)."""
HUMAN_STYLE = "human"
"""The conventions people write with (:mod:`handwriting.human_digits`, real handwriting)."""
IMAGE_SIZE = 40
WEIGHTS_FORMAT = "handwrite-weights"
WEIGHTS_FORMAT_VERSION = 1
_META_KEY = "__meta__"


def default_model_path() -> Path:
    """The shipped model file, ``handwriting/weights/default.pt``."""
    return Path(__file__).resolve().parent / "weights" / "default.pt"


def default_weights_path() -> Path:
    """The shipped model's weights for NumPy, ``handwriting/weights/default.npz``."""
    return default_model_path().with_suffix(".npz")


def file_sha256(path: Path | str) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# --------------------------------------------------------------------------------------------
# The layers in NumPy (float64, NHWC inside the convolutions)
# --------------------------------------------------------------------------------------------


def _erf(x: np.ndarray) -> np.ndarray:
    return np.vectorize(math.erf, otypes=[np.float64])(x)


_ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "tanh": np.tanh,
    "relu": lambda x: np.maximum(x, 0.0),
    "gelu": lambda x: 0.5 * x * (1.0 + _erf(x / math.sqrt(2.0))),
    "silu": lambda x: x / (1.0 + np.exp(-x)),
    "elu": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0.0))),
    "none": lambda x: x,
}


def _activation(name: str) -> Callable[[np.ndarray], np.ndarray]:
    try:
        return _ACTIVATIONS[name]
    except KeyError:
        raise ModelError(f"unknown activation {name!r} (choose from {', '.join(sorted(_ACTIVATIONS))})") from None


def _pooled_patch_index(size: int, channels: int, k: int, pooling: bool) -> np.ndarray:
    """Flat indices into an (H, W, C) image (H = W = ``size``) of the k x k patches of a 'valid'
    convolution: (R, C k k), columns in torch's (c, ky, kx) weight order.

    With ``pooling`` the rows are ordered (dy, dx, py, px) for the output pixel
    (2 py + dy, 2 px + dx): the four members of each 2 x 2 pooling window are four contiguous
    blocks, so the max-pooling is an element-wise maximum of four slices (odd sizes floor)."""
    n = size - k + 1
    if pooling:
        q = n // 2
        dy, dx, py, px = np.meshgrid(np.arange(2), np.arange(2), np.arange(q), np.arange(q), indexing="ij")
        oy, ox = (2 * py + dy).ravel(), (2 * px + dx).ravel()
    else:
        oy, ox = (a.ravel() for a in np.meshgrid(np.arange(n), np.arange(n), indexing="ij"))
    c, ky, kx = (a.ravel() for a in np.meshgrid(np.arange(channels), np.arange(k), np.arange(k), indexing="ij"))
    return ((oy[:, None] + ky[None]) * size + (ox[:, None] + kx[None])) * channels + c[None]


@dataclass
class _Conv:
    """A 'valid' 5 x 5 convolution (torch's Conv2d, stride 1), optionally 2 x 2 max-pooled, then
    an activation: (N, S, S, Cin) -> (N, S', S', Cout), channels last."""

    weight: np.ndarray  # (Cin k k, Cout)
    bias: np.ndarray  # (Cout,)
    index: np.ndarray  # (R, Cin k k) flat patch indices, see _pooled_patch_index
    out_size: int
    pooling: bool
    act: Callable[[np.ndarray], np.ndarray]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        n = len(x)
        patches = np.take(x.reshape(n, -1), self.index, axis=1)  # (N, R, Cin k k)
        y = patches.reshape(-1, patches.shape[-1]) @ self.weight
        y = y.reshape(n, -1, y.shape[-1])
        if self.pooling:
            r = y.shape[1] // 4
            y = np.maximum(np.maximum(y[:, :r], y[:, r : 2 * r]), np.maximum(y[:, 2 * r : 3 * r], y[:, 3 * r :]))
        y = self.act(y + self.bias)  # max(a + b, c + b) = max(a, c) + b: the bias may follow the pooling
        return y.reshape(n, self.out_size, self.out_size, -1)


@dataclass
class _Dense:
    """One fully connected layer, then (optionally) eval-mode batch norm and an activation."""

    weight: np.ndarray  # (in, out), transposed once at load
    bias: np.ndarray
    norm: tuple[np.ndarray, np.ndarray] | None = None  # (scale, shift) of an eval BatchNorm1d
    act: Callable[[np.ndarray], np.ndarray] | None = None

    def __call__(self, x: np.ndarray) -> np.ndarray:
        y = x @ self.weight + self.bias
        if self.norm is not None:
            y = y * self.norm[0] + self.norm[1]
        return y if self.act is None else self.act(y)


def _f64(state: Mapping[str, np.ndarray], key: str) -> np.ndarray:
    try:
        return np.asarray(state[key], dtype=np.float64)
    except KeyError:
        raise ModelError(f"the weights lack {key!r}") from None


def _mlp_layers(
    state: Mapping[str, np.ndarray],
    prefix: str,
    hidden: Sequence[int],
    activation: str,
    dropout: float,
    batchnorm: bool,
    dropout_layers: int | None,
) -> list[_Dense]:
    """The layers of :func:`handwriting.models._mlp` from their state-dict entries (same indices)."""
    act = _activation(activation)
    layers: list[_Dense] = []
    idx = 0
    for i in range(len(hidden) + 1):
        w = _f64(state, f"{prefix}.{idx}.weight").T.copy()
        b = _f64(state, f"{prefix}.{idx}.bias")
        idx += 1
        if i == len(hidden):
            layers.append(_Dense(w, b))
            break
        norm = None
        if batchnorm:
            g, beta = _f64(state, f"{prefix}.{idx}.weight"), _f64(state, f"{prefix}.{idx}.bias")
            mean, var = _f64(state, f"{prefix}.{idx}.running_mean"), _f64(state, f"{prefix}.{idx}.running_var")
            scale = g / np.sqrt(var + 1e-5)
            norm = (scale, beta - mean * scale)
            idx += 1
        idx += 1  # the activation
        if dropout > 0 and (dropout_layers is None or i < dropout_layers):
            idx += 1
        layers.append(_Dense(w, b, norm, act))
    return layers


class NumpyNetwork:
    """IMEDNet or CIMEDNet (:mod:`handwriting.models`) in eval mode, computed in NumPy float64.

    Parameters
    ----------
    arch : {"imednet", "cimednet"}
    arch_kwargs : dict
        The network constructor's keyword arguments, as stored in the model file.
    state : mapping of str to array
        The state dict (torch's names and shapes).

    Raises
    ------
    ModelError
        An unknown architecture or activation, a missing or mis-shaped weight.
    """

    CHUNK = 64

    def __init__(
        self, arch: str, arch_kwargs: Mapping[str, Any], state: Mapping[str, np.ndarray], dtype: type = np.float64
    ):
        kw = dict(arch_kwargs)
        self.dtype = np.dtype(dtype)
        self.convs: list[_Conv] = []  # none for IMEDNet
        self.arch = arch
        self.n_styles = int(kw.get("n_styles", 0))
        activation = str(kw.get("activation", "tanh"))
        dropout = float(kw.get("dropout", 0.0))
        batchnorm = bool(kw.get("batchnorm", False))
        if arch == "cimednet":
            hidden = tuple(int(h) for h in kw.get("hidden", (600, 200, 20, 35)))
            self._conv_setup(state, bool(kw.get("pooling", True)), kw.get("conv_activation"))
        elif arch == "imednet":
            hidden = tuple(int(h) for h in kw.get("hidden", (1500, 1300, 1000, 600, 200, 20, 35)))
            self.convs = []
        else:
            raise ModelError(f"unknown architecture {arch!r} (choose from imednet, cimednet)")
        n_wide = sum(1 for h in hidden if h > 35)
        try:
            self.layers = _mlp_layers(state, "mlp", hidden, activation, dropout, batchnorm, n_wide)
            for layer in self.layers:
                layer.weight, layer.bias = layer.weight.astype(self.dtype), layer.bias.astype(self.dtype)
        except ValueError as exc:
            raise ModelError(f"malformed weights: {exc}") from None
        if self.convs:
            self._features_to_hwc()
        self.n_parameters = int(
            sum(
                np.asarray(v).size
                for k, v in state.items()
                if not k.endswith(("running_mean", "running_var", "num_batches_tracked"))
            )
        )

    def _conv_setup(self, state: Mapping[str, np.ndarray], pooling: bool, conv_activation: Any) -> None:
        self.pooling = pooling
        act = _activation(str(conv_activation or ("relu" if pooling else "none")))
        size = IMAGE_SIZE
        for name in ("encoder.conv1", "encoder.conv2"):
            w = _f64(state, f"{name}.weight")  # (Cout, Cin, k, k)
            if w.ndim != 4 or w.shape[2] != w.shape[3]:
                raise ModelError(f"{name}.weight has shape {w.shape}, expected (Cout, Cin, k, k)")
            cout, cin, k = w.shape[0], w.shape[1], w.shape[2]
            out = (size - k + 1) // 2 if pooling else size - k + 1
            self.convs.append(
                _Conv(
                    w.reshape(cout, -1).T.astype(self.dtype),
                    _f64(state, f"{name}.bias").astype(self.dtype),
                    _pooled_patch_index(size, cin, k, pooling),
                    out,
                    pooling,
                    act,
                )
            )
            size = out

    def _features_to_hwc(self) -> None:
        """Permute the first dense layer's rows so it takes the features in (H, W, C) order.

        torch flattens the encoder's (C, H, W) output; the NumPy encoder keeps (H, W, C), so
        reordering the weights once saves a transpose per call."""
        c = self.convs[-1].weight.shape[1]
        s = self.convs[-1].out_size
        n_feat = c * s * s
        w = self.layers[0].weight
        if w.shape[0] != n_feat + self.n_styles:
            raise ModelError(f"the first dense layer takes {w.shape[0]} inputs, expected {n_feat + self.n_styles}")
        head = w[:n_feat].reshape(c, s, s, -1).transpose(1, 2, 0, 3).reshape(n_feat, -1)
        self.layers[0].weight = np.ascontiguousarray(np.concatenate([head, w[n_feat:]], axis=0))

    def features(self, x: np.ndarray) -> np.ndarray:
        """(N, 40, 40) images -> (N, F) features before the style code (flattened image or
        the convolutions' output in (H, W, C) order)."""
        x = np.asarray(x, dtype=self.dtype)
        if not self.convs:
            return x.reshape(len(x), -1)
        h = x[..., None]
        for conv in self.convs:
            h = conv(h)
        return h.reshape(len(h), -1)

    def __call__(self, x: np.ndarray, style: np.ndarray | None = None) -> np.ndarray:
        """(N, 40, 40) float images (and (N,) style indices with styles) -> (N, 54) float64.

        Computed ``CHUNK`` images at a time (the convolutions' patch matrices of 64 images take
        ~25 MB)."""
        if len(x) > self.CHUNK:
            parts = [
                self(x[i : i + self.CHUNK], None if style is None else np.asarray(style)[i : i + self.CHUNK])
                for i in range(0, len(x), self.CHUNK)
            ]
            return np.concatenate(parts)
        h = self.features(x)
        if self.n_styles:
            if style is None:
                raise ModelError(f"this network takes a style code ({self.n_styles} styles); pass one per image")
            code = np.zeros((len(h), self.n_styles), dtype=self.dtype)
            code[np.arange(len(h)), np.asarray(style, dtype=np.int64)] = 1.0
            h = np.concatenate([h, code], axis=1)
        elif style is not None:
            raise ModelError("this network has no style input; pass no style")
        for layer in self.layers:
            h = layer(h)
        return h


# --------------------------------------------------------------------------------------------
# The model
# --------------------------------------------------------------------------------------------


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
class NumpyModel:
    """A trained network with everything needed to turn images into DMPs, without torch.

    The prediction methods are those of :class:`handwriting.models.HandwritingModel` (same
    shapes, units and errors). Build with :func:`load_model`.

    Attributes
    ----------
    net : NumpyNetwork
    arch : str
    arch_kwargs : dict
    scaler : ParamScaler
    dmp_config : DMPConfig
    info : dict
    styles : list of str
        The network's style codes in code order (empty without a style input).
    default_style : str, optional
    source : dict
        Where the weights came from: ``{"sha256": <hex of the .pt>, "path": <its name>}``.
    """

    net: NumpyNetwork
    arch: str
    arch_kwargs: dict
    scaler: ParamScaler
    dmp_config: DMPConfig = field(default_factory=DMPConfig)
    info: dict = field(default_factory=dict)
    styles: list[str] = field(default_factory=list)
    default_style: str | None = None
    source: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.styles, self.default_style = model_styles(self.styles, self.net.n_styles, self.default_style)

    def style_index(self, style: str | None = None) -> int | None:
        """The code index of ``style`` (None: the default style); None for a model without styles.

        Raises
        ------
        ModelError
            An unknown style, or a named style for a model without styles.
        """
        return style_code(self.styles, self.default_style, style)

    def predict_scaled(self, images: np.ndarray, style: str | None = None, *, batch_size: int = 1024) -> np.ndarray:
        """(N, 40, 40) -> (N, 54) network outputs (scaled parameters), float64."""
        k = self.style_index(style)
        x = check_images(images)
        outs = []
        for i in range(0, len(x), batch_size):
            xb = x[i : i + batch_size]
            outs.append(self.net(xb, None if k is None else np.full(len(xb), k)))
        return np.concatenate(outs) if outs else np.zeros((0, N_OUT))

    def predict_dmp(self, images: np.ndarray, style: str | None = None, *, batch_size: int = 1024) -> np.ndarray:
        """DMP parameters of each image: (N, 40, 40) -> (N, 55) float64 ((55,) for one (40, 40)
        image), in network-input pixels, tau in s. ``style``: one of :attr:`styles` (None: the
        default). Raises ImageError (shape, NaN) and ModelError (unknown style)."""
        single = np.ndim(images) == 2
        p = self.scaler.unscale(self.predict_scaled(images, style, batch_size=batch_size), self.dmp_config)
        return p[0] if single else p

    def predict_trajectories(
        self, images: np.ndarray, style: str | None = None, *, batch_size: int = 1024
    ) -> np.ndarray:
        """Pen paths: (N, 40, 40) -> (N, 301, 2) pixel coordinates (x right, y down), the DMP's
        RK4 roll-out at t_k = k tau / 300; (301, 2) for one (40, 40) image."""
        return dmpmod.rollout(self.predict_dmp(images, style, batch_size=batch_size), self.dmp_config)

    @property
    def n_parameters(self) -> int:
        return self.net.n_parameters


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


def _model_from_parts(meta: Mapping[str, Any], state: Mapping[str, np.ndarray], name: str) -> NumpyModel:
    try:
        arch = str(meta["arch"])
        kwargs = dict(meta["arch_kwargs"])
        net = NumpyNetwork(arch, kwargs, state)
        default = meta.get("default_style")
        return NumpyModel(
            net,
            arch,
            kwargs,
            ParamScaler.from_dict(meta["scaler"]),
            DMPConfig.from_dict(dict(meta["dmp_config"])),
            dict(meta.get("info", {})),
            [str(s) for s in meta.get("styles", [])],
            None if default is None else str(default),
            dict(meta.get("source", {})),
        )
    except ModelError as exc:
        raise ModelError(f"{name}: {exc}") from None
    except (KeyError, TypeError, ValueError) as exc:
        text = " ".join(str(exc).split())[:200]
        raise ModelError(f"{name} is malformed: {type(exc).__name__}: {text}") from None


# --------------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------------


def _pt_parts(pt: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """A ``.pt`` model file's description and state dict as NumPy arrays (imports torch)."""
    from handwriting.models import load_model as load_torch_model

    m = load_torch_model(pt)
    d = m.to_file_dict()
    state = {k: v.detach().cpu().numpy() for k, v in d.pop("state_dict").items()}
    meta = {k: d[k] for k in ("arch", "arch_kwargs", "scaler", "dmp_config", "info") if k in d}
    meta.update({"styles": d.get("styles", []), "default_style": d.get("default_style")})
    return meta, state


def export_weights(model_path: Path | str | None = None, out: Path | str | None = None) -> Path:
    """Write a model file's weights as a ``.npz`` NumPy reads without torch (imports torch).

    Parameters
    ----------
    model_path : path, optional
        The ``.pt`` model file (default the shipped ``default.pt``).
    out : path, optional
        The ``.npz`` to write (default: ``model_path`` with the suffix ``.npz``). Written
        atomically.

    Returns
    -------
    Path of the written file.
    """
    from common.files import atomic_write

    pt = default_model_path() if model_path is None else Path(model_path)
    dest = pt.with_suffix(".npz") if out is None else Path(out)
    meta, state = _pt_parts(pt)
    meta = dict(
        meta, format=WEIGHTS_FORMAT, version=WEIGHTS_FORMAT_VERSION, source={"sha256": file_sha256(pt), "path": pt.name}
    )
    if _META_KEY in state:
        raise ModelError(f"a weight is named {_META_KEY!r}")
    arrays = dict(state)
    arrays[_META_KEY] = np.array(json.dumps(meta, sort_keys=True))
    atomic_write(dest, lambda f: np.savez(f, **arrays))  # type: ignore[arg-type]
    return dest


def load_weights(path: Path | str) -> NumpyModel:
    """Read a ``.npz`` written by :func:`export_weights` (NumPy only).

    Raises
    ------
    ModelError
        Missing, unreadable, not a weights file, or inconsistent.
    """
    p = Path(path)
    name = f"weights file {str(p)!r}"
    check_model_file(p, name)
    try:
        with np.load(p, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(str(arrays.pop(_META_KEY)))
    except Exception as exc:  # noqa: BLE001 - any failure to read is a malformed file
        text = " ".join(str(exc).split())[:160]
        raise ModelError(f"{name} cannot be read as weights ({type(exc).__name__}: {text})") from None
    if not isinstance(meta, dict) or meta.get("format") != WEIGHTS_FORMAT:
        raise ModelError(f"{name} is not a handwrite weights file")
    if int(meta.get("version", -1)) > WEIGHTS_FORMAT_VERSION:
        raise ModelError(
            f"{name} has weights format version {meta.get('version')}, this package reads up to "
            f"{WEIGHTS_FORMAT_VERSION}"
        )
    return _model_from_parts(meta, arrays, name)


def check_model_file(p: Path, name: str, shipped: bool = False) -> None:
    """Raise ModelError unless ``p`` is a regular file (``name`` says what it is; ``shipped``:
    the package's own file, whose absence means a broken install)."""
    if not p.exists():
        raise ModelError(
            f"{name} does not exist" + (" (the shipped model is missing: reinstall the package)" if shipped else "")
        )
    if not p.is_file():
        raise ModelError(f"{name} is not a regular file")


def load_model(path: Path | str | None = None) -> NumpyModel:
    """The model for prediction, in NumPy: the shipped weights (``default.npz``) by default.

    A ``.npz`` path is read with NumPy alone; any other path is read as a model file
    (``.pt``, :func:`handwriting.models.load_model`, which imports torch) and converted.

    Raises
    ------
    ModelError
        The file is missing, unreadable, not a model or weights file, or inconsistent.
    """
    if path is None:
        p = default_weights_path()
        check_model_file(p, f"weights file {str(p)!r}", shipped=True)
        return load_weights(p)
    p = Path(path)
    if p.suffix.lower() == ".npz":
        return load_weights(p)
    meta, state = _pt_parts(p)
    meta["source"] = {"sha256": file_sha256(p), "path": p.name}
    return _model_from_parts(meta, state, f"model file {str(p)!r}")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m handwriting.inference [MODEL.pt [OUT.npz]]``: export weights for NumPy."""
    import argparse

    ap = argparse.ArgumentParser(
        prog="python -m handwriting.inference",
        description="Write a model file's weights as a .npz that the NumPy forward pass reads "
        "(default: the shipped default.pt -> default.npz).",
    )
    ap.add_argument("model", nargs="?", type=Path, default=None, help="model file (.pt; default the shipped one)")
    ap.add_argument("out", nargs="?", type=Path, default=None, help="output .npz (default: beside the model)")
    args = ap.parse_args(argv)
    try:
        out = export_weights(args.model, args.out)
    except ModelError as exc:
        print(f"handwrite: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out} ({out.stat().st_size / 2**20:.2f} MiB)")
    if args.model is None and args.out is None:  # the shipped set: also the DMP's response table
        print(f"wrote {dmpmod.write_shipped_responses()}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
