"""The networks' layers in NumPy: IMEDNet and CIMEDNet (:mod:`handwriting.models`) in eval mode,
float64, from their state dict (torch's names and shapes), without torch.

The convolutions run channels last (NHWC) as one matrix product over precomputed patch
indices, the 2 x 2 max-pooling as an element-wise maximum of four slices; the dense layers fold
an eval-mode batch norm into a scale and shift. :class:`handwriting.inference.NumpyModel` wraps
a :class:`NumpyNetwork` with the scaler, the DMP constants and the styles.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from handwriting.errors import ModelError

__all__ = ["IMAGE_SIZE", "NumpyNetwork"]

IMAGE_SIZE = 40
"""Side of the networks' (square) input image, px."""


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
