"""Image-to-motion networks (IMEDNet, CIMEDNet) and model files (the parameter scaler,
:mod:`handwriting.scaling`, is re-exported here).

Networks map a batch of 40 x 40 images (white ink on black, float32 in [0, 1]) to the 54 scaled
DMP parameters the authors train on: the 50 weights, goal (x, y) and start (x, y); tau is fixed
(3 s, the DMP configuration's ``tau``) and re-inserted by :class:`HandwritingModel`.

* :class:`IMEDNet`: fully connected 1600-1500-1300-1000-600-200-20-35-54, tanh hidden layers,
  linear output, Xavier-uniform weights and zero biases (the authors' code).
* :class:`CIMEDNet`: two 5 x 5 convolutions (1 -> 10 -> 20 channels, the layers of an MNIST
  digit classifier, :mod:`handwriting.mnist`), then fully connected 600-200-20-35-54.
  ``pooling=True`` puts a 2 x 2 max-pooling and a ReLU after each convolution, as the
  classifier had (980 features, ~0.7 M parameters); ``pooling=False`` is the authors' exact
  encoder, no pooling and no activation after the convolutions (20480 features, 12.4 M
  parameters).

Style code: a network built with ``n_styles > 0`` takes, besides the image, a one-hot code of
the pen convention to follow, concatenated to the encoder's features (IMEDNet: to the
flattened image) before the fully connected layers. A digit's image does not say where the
pen starts or which way it turns (the paper's generator starts a 0 at its rightmost point and
goes round counter-clockwise from there, people start it at the top; the paper's 9 draws its
head clockwise, people counter-clockwise): the code says which convention to write in. The
model file names the codes (``styles``, e.g. ``["paper", "human"]``) and the one users'
images need (``default_style``, ``"human"``). ``n_styles = 0`` is the original architecture;
files without styles load unchanged.

A model file (:func:`save_model`, :func:`load_model`) is one ``torch.save`` dictionary of plain
values (strings, numbers, lists, tensors), loadable with ``torch.load(weights_only=True)``:
architecture name and keyword arguments, state dict, parameter scaler, DMP constants, the style
names and default, a description of the training data and the measured metrics.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn.grad import conv2d_input

from common.files import atomic_write
from handwriting.dmp import DMPConfig
from handwriting.errors import ImageError, ModelError

# The torch-free parts (the NumPy model uses them too) live in handwriting.trained_model.
from handwriting.numpy_net import IMAGE_SIZE
from handwriting.scaling import N_OUT, ParamScaler
from handwriting.trained_model import (
    HUMAN_STYLE,
    MODEL_FORMAT,
    PAPER_STYLE,
    TrainedModel,
    check_images,
    check_model_file,
    default_model_path,
)

__all__ = [
    "IMEDNet",
    "CIMEDNet",
    "ARCHITECTURES",
    "build_network",
    "count_parameters",
    "ParamScaler",
    "HandwritingModel",
    "save_model",
    "load_model",
    "default_model_path",
    "MODEL_FORMAT",
    "PAPER_STYLE",
    "HUMAN_STYLE",
    "style_tensor",
]

MODEL_FORMAT_VERSION = 2  # 2: style codes (files without styles are still written as version 1)

_ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU, "gelu": nn.GELU, "silu": nn.SiLU, "elu": nn.ELU}


def _activation(name: str) -> nn.Module:
    try:
        return _ACTIVATIONS[name]()
    except KeyError:
        raise ModelError(f"unknown activation {name!r} (choose from {', '.join(sorted(_ACTIVATIONS))})") from None


def _mlp(
    n_in: int,
    hidden: Sequence[int],
    n_out: int,
    activation: str,
    dropout: float,
    batchnorm: bool,
    dropout_layers: int | None,
) -> nn.Sequential:
    """Fully connected layers ``n_in -> hidden... -> n_out`` (activation after each hidden layer).

    Dropout follows the first ``dropout_layers`` hidden layers (all when None)."""
    layers: list[nn.Module] = []
    prev = n_in
    for i, h in enumerate(hidden):
        layers.append(nn.Linear(prev, h))
        if batchnorm:
            layers.append(nn.BatchNorm1d(h))
        layers.append(_activation(activation))
        if dropout > 0 and (dropout_layers is None or i < dropout_layers):
            layers.append(nn.Dropout(dropout))
        prev = h
    layers.append(nn.Linear(prev, n_out))
    return nn.Sequential(*layers)


def _xavier_init(module: nn.Module) -> None:
    for m in module.modules():
        if isinstance(m, (nn.Linear, nn.Conv2d)):
            nn.init.xavier_uniform_(m.weight)
            if m.bias is not None:
                nn.init.zeros_(m.bias)


def style_tensor(
    style: torch.Tensor | np.ndarray | Sequence[int] | None, n_styles: int, batch: int
) -> torch.Tensor | None:
    """A style code as a float (B, n_styles) one-hot tensor.

    Parameters
    ----------
    style : (B,) integer indices, (B, n_styles) codes, or None
        None only for a network without styles (``n_styles == 0``).
    n_styles : int
    batch : int
        The batch size B the codes must match.

    Returns
    -------
    (B, n_styles) float32 tensor, or None when ``n_styles == 0``.

    Raises
    ------
    ModelError
        A code for a network without styles, none for one with styles, an index out of range or
        a shape that does not match.
    """
    if n_styles == 0:
        if style is not None:
            raise ModelError("this network has no style input; pass no style")
        return None
    if style is None:
        raise ModelError(f"this network takes a style code ({n_styles} styles); pass one per image")
    t = torch.as_tensor(style)
    if t.ndim == 1:
        if t.dtype.is_floating_point or t.dtype == torch.bool:
            raise ModelError("style indices must be integers")
        if t.numel() and (int(t.min()) < 0 or int(t.max()) >= n_styles):
            raise ModelError(f"style index out of range 0..{n_styles - 1}")
        t = nn.functional.one_hot(t.long(), n_styles).float()
    if t.shape != (batch, n_styles):
        raise ModelError(f"expected {batch} style codes of {n_styles} entries, got shape {tuple(t.shape)}")
    return t.float()


def _concat_style(features: torch.Tensor, style: Any, n_styles: int) -> torch.Tensor:
    code = style_tensor(style, n_styles, features.shape[0])
    return features if code is None else torch.cat([features, code.to(features.dtype)], dim=1)


def _as_nchw(x: torch.Tensor) -> torch.Tensor:
    if x.ndim == 3:
        x = x[:, None]
    if x.ndim != 4 or x.shape[1] != 1 or x.shape[2] != IMAGE_SIZE or x.shape[3] != IMAGE_SIZE:
        raise ImageError(f"expected images of shape (N, 40, 40) or (N, 1, 40, 40), got {tuple(x.shape)}")
    return x


def _check_n_styles(n: Any) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 0 <= int(n) <= 64:
        raise ModelError(f"n_styles must be an integer in [0, 64], got {n!r}")
    return int(n)


class IMEDNet(nn.Module):
    """Fully connected image-to-motion encoder-decoder.

    Parameters
    ----------
    hidden : sequence of int
        Hidden layer sizes (default the authors' 1500, 1300, 1000, 600, 200, 20, 35).
    activation : str
        Hidden activation (``"tanh"`` as the authors; ``"relu"``, ``"gelu"``, ``"silu"``, ``"elu"``).
    dropout : float
        Dropout after the encoder's hidden layers (0 = none).
    batchnorm : bool
        BatchNorm before each hidden activation.
    n_styles : int
        Size of the one-hot style code appended to the flattened image (0 = no style input).

    Input (N, 40, 40) or (N, 1, 40, 40) float32 (and, with styles, one code per image, see
    :func:`style_tensor`); output (N, 54) scaled DMP parameters.
    """

    def __init__(
        self,
        hidden: Sequence[int] = (1500, 1300, 1000, 600, 200, 20, 35),
        activation: str = "tanh",
        dropout: float = 0.0,
        batchnorm: bool = False,
        n_styles: int = 0,
    ):
        super().__init__()
        self.hidden = tuple(int(h) for h in hidden)
        self.n_styles = _check_n_styles(n_styles)
        # Dropout only in the wide encoder layers, not around the 20-unit bottleneck.
        n_wide = sum(1 for h in self.hidden if h > 35)
        self.mlp = _mlp(
            IMAGE_SIZE * IMAGE_SIZE + self.n_styles, self.hidden, N_OUT, activation, dropout, batchnorm, n_wide
        )
        _xavier_init(self)

    def forward(self, x: torch.Tensor, style: Any = None) -> torch.Tensor:
        x = _as_nchw(x)
        return self.mlp(_concat_style(x.flatten(1), style, self.n_styles))


class _MaxPool2(torch.autograd.Function):
    """``nn.functional.max_pool2d(x, 2)`` bit for bit, forward and backward, for an even height
    and width (the CIMEDNet's 36 and 14): the maxima of the four strided quarters of each 2 x 2
    window and the index of each window's first maximum in row-major order (max_pool2d's; ties
    are common, a blank patch gives every position the same value), for max_pool2d's own
    backward. On the shared CPU, against this torch build's max_pool2d: forward and backward
    1.8-2.2x faster, the forward alone (validation, inference) 5x.
    (A NaN in a window may send its gradient elsewhere than max_pool2d's.)

    The index is put together from the comparisons with bitwise operations and one uint8 offset
    (``torch.where`` on these data-dependent masks costs 3 ms of this build's CPU for the first
    pooling's 192 x 10 x 18 x 18 windows, the bitwise form 0.1-0.4 ms): the forward with indices
    9.3-10 -> 7.3-7.8 ms."""

    @staticmethod
    def forward(ctx: Any, x: torch.Tensor) -> torch.Tensor:
        h, w = x.shape[-2:]
        if h % 2 or w % 2:
            raise ValueError(f"expected an even height and width, got {tuple(x.shape)}")
        q00, q01, q10, q11 = (x[..., i::2, j::2] for i in (0, 1) for j in (0, 1))
        top, bottom = torch.maximum(q00, q01), torch.maximum(q10, q11)
        if ctx.needs_input_grad[0]:  # the indices only when there will be a backward
            lower = bottom > top  # the bottom row wins only if larger, the left column likewise
            right_top, right_bottom = q01 > q00, q11 > q10
            right = right_top ^ (lower & (right_top ^ right_bottom))  # where(lower, right_bottom, right_top)
            corner = torch.arange(0, h, 2, device=x.device)[:, None] * w + torch.arange(0, w, 2, device=x.device)
            if w < 255:  # the offset in the window, lower * w + right, fits a byte
                offset = torch.add(right.view(torch.uint8), lower.view(torch.uint8), alpha=w)
            else:
                offset = lower * w + right
            ctx.save_for_backward(x, corner + offset)
        return torch.maximum(top, bottom)

    @staticmethod
    def backward(ctx: Any, grad_out: torch.Tensor) -> torch.Tensor:
        x, index = ctx.saved_tensors
        return torch.ops.aten.max_pool2d_with_indices_backward(
            grad_out, x, [2, 2], [2, 2], [0, 0], [1, 1], False, index
        )


class _FirstConv(torch.autograd.Function):
    """``nn.functional.conv2d(x, weight, bias)`` (stride 1, no padding), the forward bit for bit;
    backward gives the weight gradient as one convolution of the batch-transposed input with the
    batch-transposed output gradient (for the CIMEDNet's first layer, one input channel, about 2x
    faster than conv2d's backward on the shared CPU; the same sums in another order, as accurate
    against float64: 9.5e-6 of the largest entry for 192 images, conv2d's 9.3e-6)."""

    @staticmethod
    def forward(ctx: Any, x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
        ctx.save_for_backward(x, weight)
        return nn.functional.conv2d(x, weight, bias)

    @staticmethod
    def backward(ctx: Any, grad_out: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        x, weight = ctx.saved_tensors
        need_x, need_w, need_b = ctx.needs_input_grad
        gx = conv2d_input(x.shape, weight, grad_out) if need_x else None
        gw = nn.functional.conv2d(x.transpose(0, 1), grad_out.transpose(0, 1)).transpose(0, 1) if need_w else None
        return gx, gw, grad_out.sum(dim=(0, 2, 3)) if need_b else None


class ConvEncoder(nn.Module):
    """The two convolutions shared with the MNIST classifier (:mod:`handwriting.mnist`).

    ``pooling=True``: conv -> 2x2 max-pool -> ReLU, twice (40 -> 36 -> 18 -> 14 -> 7: 980 features).
    ``pooling=False``: conv, conv with no pooling and the activation ``conv_activation``
    (``"none"`` as in the authors' code: 40 -> 36 -> 32, 20480 features).
    """

    def __init__(self, pooling: bool = True, conv_activation: str | None = None):
        super().__init__()
        self.pooling = bool(pooling)
        self.conv_activation = conv_activation or ("relu" if pooling else "none")
        self.conv1 = nn.Conv2d(1, 10, kernel_size=5)
        self.conv2 = nn.Conv2d(10, 20, kernel_size=5)
        if self.conv_activation != "none":
            self.act = _activation(self.conv_activation)
        else:
            self.act = nn.Identity()

    @property
    def n_features(self) -> int:
        s = IMAGE_SIZE
        s = (s - 4) // 2 if self.pooling else s - 4
        s = (s - 4) // 2 if self.pooling else s - 4
        return 20 * s * s

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = _FirstConv.apply(x, self.conv1.weight, self.conv1.bias)
        if self.pooling:
            x = _MaxPool2.apply(x)
        x = self.act(x)
        x = self.conv2(x)
        if self.pooling:
            x = _MaxPool2.apply(x)
        x = self.act(x)
        return x.flatten(1)


class CIMEDNet(nn.Module):
    """Convolutional image-to-motion encoder-decoder.

    Parameters
    ----------
    pooling : bool
        Max-pooling after each convolution (~0.7 M parameters) or none (the authors' 12.4 M).
    hidden : sequence of int
        Fully connected sizes after the convolutions (default 600, 200, 20, 35).
    activation : str
        Activation of the fully connected hidden layers (``"tanh"`` as the authors).
    conv_activation : str, optional
        Activation after the convolutions (default ReLU with pooling, none without).
    dropout : float
        Dropout after the wide fully connected layers (0 = none).
    batchnorm : bool
        BatchNorm before each fully connected hidden activation.
    n_styles : int
        Size of the one-hot style code concatenated to the convolutional features before the
        fully connected layers (0 = no style input, the original architecture).

    Input (N, 40, 40) or (N, 1, 40, 40) float32 (and, with styles, one code per image, see
    :func:`style_tensor`); output (N, 54) scaled DMP parameters.
    """

    def __init__(
        self,
        pooling: bool = True,
        hidden: Sequence[int] = (600, 200, 20, 35),
        activation: str = "tanh",
        conv_activation: str | None = None,
        dropout: float = 0.0,
        batchnorm: bool = False,
        n_styles: int = 0,
    ):
        super().__init__()
        self.encoder = ConvEncoder(pooling, conv_activation)
        self.hidden = tuple(int(h) for h in hidden)
        self.n_styles = _check_n_styles(n_styles)
        n_wide = sum(1 for h in self.hidden if h > 35)
        self.mlp = _mlp(
            self.encoder.n_features + self.n_styles, self.hidden, N_OUT, activation, dropout, batchnorm, n_wide
        )
        _xavier_init(self)

    def forward(self, x: torch.Tensor, style: Any = None) -> torch.Tensor:
        return self.mlp(_concat_style(self.encoder(_as_nchw(x)), style, self.n_styles))

    def conv_parameters(self) -> list[nn.Parameter]:
        """The convolution weights and biases (frozen in the "frozen" regime)."""
        return list(self.encoder.parameters())

    def load_conv_from(self, state: Mapping[str, torch.Tensor]) -> None:
        """Copy ``conv1.*`` and ``conv2.*`` tensors (e.g. from an MNIST classifier's state dict)."""
        sub = {k: v for k, v in state.items() if k.split(".")[0] in ("conv1", "conv2")}
        missing = {"conv1.weight", "conv1.bias", "conv2.weight", "conv2.bias"} - set(sub)
        if missing:
            raise ModelError(f"pre-trained state lacks {', '.join(sorted(missing))}")
        self.encoder.load_state_dict(sub, strict=False)


ARCHITECTURES: dict[str, type[nn.Module]] = {"imednet": IMEDNet, "cimednet": CIMEDNet}


def build_network(arch: str, **kwargs: Any) -> nn.Module:
    """Instantiate ``arch`` (``"imednet"`` or ``"cimednet"``) with keyword arguments."""
    try:
        cls = ARCHITECTURES[arch]
    except KeyError:
        raise ModelError(f"unknown architecture {arch!r} (choose from {', '.join(ARCHITECTURES)})") from None
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ModelError(f"bad arguments for {arch}: {exc}") from None


def count_parameters(net: nn.Module, trainable_only: bool = False) -> int:
    """Number of scalar parameters (all, or only those with ``requires_grad``)."""
    return sum(p.numel() for p in net.parameters() if p.requires_grad or not trainable_only)


# --------------------------------------------------------------------------------------------
# The user-facing model
# --------------------------------------------------------------------------------------------


@dataclass
class HandwritingModel(TrainedModel):
    """A trained network with everything needed to turn images into DMPs, in torch.

    Always in eval mode on the CPU. Build with :func:`load_model` or from training. The fields
    (``arch``, ``arch_kwargs``, ``scaler``, ``dmp_config``, ``info``, ``styles``,
    ``default_style``), their checks, ``predict_dmp``, ``predict_trajectories`` and
    ``style_index`` are those of :class:`handwriting.trained_model.TrainedModel`, shared with the
    NumPy model.

    Attributes
    ----------
    net : torch.nn.Module
        The network (outputs 54 scaled parameters).

    Raises
    ------
    ModelError
        ``styles`` does not match the network's style input, repeats a name, or
        ``default_style`` is not one of them.
    """

    net: nn.Module

    def __post_init__(self) -> None:
        self.net.eval()
        super().__post_init__()

    @torch.no_grad()
    def predict_scaled(self, images: np.ndarray, style: str | None = None, *, batch_size: int = 1024) -> np.ndarray:
        """(N, 40, 40) -> (N, 54) network outputs (scaled parameters); ``style`` as in :meth:`predict_dmp`."""
        k = self.style_index(style)
        x = torch.from_numpy(np.ascontiguousarray(check_images(images)))
        self.net.eval()
        outs = []
        for i in range(0, len(x), batch_size):
            xb = x[i : i + batch_size]
            out = self.net(xb) if k is None else self.net(xb, torch.full((len(xb),), k, dtype=torch.long))
            outs.append(out.double().numpy())
        return np.concatenate(outs) if outs else np.zeros((0, N_OUT))

    @property
    def n_parameters(self) -> int:
        return count_parameters(self.net)

    def to_file_dict(self) -> dict:
        """The plain dictionary written by :func:`save_model`."""
        d = {
            "format": MODEL_FORMAT,
            "version": MODEL_FORMAT_VERSION if self.styles else 1,
            "arch": self.arch,
            "arch_kwargs": _plain(self.arch_kwargs),
            "state_dict": {k: v.detach().cpu().clone() for k, v in self.net.state_dict().items()},
            "scaler": self.scaler.to_dict(),
            "dmp_config": self.dmp_config.to_dict(),
            "info": _plain(self.info),
        }
        if self.styles:
            d["styles"] = list(self.styles)
            d["default_style"] = self.default_style
        return d

    @classmethod
    def from_file_dict(cls, d: Mapping[str, Any], source: str = "model") -> HandwritingModel:
        if not isinstance(d, Mapping) or d.get("format") != MODEL_FORMAT:
            raise ModelError(f"{source} is not a handwrite model file")
        if int(d.get("version", -1)) > MODEL_FORMAT_VERSION:
            raise ModelError(
                f"{source} has model format version {d.get('version')}, this package reads up to {MODEL_FORMAT_VERSION}"
            )
        try:
            arch = str(d["arch"])
            kwargs = dict(d["arch_kwargs"])
            net = build_network(arch, **kwargs)
            net.load_state_dict(d["state_dict"])
            scaler = ParamScaler.from_dict(d["scaler"])
            cfg = DMPConfig.from_dict(dict(d["dmp_config"]))
            styles = [str(s) for s in d.get("styles", [])]
            default = d.get("default_style")
            for p in net.parameters():
                p.requires_grad_(False)
            return cls(
                net,
                arch,
                kwargs,
                scaler,
                cfg,
                dict(d.get("info", {})),
                styles,
                None if default is None else str(default),
            )
        except ModelError as exc:
            raise ModelError(f"{source}: {exc}") from None
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            text = " ".join(str(exc).split())[:200]
            raise ModelError(f"{source} is malformed: {type(exc).__name__}: {text}") from None


def _plain(v: Any) -> Any:
    """Convert to plain, ``weights_only``-loadable values (tuples -> lists, NumPy -> Python)."""
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, Path):
        return str(v)
    if v is None or isinstance(v, (str, int, float, bool, torch.Tensor)):
        return v
    raise TypeError(f"cannot store a value of type {type(v).__name__} in a model file")


def atomic_torch_save(obj: Any, path: Path | str) -> None:
    """``torch.save`` to a temporary file in the same folder, then rename over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda f: torch.save(obj, f))


def save_model(model: HandwritingModel, path: Path | str) -> Path:
    """Write ``model`` to ``path`` atomically (temporary name in the same folder, then rename)."""
    path = Path(path)
    if path.is_dir():
        raise ModelError(f"model path {str(path)!r} is a folder, expected a file")
    atomic_torch_save(model.to_file_dict(), path)
    return path


def _first_sentence(text: str, limit: int = 160) -> str:
    """The first sentence of an error text on one line (cut at a word, never mid-word, with an
    ellipsis when longer than ``limit``)."""
    t = " ".join(str(text).split())
    for end in (". ", "! ", "? "):
        k = t.find(end)
        if 0 < k < len(t) - 2:
            t = t[: k + 1]
    if len(t) > limit:
        t = t[:limit].rsplit(" ", 1)[0].rstrip(",;:") + " ..."
    return t


def load_model(path: Path | str | None = None) -> HandwritingModel:
    """Load a model file (default: the shipped ``handwriting/weights/default.pt``).

    Raises
    ------
    ModelError
        The file is missing, unreadable, not a model file, or inconsistent.
    """
    p = default_model_path() if path is None else Path(path)
    name = f"model file {str(p)!r}"
    check_model_file(p, name, shipped=path is None)
    try:
        d = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unpickling failure is a malformed file
        text = _first_sentence(str(exc))
        raise ModelError(f"{name} cannot be read as a model ({type(exc).__name__}: {text})") from None
    return HandwritingModel.from_file_dict(d, name)
