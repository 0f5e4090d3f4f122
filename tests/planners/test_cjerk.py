"""planners._cjerk (the dense jerk check's optional C kernel) gives the Python code's floats, bit for bit.

``planners.dense_check.check_ratios`` (NumPy) is the reference: each test runs a check through the
compiled module and through the Python code (``planners._accel.cjerk`` set to None) and compares
the bytes of every field - on every ``jerk_check`` call of real plans (all robots, several
digits, with and without a tip speed limit) and on constructed pieces no plan makes (two grid
points, no path jerk, nan and inf in the law or the limits, unsorted knots, ties in the maxima,
sample times beyond the piece). With ``HANDWRITE_REQUIRE_C=1`` (CI, where a C compiler is
present) a missing extension fails these tests: a skip there would hide a broken build.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from handwriting.digits import digit_trajectory
from planners import _accel, dense_check, retime
from planners._spline import breakpoints, coefficients
from planners.trajectory import TimedPiece

_CHECK_FIELDS = ("rv", "ra", "rj", "law_dominated", "s", "sd", "stretch")
_RATIO_FIELDS = ("s", "sd", "rv", "ra", "rj", "rj_worst", "law_dominated", "vel")


@pytest.mark.parametrize("digit", [0, 3, 8])
def test_jerk_check_same_on_real_plans(planner, cjerk, both_ways, monkeypatch, digit):
    """Every dense check of a digit's plan (and, for digit 3, of its plan under a tip speed limit:
    Drake's tip gain on the kernel's velocities), replayed through both paths: every field."""
    calls: list[tuple] = []
    real = retime.jerk_check

    def spy(*args):
        calls.append(args)
        return real(*args)

    monkeypatch.setattr(retime, "jerk_check", spy)
    monkeypatch.setattr(_accel, "cjerk", cjerk)
    stroke = digit_trajectory(digit, np.random.default_rng(digit))
    planner.plan([stroke])
    n_plain = len(calls)
    if digit == 3:
        planner.plan([stroke], tip_speed_limit=0.05)
    assert n_plain >= 4 and (digit != 3 or len(calls) > n_plain)
    assert any(args[5] is not None and args[6] is not None for args in calls) == (digit == 3)
    for args in calls:
        both_ways(cjerk, real, *args, fields=_CHECK_FIELDS)


def test_spline_arrays_are_scipys():
    """planners._spline reads SciPy's own arrays: ``path.x`` and ``path.c`` themselves."""
    path = _spline(np.random.default_rng(0), 5, 7)
    assert breakpoints(path) is path.x and coefficients(path) is path.c


def _spline(rng: np.random.Generator, k: int, n: int, length: float = 0.3) -> CubicSpline:
    """A not-a-knot spline through k random waypoints of n joints over [0, length]."""
    x = np.concatenate([[0.0], np.sort(rng.uniform(0.0, length, k - 2)), [length]])
    return CubicSpline(x, rng.normal(0.0, 0.5, (k, n)))


def _law(rng: np.random.Generator, n_grid: int, length: float, jerk: bool) -> TimedPiece:
    """A random rest-to-rest law of n_grid points over [0, length] (not a planner's: random
    accelerations and jerks, one stall)."""
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.005, 0.05, n_grid - 1))])
    s = np.linspace(0.0, length, n_grid)
    if n_grid > 3:
        s[1] = s[2]  # a stall: a zero-length interval
    sd = rng.uniform(0.0, 2.0, n_grid)
    sd[0] = sd[-1] = 0.0
    sdd = rng.normal(0.0, 20.0, n_grid - 1)
    sddd = rng.normal(0.0, 500.0, n_grid - 1) if jerk else None
    return TimedPiece(0.0, t, s, sd, sdd, None, True, sddd)  # type: ignore[arg-type]  # path set below


def _piece(seed: int, n_grid: int, jerk: bool = True, k: int = 6, n: int = 7) -> TimedPiece:
    rng = np.random.default_rng(seed)
    law = _law(rng, n_grid, 0.3, jerk)
    return TimedPiece(law.t0, law.t, law.s, law.sd, law.sdd, _spline(rng, k, n), True, law.sddd)


def _limits(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.linspace(1.0, 2.0, n), np.linspace(5.0, 8.0, n), np.linspace(50.0, 80.0, n)


def _check_both(both_ways, cjerk, piece: TimedPiece, limits=None, tip=None, rate: float = 2000.0) -> None:
    """jerk_check of ``piece`` both ways (tip: None, or a tip speed limit with sd as the tip
    speed), every field; and the ratios at random times inside and beyond the piece."""
    v, a, j = _limits(piece.path.c.shape[2]) if limits is None else limits
    both_ways(cjerk, dense_check.jerk_check, piece, v, a, j, rate, tip, None, 1.001, fields=_CHECK_FIELDS)
    rng = np.random.default_rng(len(piece.t))
    x, span = piece.path.x, piece.path.x[-1] - piece.path.x[0]
    near = piece.time_at(np.concatenate([x - 5e-9 * span, x + 5e-9 * span]))  # q''' just off its jumps
    tl = np.concatenate([rng.uniform(-0.1, piece.duration + 0.1, 50), near, [np.nan, np.inf, -np.inf, -0.0]])
    for with_vel in (False, True):
        both_ways(cjerk, _ratios, piece, tl, v, a, j, with_vel, fields=_RATIO_FIELDS)


def _ratios(piece, tl, v, a, j, with_vel):
    fn = dense_check.check_ratios if _accel.cjerk is None else dense_check.check_ratios_c
    return fn(piece, tl, v, a, j, with_vel)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("jerk", [True, False])
@pytest.mark.parametrize("n_grid", [2, 3, 40])
def test_constructed_pieces_same(cjerk, both_ways, seed, jerk, n_grid):
    """Random laws of 2, 3 and 40 grid points, with a path jerk and without (sddd None: TOPP-RA's
    law), on splines of 2 to 9 waypoints, with and without a tip speed limit."""
    piece = _piece(seed, n_grid, jerk, k=2 + 7 * (seed % 2) if seed < 2 else 5)
    _check_both(both_ways, cjerk, piece)
    _check_both(both_ways, cjerk, piece, tip=0.3)


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning", "ignore:divide by zero:RuntimeWarning")
@pytest.mark.parametrize("field", ["sd", "sdd", "sddd", "s", "t"])
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_nan_and_inf_in_a_law_same(cjerk, both_ways, field, value):
    """One nan or inf knot of the law (in t: knots out of order, NumPy's search order then)."""
    piece = _piece(7, 30)
    getattr(piece, field)[11] = value
    if field == "t":
        piece.t[5:9] = piece.t[5:9][::-1].copy()
    _check_both(both_ways, cjerk, piece, rate=500.0)


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning", "ignore:divide by zero:RuntimeWarning")
def test_odd_limits_same(cjerk, both_ways):
    """Zero, negative, inf and nan limits: the jerk ratio's four divisions, not one."""
    piece = _piece(3, 25)
    v, a, j = _limits(7)
    for bad, at in itertools.product((0.0, -3.0, np.inf, np.nan), (2, 6)):  # 6: the last joint's -0.0 ratio
        for lim in (v, a, j):
            odd = lim.copy()
            odd[at] = bad
            limits = tuple(odd if x is lim else x for x in (v, a, j))
            _check_both(both_ways, cjerk, piece, limits=limits, tip=0.5, rate=500.0)
    _check_both(both_ways, cjerk, piece, limits=(v, a, -j), rate=500.0)  # every joint's: the largest of four


def test_ties_same(cjerk, both_ways):
    """Equal joints (the same spline column and limits: the first joint with the largest jerk),
    a constant path jerk (the four one-sided jerks equal: the first side), a zero jerk law."""
    piece = _piece(5, 20, k=5, n=3)
    y = piece.path(piece.path.x)
    twins = CubicSpline(piece.path.x, np.hstack([y, y]))
    v, a, j = (np.tile(lim, 2) for lim in _limits(3))
    tied = TimedPiece(0.0, piece.t, piece.s, piece.sd, piece.sdd, twins, True, np.full(19, 7.0))
    _check_both(both_ways, cjerk, tied, limits=(v, a, j))
    flat = TimedPiece(0.0, piece.t, piece.s, np.zeros(20), np.zeros(19), twins, True, np.zeros(19))
    _check_both(both_ways, cjerk, flat, limits=(v, a, j))


def test_zero_length_end_interval_same(cjerk, both_ways):
    """The law's last interval of zero duration: times past the end find it from the left on the
    unclipped times (the clipped end time would find the one before)."""
    piece = _piece(4, 15)
    piece.t[-1] = piece.t[-2]
    piece.sddd[-2] = 1e12  # the interval before: a jerk that would show
    _check_both(both_ways, cjerk, piece)


def _tied_piece(n: int) -> TimedPiece:
    """Two joints (and n - 2 at rest), one sample at knot 1 (s = 0, sd = 1, sddd 0 right and -6
    left of it) where all jerk ratios are 3: joint 0 has q' = 1, q''' = 3 (its four sides 3 + 0,
    3 - 6, 3 + 0, 3 - 6: the shape dominates the first, the law the second), joint 1 q' = 0.5
    and q''' = 0 (the law dominates its largest side)."""
    path = CubicSpline([0.0, 1.0], np.zeros((2, n)))
    path.c[:, 0, 0] = [0.5, 0.0, 1.0, 0.0]
    path.c[:, 0, 1] = [0.0, 0.0, 0.5, 0.0]
    t, s, sd = np.array([0.0, 0.1, 0.2]), np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
    return TimedPiece(0.0, t, s, sd, np.zeros(2), path, True, np.array([-6.0, 0.0]))


def _tie_limits(n: int, exact: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit limits of n joints; ``exact``: the last joint's j_max inf (the kernel then takes the
    maxima with NumPy's nan rules and four jerk divisions, its path for such limits and for nan)."""
    ones = np.ones(n)
    return ones, ones, np.where(np.arange(n) == n - 1, np.inf, 1.0) if exact else ones


@pytest.mark.parametrize("exact", [False, True])
def test_tied_worst_jerk_same(cjerk, both_ways, exact):
    """Ties between joints and between the four sides with different dominant parts: the first
    joint and its first side (np.argmax), so the shape dominates (the last would say the law)."""
    piece = _tied_piece(3 if exact else 2)
    limits = _tie_limits(piece.path.c.shape[2], exact)
    tl = np.array([0.1])
    for with_vel in (False, True):
        compiled = both_ways(cjerk, _ratios, piece, tl, *limits, with_vel, fields=_RATIO_FIELDS)
        assert compiled.rj_worst == 3.0 and not compiled.law_dominated
    _check_both(both_ways, cjerk, piece, limits=limits)


@pytest.mark.parametrize("exact", [False, True])
def test_tie_across_samples_same(cjerk, both_ways, exact):
    """One joint (q' = 1, q''' = 3 at s = 0; and one at rest) and two samples whose jerk ratio is
    3: at t = 0 the shape part (sd = 1, no path jerk), at knot 1 the law part (sd = 0, sddd = 3
    right of it): the first sample's (np.argmax), in either order."""
    path = CubicSpline([0.0, 1.0], np.zeros((2, 2)))
    path.c[:, 0, 0] = [0.5, 0.0, 1.0, 0.0]
    t, s, sd = np.array([0.0, 0.1, 0.2, 0.3]), np.array([0.0, 0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0, 0.0])
    piece = TimedPiece(0.0, t, s, sd, np.zeros(3), path, True, np.array([0.0, 3.0, 0.0]))
    limits = _tie_limits(2, exact)
    for tl, dominated in ((np.array([0.0, 0.1]), False), (np.array([0.1, 0.0]), True)):
        compiled = both_ways(cjerk, _ratios, piece, tl, *limits, False, fields=_RATIO_FIELDS)
        assert compiled.rj_worst == 3.0 and compiled.law_dominated == dominated


def test_signed_zeros_same(cjerk, both_ways):
    """-0.0 where NumPy keeps it: a law knot s = -0.0 reached with a negative speed (clip keeps
    x = -0.0 against a bound of 0.0) and a joint whose spline coefficients are -0.0 at the start
    (q' = 0.0 + -0.0 is 0.0, and so is its velocity)."""
    piece = _piece(9, 12)
    piece.s[1], piece.sd[1] = -0.0, -1.0
    piece.path.c[:, 0, 0] = -0.0
    _check_both(both_ways, cjerk, piece, tip=0.5)


def test_bad_arguments_raise(cjerk):
    """Wrong sizes and dtypes: ValueError / TypeError, never a wrong read."""
    tl, t = np.linspace(0.0, 1.0, 5), np.linspace(0.0, 1.0, 4)
    out = np.empty((5, 5))
    with pytest.raises(ValueError, match="law"):
        cjerk.law(tl, t, t, t, t, None, out)  # sdd of N, not N - 1
    with pytest.raises(TypeError, match="float64"):
        cjerk.law(tl.astype(np.float32), t, t, t, t[:3], None, out)
    with pytest.raises(TypeError):
        cjerk.law(tl, t, t, t, t[:3], None)
    x, c = np.linspace(0.0, 1.0, 3), np.zeros((4, 2, 2))
    with pytest.raises(ValueError, match="ratios"):
        cjerk.ratios(x, c, out, np.empty(5), np.empty((3, 3)), np.empty((3, 5)), None)  # 3 joints, c has 2
