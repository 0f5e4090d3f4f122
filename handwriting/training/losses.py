"""The training losses: point distances between roll-outs and true paths (equal time or by arc
length), the ink distance, and the loss of one batch."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from handwriting import dmp as dmpmod
from handwriting.models import ParamScaler
from handwriting.training.settings import PATH_TIME_WEIGHT, TrainConfig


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
    idx = (torch.searchsorted(cum.detach().contiguous(), s.detach().contiguous(), right=True) - 1).clamp(
        0, traj.shape[1] - 2
    )
    c0 = torch.gather(cum, 1, idx)
    length = torch.gather(seg, 1, idx)
    w = ((s - c0) / length).clamp(0.0, 1.0)[..., None]
    gi = idx[..., None].expand(-1, -1, traj.shape[2])
    p0 = torch.gather(traj, 1, gi)
    p1 = torch.gather(traj, 1, gi + 1)
    return p0 + w * (p1 - p0)


def _path_distance(
    pred_traj: torch.Tensor, true_traj: torch.Tensor, true_path: torch.Tensor | None = None
) -> torch.Tensor:
    """(B,) mean point distance, px, between the two paths resampled by arc length (the shape of
    the motion, whatever its timing: what the real-handwriting measure compares). ``true_path``:
    ``true_traj`` already resampled (training resamples its targets once, not every batch)."""
    n = true_traj.shape[1]
    if true_path is None:
        true_path = resample_arclength_torch(true_traj, n)
    return _traj_distance(resample_arclength_torch(pred_traj, n), true_path)


def ink_distance(
    pred_traj: torch.Tensor, points: torch.Tensor, mask: torch.Tensor, *, dense: bool = False
) -> torch.Tensor:
    """Symmetric chamfer distance between predicted paths and the ink's medial axis.

    Parameters
    ----------
    pred_traj : (B, T, 2) tensor, px
        Roll-outs; resampled by arc length to T points first (so slow parts do not weigh more).
    points : (B, K, 2) tensor, px
        Medial-axis points (:func:`handwriting.images.medial_axis_points`), padded.
    mask : (B, K) bool tensor
        True for real points (at least one per row).
    dense : bool
        Differentiate through the whole (B, T, K) table of squared distances (the first
        formulation, kept as the reference). The default finds each point's nearest partner
        without gradient and differentiates only at those pairs: the same values bit for bit,
        the same gradient to float rounding, a fifth of the time (64 x 301 x 256: 167 -> 29 ms CPU).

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
    to_ink2, to_path2 = _dense_minima(p, q, mask) if dense else _nearest_minima(p, q, mask)
    to_ink = torch.sqrt(to_ink2 + 1e-6).mean(dim=1)
    m = mask.to(p.dtype)
    to_path = (torch.sqrt(to_path2 + 1e-6) * m).sum(dim=1) / m.sum(dim=1).clamp(min=1.0)
    return 0.5 * (to_ink + to_path)


def _dense_minima(p: torch.Tensor, q: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, T) squared distance of each path point to the nearest ink point and (B, K) of each ink
    point to the nearest path point (padding: about 1e12), px^2, through the whole (B, T, K) table."""
    d2 = (p * p).sum(-1)[:, :, None] + (q * q).sum(-1)[:, None, :] - 2.0 * torch.bmm(p, q.transpose(1, 2))  # (B, T, K)
    d2 = d2.clamp(min=0.0) + (~mask)[:, None, :].to(d2.dtype) * 1e12
    return d2.min(dim=2).values, d2.min(dim=1).values


_CHUNK = 4
"""Paths per block of :func:`_nearest` (a (4, 301, 256) float32 table, 1.2 MB, stays in cache; 1, 2
and 8 measured slower here, the whole batch at once 3x slower)."""


def _nearest_minima(p: torch.Tensor, q: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`_dense_minima`'s values, differentiable only at the nearest pairs (the gradient of
    a minimum is that of its argument at the minimum)."""
    with torch.no_grad():
        to_ink2, k_near, to_path2, t_near = _nearest(p.detach(), q, mask)
    q_near = torch.gather(q, 1, k_near[..., None].expand(-1, -1, q.shape[2]))
    p_near = torch.gather(p, 1, t_near[..., None].expand(-1, -1, p.shape[2]))
    return _with_gradient(to_ink2, p - q_near), _with_gradient(to_path2, p_near - q)


def _nearest(
    p: torch.Tensor, q: torch.Tensor, mask: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Nearest ink point of each path point and nearest path point of each ink point: (B, T)
    squared distances and indices into K, (B, K) squared distances and indices into T.

    The table is :func:`_dense_minima`'s, element for element (the same operations, in blocks of
    :data:`_CHUNK` paths, padding pushed away through ``|q|^2``), not yet clamped at 0
    (:func:`_with_gradient` does, after the minimum: the same minima). A block holds paths whose
    rows have about as many ink points (the rows sorted by their last real column) and reaches
    only up to its own last real column: on the recipe's ink images (20 to 241 medial-axis
    points, median 130) a third less table than the batch's widest row for every block. Padded
    ink points after a block's last real column get 1e12 and index 0."""
    b, t, k = p.shape[0], p.shape[1], q.shape[1]
    last = (mask * torch.arange(1, k + 1, device=mask.device)).amax(dim=1)  # (B,) last real column + 1
    order = torch.argsort(last, stable=True)
    ends = last[order].tolist()
    pp = (p * p).sum(-1)
    qq = (q * q).sum(-1) + (~mask).to(p.dtype) * 1e12
    qt = q.transpose(1, 2)
    to_ink2, k_near = p.new_empty(b, t), torch.empty(b, t, dtype=torch.int64, device=p.device)
    to_path2, t_near = p.new_full((b, k), 1e12), torch.zeros(b, k, dtype=torch.int64, device=p.device)
    for i in range(0, b, _CHUNK):
        rows, kb = order[i : i + _CHUNK], max(ends[i : i + _CHUNK])
        d2 = pp[rows, :, None] + qq[rows, None, :kb]
        d2.sub_(torch.bmm(p[rows], qt[rows, :, :kb]), alpha=2.0)
        to_ink2[rows], k_near[rows] = d2.min(dim=2)
        to_path2[rows, :kb], t_near[rows, :kb] = d2.min(dim=1)
    return to_ink2, k_near, to_path2, t_near


def _with_gradient(d2: torch.Tensor, diff: torch.Tensor) -> torch.Tensor:
    """``d2`` (no gradient) clamped at 0, carrying the gradient of ``|diff|^2`` where ``d2 >= 0``
    (the clamp's: none where the rounding made it negative)."""
    f = (diff * diff).sum(-1) * (d2 >= 0).to(d2.dtype)
    return d2.clamp(min=0.0) + (f - f.detach())


def _loss(
    out: torch.Tensor,
    target_scaled: torch.Tensor,
    true_traj: torch.Tensor,
    scaler: ParamScaler,
    cfg: TrainConfig,
    true_path: torch.Tensor | None = None,
) -> torch.Tensor:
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


def _batch_loss(
    net: nn.Module,
    scaler: ParamScaler,
    cfg: TrainConfig,
    x: torch.Tensor,
    codes: torch.Tensor | None,
    target_scaled: torch.Tensor,
    true_traj: torch.Tensor,
    true_path: torch.Tensor | None = None,
    ink: _InkBatch | None = None,
    *,
    shares: tuple[float, float] | None = None,
) -> torch.Tensor:
    """The training loss of one batch (:func:`_loss`), plus ``cfg.ink_weight`` times the mean
    :func:`ink_distance` of ``ink``'s images, all in one forward pass.

    ``shares``: this rank's shares of a data-parallel global batch (of the samples, of the ink
    images); each term is weighted by its share, so that the terms summed over the ranks are the
    global batch's (:mod:`handwriting.training.distributed`)."""
    if ink is None:
        loss = _loss(_forward(net, x, codes), target_scaled, true_traj, scaler, cfg, true_path)
        return loss if shares is None else loss * shares[0]
    if codes is not None:
        assert ink.code is not None  # style codes on the batch: the ink images have one too
        codes = torch.cat(
            [codes, torch.full((len(ink.images),), int(ink.code), dtype=codes.dtype, device=codes.device)]
        )
    both = _forward(net, torch.cat([x, ink.images]), codes)
    out, out_ink = both[: len(x)], both[len(x) :]
    loss = _loss(out, target_scaled, true_traj, scaler, cfg, true_path)
    ink_term = cfg.ink_weight * ink_distance(_rollout(out_ink, scaler), ink.points, ink.mask).mean()
    if shares is None:
        return loss + ink_term
    return loss * shares[0] + ink_term * shares[1]
