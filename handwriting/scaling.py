"""The network's targets: the 54 trained DMP parameters (the 55 less tau) min-max scaled to
[-1, 1] (the authors' scheme), and back.

NumPy only (the torch model, the NumPy model and training all use it); :meth:`ParamScaler.unscale_torch`
imports torch when called.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from handwriting import dmp as dmpmod
from handwriting.dmp import DMPConfig

__all__ = ["N_OUT", "ParamScaler", "drop_tau", "insert_tau"]

N_OUT = 54  # 55 DMP parameters without tau


@dataclass
class ParamScaler:
    """Min-max scaling of the 54 trained DMP parameters to [-1, 1] (the authors' scheme).

    The 50 weights share one min/max; goal x, goal y, start x, start y each have their own.

    Attributes
    ----------
    lo, hi : (54,) float64 arrays
        Per-entry minimum and maximum (the shared values repeated over the weights).
    tau : float
        The fixed duration re-inserted on the way back (s).
    """

    lo: np.ndarray
    hi: np.ndarray
    tau: float = 3.0

    @classmethod
    def fit(cls, params: np.ndarray, cfg: DMPConfig = dmpmod.DEFAULT) -> ParamScaler:
        """From (B, 55) training parameters."""
        p = np.asarray(params, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != cfg.n_params or len(p) == 0:
            raise ValueError(f"expected (B, {cfg.n_params}) parameters with B > 0, got {p.shape}")
        q = drop_tau(p, cfg)
        nw = 2 * cfg.n_basis
        lo = q.min(axis=0)
        hi = q.max(axis=0)
        lo[:nw] = q[:, :nw].min()
        hi[:nw] = q[:, :nw].max()
        span = hi - lo
        tiny = span < 1e-9
        lo[tiny] -= 0.5
        hi[tiny] += 0.5
        return cls(lo, hi, float(cfg.tau))

    def to_dict(self) -> dict:
        return {"lo": [float(v) for v in self.lo], "hi": [float(v) for v in self.hi], "tau": float(self.tau)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ParamScaler:
        lo = np.asarray(d["lo"], dtype=np.float64)
        hi = np.asarray(d["hi"], dtype=np.float64)
        if lo.shape != (N_OUT,) or hi.shape != (N_OUT,) or not np.all(hi > lo):
            raise ValueError("scaler needs lo < hi, 54 values each")
        return cls(lo, hi, float(d["tau"]))

    def scale(self, params: np.ndarray, cfg: DMPConfig = dmpmod.DEFAULT) -> np.ndarray:
        """(B, 55) DMP parameters -> (B, 54) scaled values in [-1, 1] on the training range."""
        q = drop_tau(np.asarray(params, dtype=np.float64), cfg)
        return 2.0 * (q - self.lo) / (self.hi - self.lo) - 1.0

    def unscale(self, scaled: np.ndarray, cfg: DMPConfig = dmpmod.DEFAULT) -> np.ndarray:
        """(B, 54) scaled values -> (B, 55) DMP parameters (tau re-inserted)."""
        s = np.asarray(scaled, dtype=np.float64)
        q = (s + 1.0) * 0.5 * (self.hi - self.lo) + self.lo
        return insert_tau(q, self.tau, cfg)

    def unscale_torch(self, scaled: Any, cfg: DMPConfig = dmpmod.DEFAULT) -> Any:
        """Differentiable :meth:`unscale`: (B, 54) torch tensor -> (B, 55) tensor."""
        import torch

        lo = torch.as_tensor(self.lo, dtype=scaled.dtype, device=scaled.device)
        hi = torch.as_tensor(self.hi, dtype=scaled.dtype, device=scaled.device)
        q = (scaled + 1.0) * 0.5 * (hi - lo) + lo
        nw = 2 * cfg.n_basis
        tau = torch.full_like(q[:, :1], self.tau)
        return torch.cat([q[:, :nw], tau, q[:, nw:]], dim=1)


def drop_tau(params: np.ndarray, cfg: DMPConfig = dmpmod.DEFAULT) -> np.ndarray:
    """(B, 55) -> (B, 54) without the tau column."""
    nw = 2 * cfg.n_basis
    return np.concatenate([params[:, :nw], params[:, nw + 1 :]], axis=1)


def insert_tau(q: np.ndarray, tau: float, cfg: DMPConfig = dmpmod.DEFAULT) -> np.ndarray:
    """(B, 54) -> (B, 55) with a constant tau column."""
    nw = 2 * cfg.n_basis
    return np.concatenate([q[:, :nw], np.full((len(q), 1), float(tau)), q[:, nw:]], axis=1)
