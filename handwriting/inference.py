"""The trained networks without torch: their forward pass in NumPy, and their weights in a .npz.

Running the shipped CIMEDNet (0.72 M parameters) needs a few small matrix products; importing
torch to do them costs ~2 s, a hundred times the work. :mod:`handwriting.numpy_net` runs the
same layers in NumPy from a weights file that NumPy reads alone. It computes in float64: its
paths are the torch network's arithmetic run in float64 to 1e-10 px (4e-14 px measured), and
differ from the shipped float32 torch run by exactly that run's own float32 rounding (median
3.8e-6 px, max 1.8e-5 px over 600 digits; ``tests/handwriting/test_inference.py``):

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

What both models share (the model-file constants, the style checks, :class:`TrainedModel`) is
:mod:`handwriting.trained_model`, the parameter scaler :mod:`handwriting.scaling` (NumPy only,
both re-exported here); this module imports :mod:`handwriting.models` (torch) only to read a
``.pt``.
"""

from __future__ import annotations

import hashlib
import json
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from handwriting import dmp as dmpmod
from handwriting.dmp import DMPConfig
from handwriting.errors import ModelError
from handwriting.numpy_net import IMAGE_SIZE, NumpyNetwork
from handwriting.scaling import N_OUT, ParamScaler, drop_tau, insert_tau
from handwriting.trained_model import (
    HUMAN_STYLE,
    MODEL_FORMAT,
    PAPER_STYLE,
    TrainedModel,
    check_images,
    check_model_file,
    default_model_path,
    default_weights_path,
    model_styles,
    style_code,
)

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
    "TrainedModel",
    "export_weights",
    "load_weights",
    "load_model",
    "file_sha256",
    "style_code",
    "model_styles",
    "check_images",
    "check_model_file",
]

WEIGHTS_FORMAT = "handwrite-weights"
WEIGHTS_FORMAT_VERSION = 1
_META_KEY = "__meta__"


def file_sha256(path: Path | str) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# --------------------------------------------------------------------------------------------
# The model
# --------------------------------------------------------------------------------------------


@dataclass
class NumpyModel(TrainedModel):
    """A trained network with everything needed to turn images into DMPs, without torch.

    The prediction methods are those of :class:`handwriting.models.HandwritingModel` (the same
    :class:`TrainedModel`; same shapes, units and errors). Build with :func:`load_model`.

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
    source: dict = field(default_factory=dict)

    def predict_scaled(self, images: np.ndarray, style: str | None = None, *, batch_size: int = 1024) -> np.ndarray:
        """(N, 40, 40) -> (N, 54) network outputs (scaled parameters), float64."""
        k = self.style_index(style)
        x = check_images(images)
        outs = []
        for i in range(0, len(x), batch_size):
            xb = x[i : i + batch_size]
            outs.append(self.net(xb, None if k is None else np.full(len(xb), k)))
        return np.concatenate(outs) if outs else np.zeros((0, N_OUT))

    @property
    def n_parameters(self) -> int:
        return self.net.n_parameters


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
