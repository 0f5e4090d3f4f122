"""Shape refinement: adjust a predicted DMP so that its pen path lies on the ink.

The network predicts a DMP from the image; its path can miss the ink of a real digit (a 9 whose
loop stays open, the top of an 8). Refinement starts from the prediction and adjusts the DMP's
parameters (weights, goal, start; tau fixed) to minimise, in network pixels,

* ``on_ink``: the mean distance from the path to the ink's medial axis
  (:func:`handwriting.images.medial_axis_points`), each path point weighted by its share of the
  path's length (the evaluation resamples paths by arc length, so slow parts do not weigh more);
* ``cover``: the mean distance from each medial-axis point to the path (this is what closes a
  loop: ink the path does not visit pulls the nearest part of the path towards it);
* ``prior``: the mean squared distance from the predicted path, point by point at equal times
  (keeps the shape and the timing the robot follows near the network's);
* ``start`` and ``direction``: the start point and the first ``direction_points`` steps of the
  path (its start direction and speed) near the prediction's: the ink does not show where a
  stroke starts or which way it runs, the network does.

Both ink terms are squared distances with a Cauchy weight (``robust_px``), so specks and spurs
of the medial axis far from the path hardly pull.

With the project's DMP convention (no (g - y0) factor) the roll-out at the 301 sample times is
linear in the parameters of each dimension: ``path[:, d] = M @ [y0_d, g_d, w_d]`` with the
(301, 27) response matrix ``M`` of :func:`handwriting.dmp.response_matrices`. For fixed
correspondences (nearest ink point of each path point, nearest path point of each ink point)
every term is a quadratic in those parameters with the same 27 x 27 normal matrix for x and y,
so each iteration (an ICP / Gauss-Newton step) is one small linear solve with two right-hand
sides. About 1-3 ms per digit in NumPy on one thread (``bench/refine.py``); no torch.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from handwriting.dmp import DMPConfig, response_matrices

__all__ = [
    "RefineSettings",
    "DEFAULT_REFINE",
    "refine_dmp",
    "refine_batch",
    "chamfer",
    "squared_distances",
    "RefineError",
]


class RefineError(ValueError):
    """Refinement cannot be applied (a DMP convention that is not linear, bad shapes)."""


@dataclass(frozen=True)
class RefineSettings:
    """Weights of the refinement's terms (see the module text); distances in network pixels.

    Attributes
    ----------
    iterations : int
        ICP iterations at most (each: correspondences, then one linear solve).
    on_ink, cover : float
        Weights of the path -> ink and ink -> path mean squared distances.
    prior : float
        Weight of the mean squared distance from the predicted path (equal times).
    start : float
        Weight of the squared distance of the start point from the predicted start.
    direction : float
        Weight of the mean squared change of the first ``direction_points`` steps
        (``p_t - p_0``) from the prediction's.
    direction_points : int
        Samples (of 301) that define the start direction.
    robust_px : float
        Cauchy scale of the ink terms: a point ``d`` px from its match weighs
        ``1 / (1 + (d / robust_px)^2)``.
    slack_px : float
        Offsets from the matched point up to this are not pulled in (the medial axis itself
        lies about 0.3 px from a true pen path: stroke ends, junctions).
    cover_slack_px : float or None
        The same for the ink -> path term (None: ``slack_px``); smaller values make the path
        visit the ink more closely (loops close) without pulling it onto the medial axis.
    closure : float
        Weight of the loop-closing term: where the path comes back to within ``closure_px`` of
        its start (or its end comes back to an earlier part of it), at least ``closure_gap`` of
        the path's length away along it, and the ink joins the two (every point between them lies within
        1 px of the medial axis), the squared distance between the two points (a 9's loop, the
        top of an 8, a 0, the loop of a 6 then close where the ink closes), down to
        ``closure_slack_px``.
    closure_px, closure_gap, closure_slack_px : float
        See ``closure`` (px; a fraction of the path's length; px).
    ridge : float
        A small pull of every parameter towards the prediction, relative to the mean squared
        path change a unit change of it makes (keeps the solve well posed).
    tol_px : float
        Stop when no path point moved more than this in an iteration.
    """

    iterations: int = 12
    on_ink: float = 1.0
    cover: float = 1.0
    prior: float = 0.05
    start: float = 0.2
    direction: float = 0.5
    direction_points: int = 15
    robust_px: float = 2.0
    slack_px: float = 1.5
    cover_slack_px: float | None = None
    closure: float = 1.0
    closure_px: float = 3.0
    closure_gap: float = 0.15
    closure_slack_px: float = 1.0
    ridge: float = 1e-4
    tol_px: float = 1e-3

    def __post_init__(self) -> None:
        if self.iterations < 0 or self.direction_points < 1:
            raise RefineError(
                f"iterations must be >= 0 and direction_points >= 1, got {self.iterations}, {self.direction_points}"
            )
        for name in (
            "on_ink",
            "cover",
            "prior",
            "start",
            "direction",
            "ridge",
            "closure",
            "closure_px",
            "closure_gap",
            "closure_slack_px",
        ):
            if not getattr(self, name) >= 0:
                raise RefineError(f"refinement weight {name} must be >= 0, got {getattr(self, name)!r}")
        if not (
            self.robust_px > 0
            and self.tol_px > 0
            and self.slack_px >= 0
            and (self.cover_slack_px is None or self.cover_slack_px >= 0)
        ):
            raise RefineError(
                f"robust_px and tol_px must be > 0 and the slacks >= 0, got {self.robust_px}, {self.tol_px}, "
                f"{self.slack_px}, {self.cover_slack_px}"
            )


DEFAULT_REFINE = RefineSettings()


@lru_cache(maxsize=8)
def _response(cfg: DMPConfig, n_samples: int) -> np.ndarray:
    """(T, N + 2) response matrix: columns [y0, g, w_0 .. w_{N-1}] of one dimension."""
    if cfg.scale_by_goal:
        raise RefineError("refinement needs the DMP convention without the (g - y0) factor (scale_by_goal=False)")
    a, b, c = response_matrices(cfg, n_samples, "rk4")
    m = np.column_stack([a, b, c])
    m.setflags(write=False)
    return m


def _theta(params: np.ndarray, n: int) -> np.ndarray:
    """(55,) parameters -> (N + 2, 2) columns [y0, g, w] per dimension."""
    w = params[: 2 * n].reshape(2, n)
    g = params[2 * n + 1 : 2 * n + 3]
    y0 = params[2 * n + 3 : 2 * n + 5]
    return np.vstack([y0[None], g[None], w.T])


def _params(theta: np.ndarray, tau: float, n: int) -> np.ndarray:
    """Inverse of :func:`_theta`."""
    return np.concatenate([theta[2:].T.reshape(-1), [tau], theta[1], theta[0]])


def squared_distances(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(T, K) squared distances between points p (T, 2) and q (K, 2), px^2 (computed about q's
    mean, never below 0)."""
    c = q.mean(axis=0)
    pp, qq = p - c, q - c
    d2 = (pp * pp).sum(1)[:, None] + (qq * qq).sum(1)[None, :] - 2.0 * (pp @ qq.T)
    return np.maximum(d2, 0.0)


def chamfer(path: np.ndarray, points: np.ndarray) -> tuple[float, float]:
    """Mean distance from the path's points to the nearest ink point, and from the ink points to
    the nearest path point (px). ``path`` (T, 2), ``points`` (K, 2), K >= 1."""
    d2 = squared_distances(np.asarray(path, float), np.asarray(points, float))
    return float(np.sqrt(d2.min(axis=1)).mean()), float(np.sqrt(d2.min(axis=0)).mean())


def _length_weights(path: np.ndarray) -> np.ndarray:
    """Each point's share of the path's length (half of each adjacent segment), summing to 1."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.zeros(len(path))
    s[:-1] += 0.5 * seg
    s[1:] += 0.5 * seg
    tot = s.sum()
    return s / tot if tot > 1e-12 else np.full(len(path), 1.0 / len(path))


def _fixed_terms(
    m: np.ndarray, path0: np.ndarray, theta0: np.ndarray, s: RefineSettings
) -> tuple[np.ndarray, np.ndarray]:
    """Normal matrix and right-hand sides of the terms that do not change between iterations."""
    t, k = m.shape
    h = (s.prior / t) * (m.T @ m)
    r = (s.prior / t) * (m.T @ path0)
    nd = min(s.direction_points, t - 1)
    dm = m[1 : nd + 1] - m[0]
    h += (s.direction / nd) * (dm.T @ dm)
    r += (s.direction / nd) * (dm.T @ (path0[1 : nd + 1] - path0[0]))
    h[0, 0] += s.start
    r[0] += s.start * theta0[0]
    # the ridge in path units: each parameter's own effect on the path (unit weights move the
    # path by ~1e-4 px, a unit start by ~1 px)
    scale = s.ridge * np.einsum("tk,tk->k", m, m) / t
    h[np.diag_indices(k)] += scale
    r += scale[:, None] * theta0
    return h, r


def _toward(p: np.ndarray, q: np.ndarray, d2: np.ndarray, slack: float) -> np.ndarray:
    """Targets for points ``p`` matched to ``q`` (squared distances ``d2``): ``q`` moved back
    towards ``p`` by ``slack`` px (``p`` itself when closer than that), so that the ink terms
    ignore offsets smaller than the medial axis's own (about 0.3 px from a true pen path)."""
    d = np.sqrt(d2)
    keep = np.clip(slack / np.maximum(d, 1e-12), 0.0, 1.0)[:, None]
    return q + keep * (p - q)


def _ink_terms(m: np.ndarray, path: np.ndarray, ink: np.ndarray, s: RefineSettings) -> tuple[np.ndarray, np.ndarray]:
    """Normal matrix and right-hand sides of the two ink terms for the current path."""
    d2 = squared_distances(path, ink)
    c2 = s.robust_px**2
    # path -> ink: each path point to its nearest ink point, weighted by its share of the length
    j = d2.argmin(axis=1)
    dj = d2[np.arange(len(path)), j]
    u = s.on_ink * _length_weights(path) / (1.0 + dj / c2)
    h = (m * u[:, None]).T @ m
    r = (m * u[:, None]).T @ _toward(path, ink[j], dj, s.slack_px)
    # ink -> path: each ink point to its nearest path point
    i = d2.argmin(axis=0)
    di = d2[i, np.arange(len(ink))]
    v = (s.cover / len(ink)) / (1.0 + di / c2)
    mi = m[i]
    h += (mi * v[:, None]).T @ mi
    cover_slack = s.slack_px if s.cover_slack_px is None else s.cover_slack_px
    r += (mi * v[:, None]).T @ _toward(path[i], ink, di, cover_slack)
    return h, r


def _ink_joins(a: np.ndarray, b: np.ndarray, ink: np.ndarray, tol: float = 1.0) -> bool:
    """Whether every point of the segment a-b lies within ``tol`` px of an ink point."""
    k = max(2, int(np.ceil(np.linalg.norm(b - a) / 0.5)) + 1)
    seg = a[None] + np.linspace(0.0, 1.0, k)[:, None] * (b - a)[None]
    return bool(np.all(squared_distances(seg, ink).min(axis=1) <= tol * tol))


def _closure_terms(
    m: np.ndarray, path: np.ndarray, ink: np.ndarray, s: RefineSettings
) -> tuple[np.ndarray, np.ndarray] | None:
    """Normal matrix of the loop-closing term (its target is 0), or None where no loop closes."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    gap = s.closure_gap * arc[-1]
    h = np.zeros((m.shape[1], m.shape[1]))
    r = np.zeros((m.shape[1], 2))
    found = False
    for e, others in ((0, np.flatnonzero(arc >= gap)), (len(path) - 1, np.flatnonzero(arc <= arc[-1] - gap))):
        if len(others) == 0:
            continue
        d = np.linalg.norm(path[others] - path[e], axis=1)
        j = int(others[int(np.argmin(d))])
        if d.min() < s.closure_px and _ink_joins(path[e], path[j], ink):
            # pull the two together to within closure_slack_px (then a 2 px pen closes the loop)
            diff = path[j] - path[e]
            target = diff * min(1.0, s.closure_slack_px / max(float(np.linalg.norm(diff)), 1e-12))
            row = m[j] - m[e]
            h += s.closure * np.outer(row, row)
            r += s.closure * np.outer(row, target)
            found = True
    return (h, r) if found else None


def refine_dmp(
    params: np.ndarray, ink: np.ndarray, cfg: DMPConfig | None = None, settings: RefineSettings = DEFAULT_REFINE
) -> np.ndarray:
    """Refine one predicted DMP so that its path lies on the ink.

    Parameters
    ----------
    params : (55,) array
        The predicted DMP (network pixels; layout of :mod:`handwriting.dmp`); tau is kept.
    ink : (K, 2) array
        The ink's medial-axis points in the same pixels (:func:`handwriting.images.medial_axis_points`
        of the network input). With fewer than 2 points the prediction is returned unchanged.
    cfg : DMPConfig, optional
        The DMP constants (default: the project's; must not scale by the goal).
    settings : RefineSettings

    Returns
    -------
    (55,) float64 array: the refined parameters.

    Raises
    ------
    RefineError
        Wrong shapes, non-finite values, or a DMP convention that is not linear in the parameters.
    """
    cfg = cfg or DMPConfig()
    p = np.asarray(params, dtype=np.float64)
    q = np.asarray(ink, dtype=np.float64).reshape(-1, 2) if np.size(ink) else np.zeros((0, 2))
    if p.shape != (cfg.n_params,) or not np.all(np.isfinite(p)):
        raise RefineError(f"expected {cfg.n_params} finite DMP parameters, got shape {p.shape}")
    if not np.all(np.isfinite(q)):
        raise RefineError("ink points contain NaN or infinite values")
    m = _response(cfg, cfg.n_samples)
    n = cfg.n_basis
    theta0 = _theta(p, n)
    path0 = m @ theta0
    if len(q) < 2 or settings.iterations == 0:
        return p.copy()
    h_fix, r_fix = _fixed_terms(m, path0, theta0, settings)
    theta, path = theta0, path0
    for _ in range(settings.iterations):
        h_ink, r_ink = _ink_terms(m, path, q, settings)
        if settings.closure > 0:
            close = _closure_terms(m, path, q, settings)
            if close is not None:
                h_ink, r_ink = h_ink + close[0], r_ink + close[1]
        theta = np.linalg.solve(h_fix + h_ink, r_fix + r_ink)
        new = m @ theta
        moved = float(np.max(np.abs(new - path)))
        path = new
        if moved < settings.tol_px:
            break
    return _params(theta, float(p[2 * n]), n)


def refine_batch(
    params: np.ndarray, images: np.ndarray, cfg: DMPConfig | None = None, settings: RefineSettings = DEFAULT_REFINE
) -> np.ndarray:
    """:func:`refine_dmp` for each of (N, 55) predictions and their (N, 40, 40) network inputs
    (the ink's medial axis is found in each image). Returns (N, 55) float64."""
    from handwriting.ink import medial_axis_points

    p = np.asarray(params, dtype=np.float64)
    x = np.asarray(images)
    if p.ndim != 2 or x.ndim != 3 or len(p) != len(x):
        raise RefineError(f"expected (N, 55) parameters and (N, H, W) images, got {p.shape} and {x.shape}")
    return (
        np.stack([refine_dmp(pi, medial_axis_points(xi), cfg, settings) for pi, xi in zip(p, x)])
        if len(p)
        else p.copy()
    )
