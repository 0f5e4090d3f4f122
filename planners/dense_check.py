"""The dense check of a jerk-limited piece (:func:`jerk_check`): velocity, acceleration and jerk
ratios at a check rate, at the time law's knots and where the spline's breakpoints are passed,
and the time stretch each sample needs. The ratios come from the compiled kernel
(``planners._cjerk``, :func:`check_ratios_c`) where it was built, else from NumPy
(:func:`check_ratios`, its reference: the same floats, tests/planners/test_cjerk.py). Used by
:mod:`planners.retime`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planners import _accel
from planners._np import clip
from planners._spline import breakpoints, coefficients, d3_sides_by_joint, d12_by_joint
from planners.path_speeds import TipGain
from planners.trajectory import TimedPiece

__all__ = ["Check", "Ratios", "check_ratios", "check_ratios_c", "jerk_check"]


@dataclass(frozen=True, eq=False)
class Check:
    """A jerk-limited piece's dense check: the largest ratios (velocity with the tip speed,
    acceleration, jerk), whether the worst jerk is mostly the time law's ``q' sddd`` term, and
    per sample: path coordinate, path speed and the time stretch it needs to bring every ratio
    to the target (> 1 where one is passed: max(rv / target, sqrt(ra / target), cbrt(rj / target)))."""

    rv: float
    ra: float
    rj: float
    law_dominated: bool
    s: np.ndarray
    sd: np.ndarray
    stretch: np.ndarray


@dataclass(frozen=True, eq=False)
class Ratios:
    """The limit ratios of a dense check (:func:`check_ratios`) per sample (m,): path coordinate,
    path speed, velocity ratio (the joints', without the tip speed), acceleration and jerk
    ratio; the largest jerk ratio and whether the time law's ``q' sddd`` term dominates it; the
    joint velocities (m, n) where asked for (the tip speed's input), else None."""

    s: np.ndarray
    sd: np.ndarray
    rv: np.ndarray
    ra: np.ndarray
    rj: np.ndarray
    rj_worst: float
    law_dominated: bool
    vel: np.ndarray | None


def jerk_check(
    piece: TimedPiece,
    v_max,
    a_max,
    j_max,
    rate_hz: float,
    tip_speed_limit: float | None,
    tip_gain: TipGain | None,
    target: float,
) -> Check:
    """Check a piece at ``rate_hz``, at the law's knots and where the spline's breakpoints are
    passed (see :class:`Check`). The jerk jumps there (the path jerk ``sddd`` at the knots, the
    spline's third derivative at the breakpoints): both one-sided values are taken, the law and
    the lower derivatives (continuous) evaluated once. The ratios come from the compiled kernel
    (:func:`check_ratios_c`) where it was built, else from :func:`check_ratios` (the same
    floats); the tip speed (Drake's ``tip_gain``) and the stretch are NumPy's either way."""
    n = max(int(math.ceil(piece.duration * rate_hz)) + 1, 2)
    tl = np.concatenate([np.linspace(0.0, piece.duration, n), piece.t, piece.time_at(breakpoints(piece.path))])
    with_vel = tip_speed_limit is not None and tip_gain is not None
    ratios = check_ratios if _accel.cjerk is None else check_ratios_c
    r = ratios(piece, tl, v_max, a_max, j_max, with_vel)
    rv = r.rv
    if tip_speed_limit is not None:
        tip = r.sd if tip_gain is None or r.vel is None else tip_gain(piece.path(r.s), r.vel)
        rv = np.maximum(rv, tip / tip_speed_limit)
    stretch = np.maximum(np.maximum(rv / target, np.sqrt(r.ra / target)), np.cbrt(r.rj / target))
    return Check(float(rv.max()), float(r.ra.max()), r.rj_worst, r.law_dominated, r.s, r.sd, stretch)


def check_ratios(piece: TimedPiece, tl: np.ndarray, v_max, a_max, j_max, with_vel: bool) -> Ratios:
    """The limit ratios of ``piece`` at local times ``tl`` (m,) (see :class:`Ratios`), in NumPy:
    the reference of the compiled :func:`check_ratios_c`. The path's derivatives are (n, m)
    arrays (:mod:`planners._spline`: SciPy's floats), so the joint reductions run along rows."""
    s, sd, sdd, sddd = piece.law(tl)
    i_left = clip(np.searchsorted(piece.t, tl, side="left") - 1, 0, len(piece.sdd) - 1)
    sddd_left = piece.sddd[i_left] if piece.sddd is not None else np.zeros(len(tl))
    path = piece.path
    d1, d2 = d12_by_joint(path, s)  # (n, len(tl))
    d3_sides = d3_sides_by_joint(path, s)
    vel = d1 * sd
    rv = (np.abs(vel) / np.reshape(v_max, (-1, 1))).max(axis=0)
    ra = (np.abs(d2 * (sd * sd) + d1 * sdd) / np.reshape(a_max, (-1, 1))).max(axis=0)
    centre = 3.0 * d2 * (sd * sdd)
    sd3 = sd**3
    # The four one-sided jerks (q''' side x sddd side), each as its path-shape part
    # q''' sd^3 + 3 q'' sd sdd and its time-law part q' sddd: r4[2 a + b] of shapes[a], laws[b].
    shapes = [d3 * sd3 + centre for d3 in d3_sides]
    laws = [d1 * jj for jj in (sddd, sddd_left)]
    r4 = np.empty((4, *d1.shape))  # (4, n, len(tl))
    for m in range(4):
        np.add(shapes[m // 2], laws[m % 2], out=r4[m])
    np.abs(r4, out=r4)
    r4 /= np.reshape(j_max, (-1, 1))
    rj_all = r4.max(axis=0)
    # The first largest jerk in (sample, joint) order, as on (len(tl), n) arrays.
    i, j = np.unravel_index(int(np.argmax(rj_all.T)), rj_all.T.shape)
    m = int(np.argmax(r4[:, j, i]))  # the first side with the largest jerk
    shape, law_part = shapes[m // 2], laws[m % 2]
    dominated = bool(abs(law_part[j, i]) >= abs(shape[j, i]))
    tip_vel = np.ascontiguousarray(vel.T) if with_vel else None  # rows as before: J @ row
    return Ratios(s, sd, rv, ra, rj_all.max(axis=0), float(rj_all[j, i]), dominated, tip_vel)


def check_ratios_c(piece: TimedPiece, tl: np.ndarray, v_max, a_max, j_max, with_vel: bool) -> Ratios:
    """:func:`check_ratios` by ``planners._cjerk`` (the same floats): the law at ``tl``, then
    (after NumPy's ``sd ** 3``) the derivatives, ratios and the worst jerk in one pass."""
    cjerk = _accel.cjerk
    assert cjerk is not None
    c = coefficients(piece.path)
    m, n = len(tl), c.shape[2]
    law = np.empty((5, m))  # s, sd, sdd, sddd, sddd of the interval left of each time
    cjerk.law(tl, piece.t, piece.s, piece.sd, piece.sdd, piece.sddd, law)
    limits = np.empty((3, n))
    limits[0], limits[1], limits[2] = v_max, a_max, j_max
    out = np.empty((3, m))  # rv, ra, rj
    vel = np.empty((m, n)) if with_vel else None
    worst, dominated = cjerk.ratios(breakpoints(piece.path), c, law, law[1] ** 3, limits, out, vel)
    return Ratios(law[0], law[1], out[0], out[1], out[2], worst, dominated, vel)
