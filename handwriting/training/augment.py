"""On-the-fly image augmentation (torch): random corruptions drawn from a seeded generator."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn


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
    out = x.clone()
    draw = _Draws(gen, x.shape[0], prob)
    for kind in ("stroke", "saltpepper", "contrast", "blur", "clutter", "awgn"):
        if kind in kinds:
            out = _STEPS[kind](out, draw)
    return out


class _Draws:
    """The random draws of one :func:`augment_batch` call, all from one generator, in order."""

    def __init__(self, gen: torch.Generator, b: int, prob: float) -> None:
        self.gen, self.b, self.prob = gen, b, prob

    def pick(self) -> torch.Tensor:
        """(B,) bool: which samples get the augmentation."""
        return torch.rand(self.b, generator=self.gen) < self.prob

    def u(self, lo: float, hi: float, n: int | None = None) -> torch.Tensor:
        """(n,) uniform draws in [lo, hi) (n: the batch size by default)."""
        return lo + (hi - lo) * torch.rand(self.b if n is None else n, generator=self.gen)


def _max3x3(x: torch.Tensor) -> torch.Tensor:
    """``nn.functional.max_pool2d(x, 3, stride=1, padding=1)`` bit for bit (x (..., H, W)), as the
    maxima of shifted copies: about 8x faster than this torch build's kernel on the shared CPU
    (dilation and erosion of 64 images, one thread: 6.3 -> 0.8 ms CPU)."""
    h, w = x.shape[-2:]
    p = nn.functional.pad(x, (1, 1, 1, 1), value=-math.inf)
    rows = torch.maximum(torch.maximum(p[..., :, :w], p[..., :, 1 : w + 1]), p[..., :, 2 : w + 2])
    return torch.maximum(torch.maximum(rows[..., :h, :], rows[..., 1 : h + 1, :]), rows[..., 2 : h + 2, :])


def _stroke(out: torch.Tensor, d: _Draws) -> torch.Tensor:
    """Thicker or thinner ink (3 x 3 grey dilation, half dilation or erosion), then a Gaussian blur."""
    m = d.pick()
    if m.any():
        sub = out[m][:, None]
        mode = torch.rand(int(m.sum()), generator=d.gen)
        dil = _max3x3(sub)
        ero = -_max3x3(-sub)
        # A half-step dilation too (average of original and dilated): 0.5 px thicker.
        half = 0.5 * (sub + dil)
        sel = torch.where(
            (mode < 0.4)[:, None, None, None],
            dil,
            torch.where(
                (mode < 0.75)[:, None, None, None], half, torch.where((mode < 0.85)[:, None, None, None], ero, sub)
            ),
        )
        sel = sel[:, 0]
        blurred = _per_sample_conv(sel, _gauss_kernels(d.u(0.05, 1.2, len(sel))))
        out[m] = blurred
    return out


def _saltpepper(out: torch.Tensor, d: _Draws) -> torch.Tensor:
    """A fraction U(0, 0.15) of the foreground pixels set to 0 or 1."""
    m = d.pick()
    frac = d.u(0.0, 0.15)
    fg = out >= 0.5
    hit = (torch.rand(out.shape, generator=d.gen) < frac[:, None, None]) & fg & m[:, None, None]
    val = (torch.rand(out.shape, generator=d.gen) < 0.5).float()
    return torch.where(hit, val, out)


def _contrast(out: torch.Tensor, d: _Draws) -> torch.Tensor:
    """Ink scaled to a maximum U(0.25, 1) over a background U(0, 0.2) of it."""
    m = d.pick()
    hi = d.u(0.25, 1.0)
    lo = d.u(0.0, 0.2) * hi
    scaled = lo[:, None, None] + (hi - lo)[:, None, None] * out
    return torch.where(m[:, None, None], scaled, out)


def _blur(out: torch.Tensor, d: _Draws) -> torch.Tensor:
    """Motion blur of length U(2, 7) px at a random angle."""
    m = d.pick()
    if m.any():
        n = int(m.sum())
        k = _motion_kernels(d.u(2.0, 7.0, n), d.u(0.0, math.pi, n))
        out[m] = _per_sample_conv(out[m], k)
    return out


def _clutter(out: torch.Tensor, d: _Draws) -> torch.Tensor:
    """One or two short random line segments on about half the picked samples."""
    gen = d.gen
    m = d.pick() & (torch.rand(d.b, generator=gen) < 0.5)
    if m.any():
        idx = torch.nonzero(m)[:, 0]
        ys, xs = torch.meshgrid(torch.arange(40.0) + 0.5, torch.arange(40.0) + 0.5, indexing="ij")
        for i in idx.tolist():
            for _ in range(int(torch.randint(1, 3, (1,), generator=gen))):
                p0 = torch.rand(2, generator=gen) * 40
                ang = float(torch.rand(1, generator=gen)) * math.pi
                ln = 2 + float(torch.rand(1, generator=gen)) * 6
                dvec = torch.tensor([math.cos(ang), math.sin(ang)])
                rel_x, rel_y = xs - p0[0], ys - p0[1]
                t = (rel_x * dvec[0] + rel_y * dvec[1]).clamp(0, ln)
                dist = torch.hypot(rel_x - t * dvec[0], rel_y - t * dvec[1])
                ink = (dist <= 0.9).float() * float(out[i].max().clamp(min=0.3))
                out[i] = torch.maximum(out[i], ink)
    return out


def _awgn(out: torch.Tensor, d: _Draws) -> torch.Tensor:
    """Gaussian noise of sigma U(0, 0.45)."""
    m = d.pick()
    sigma = d.u(0.0, 0.45) * m.float()
    return out + sigma[:, None, None] * torch.randn(out.shape, generator=d.gen)


_STEPS = {
    "stroke": _stroke,
    "saltpepper": _saltpepper,
    "contrast": _contrast,
    "blur": _blur,
    "clutter": _clutter,
    "awgn": _awgn,
}
