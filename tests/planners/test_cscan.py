"""planners._cscan (the optional C kernels) gives the Python code's floats, bit for bit.

The Python functions are the reference: each test runs a kernel's call through the compiled
module and through the Python code (``planners._accel.cscan`` set to None) and compares the
bytes - on every call of real plans (all robots, several digits) and on constructed inputs no
plan reaches (nan and inf lanes, queries at and beyond the ends, two-point pieces, Newton's
two-cycles that end in bisection). With ``HANDWRITE_REQUIRE_C=1`` (CI, where a C compiler is
present) a missing extension fails these tests: a skip there would hide a broken build.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from handwriting.digits import digit_trajectory
from planners import _accel, path_speeds, trajectory
from planners.trajectory import TimedPiece, sample_times


def _record(monkeypatch, owner, name: str, calls: list) -> None:
    """Append the arguments of every call of ``owner.name`` (a copy of each array) to ``calls``."""
    real = getattr(owner, name)

    def spy(*args):
        calls.append(tuple(np.array(a) if isinstance(a, np.ndarray) else a for a in args))
        return real(*args)

    monkeypatch.setattr(owner, name, spy)


def _digest(plan) -> str:
    traj = plan.trajectory
    return hashlib.sha256(np.hstack(traj.sample(sample_times(traj.duration, 100.0))).tobytes()).hexdigest()


@pytest.mark.parametrize("digit", [0, 3, 8])
def test_kernels_same_floats_on_real_plans(planner, cscan, both_ways, monkeypatch, digit):
    """Every call of the TOPP-RA rows, static bound and recursions and of time_at (with a jerk) in
    a digit's plan, each replayed through both paths; and the whole plan's joint samples alike
    both ways."""
    stroke = digit_trajectory(digit, np.random.default_rng(digit))
    real = {name: getattr(path_speeds, name) for name in ("_rows", "_controllable", "_forward")}
    time_at = TimedPiece.time_at
    calls: dict[str, list] = {name: [] for name in (*real, "time_at")}
    for name in real:
        _record(monkeypatch, path_speeds, name, calls[name])
    _record(monkeypatch, TimedPiece, "time_at", calls["time_at"])
    monkeypatch.setattr(_accel, "cscan", cscan)
    with_c = _digest(planner.plan([stroke]))
    monkeypatch.setattr(_accel, "cscan", None)
    assert _digest(planner.plan([stroke])) == with_c
    n = {k: len(v) for k, v in calls.items()}  # both plans' calls
    assert n["_rows"] > 4 and n["_forward"] == n["_controllable"] == n["_rows"]
    assert n["time_at"] > 20
    for name, fn in real.items():
        for args in calls[name]:
            both_ways(cscan, fn, *args)
    jerked = [a for a in calls["time_at"] if a[0].sddd is not None]
    assert len(jerked) > 5
    for piece, sq in jerked:
        both_ways(cscan, time_at, piece, sq)
        beyond = np.linspace(piece.s[0] - 1e-3, piece.s[-1] + 1e-3, 257)  # past both ends too
        both_ways(cscan, time_at, piece, beyond)


def _random_rows(rng: np.random.Generator, n: int, m: int) -> tuple[np.ndarray, ...]:
    """Random recursion inputs (r, w (n-1, m), x_max (n,), h2 (n-1,)) with inf, nan, 0, huge and
    negative entries mixed in (r >= 0 or not finite, as in a plan's rows)."""
    r = rng.uniform(0.0, 3.0, (n - 1, m))
    w = rng.normal(0.0, 2.0, (n - 1, m))
    x_max = rng.uniform(0.0, 4.0, n)
    h2 = rng.uniform(0.01, 0.5, n - 1)
    for a, special in (
        (r, [np.inf, np.nan, 0.0, 1.7e308]),  # near overflow
        (w, [0.0, np.inf, -np.inf, np.nan]),
        (x_max, [np.inf, np.nan, -1.0]),
    ):
        flat = a.reshape(-1)
        pick = rng.random(flat.size) < 0.1
        flat[pick] = rng.choice(special, int(pick.sum()))
    return r, w, x_max, h2


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the Python path on inf - inf, overflows
@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize(("n", "m"), [(1, 4), (2, 3), (40, 14), (200, 0)])
def test_recursions_same_floats_on_constructed_rows(cscan, both_ways, seed, n, m):
    """The backward and forward passes on random rows with inf / nan / zero / huge entries, no
    stage (N = 1), one stage and no rows (m = 0)."""
    r, w, x_max, h2 = _random_rows(np.random.default_rng(seed), n, m)
    K = both_ways(cscan, path_speeds._controllable, r, w, x_max, h2)
    both_ways(cscan, path_speeds._forward, r, w, K, h2)
    # upper ends not from the backward pass: negative, nan and inf ones (the clamps' order)
    K = np.random.default_rng(seed).choice([-1.0, 0.0, 0.5, 2.0, np.inf, np.nan], n)
    both_ways(cscan, path_speeds._forward, r, w, K, h2)


class _Derivatives:
    """A stand-in for a path's spline: ``path(grid, 1)``, ``path(grid, 2)`` give fixed arrays."""

    def __init__(self, d1: np.ndarray, dd: np.ndarray):
        self.d = {1: d1, 2: dd}

    def __call__(self, grid: np.ndarray, nu: int) -> np.ndarray:
        return self.d[nu]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the Python path on 0 / 0, inf - inf
@pytest.mark.parametrize("seed", range(24))
def test_rows_same_floats_on_constructed_derivatives(cscan, both_ways, seed):
    """The constraint rows and static bound from random q', q'' with still joints (q' = 0), rows
    without u (q' + h q'' = 0), tiny, nan and inf derivatives, a repeated grid point and zero
    limits; with and without a speed bound. Seeds 16-23: clean, one or two joints (the reach
    of ``x_{i+1} >= 0`` binds more often)."""
    rng = np.random.default_rng(seed)
    clean = seed >= 16
    n_grid, nj = int(rng.integers(1 + 19 * clean, 40)), int(rng.integers(1, 3 if clean else 8))
    grid = np.sort(rng.uniform(0.0, 1.0, n_grid))
    if n_grid > 2:
        grid[1] = grid[2]
    d1, dd = rng.normal(0.0, 1.0, (n_grid, nj)), rng.normal(0.0, 5.0, (n_grid, nj))
    d1 *= rng.choice([1.0, 1e-2], d1.shape)  # slow rows: the reach of x_{i+1} >= 0 binds there
    for a in (d1, dd):
        flat = a.reshape(-1)
        pick = rng.random(flat.size) < (0.0 if clean else 0.15)
        flat[pick] = rng.choice([0.0, 1e-14, np.nan, np.inf, -np.inf], int(pick.sum()))
    if n_grid > 1:  # a row without u at s_1: q'(s_1) + 2 (s_1 - s_0) q''(s_1) = 0
        d1[1, 0] = -2.0 * (grid[1] - grid[0]) * dd[1, 0]
    vl, al = rng.uniform(0.5, 2.0, nj), rng.uniform(1.0, 10.0, nj)
    al[0] = 0.0 if seed % 2 and not clean else al[0]
    path = _Derivatives(d1, dd)
    for bound in (None, path_speeds.constant_bound(rng.uniform(0.1, 1.0, n_grid))):
        both_ways(cscan, path_speeds._rows, path, grid, vl, al, bound)


def test_forward_zero_step_raises_as_python(cscan, monkeypatch):
    """A zero grid step: Python's float division raises ZeroDivisionError; so does the C pass."""
    r, w, x_max, h2 = _random_rows(np.random.default_rng(0), 6, 2)
    h2[2] = 0.0
    K = path_speeds._controllable(r, w, x_max, h2)
    for c in (cscan, None):
        monkeypatch.setattr(_accel, "cscan", c)
        with pytest.raises(ZeroDivisionError):
            path_speeds._forward(r, w, K, h2)


def _random_piece(rng: np.random.Generator, n: int) -> TimedPiece:
    """A jerk law of n grid points (not a planner's: random slopes, rests and stalls)."""
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.01, 0.2, n - 1))])
    s = np.concatenate([[0.0], np.cumsum(rng.uniform(0.0, 0.05, n - 1) * (rng.random(n - 1) > 0.1))])
    sd = rng.uniform(0.0, 0.5, n) * (rng.random(n) > 0.2)
    sd[0] = sd[-1] = 0.0
    sdd = rng.normal(0.0, 2.0, n - 1)
    sddd = rng.normal(0.0, 20.0, n - 1)
    return TimedPiece(0.0, t, s, sd, sdd, None, True, sddd)  # type: ignore[arg-type]  # time_at reads no path


def _queries(rng: np.random.Generator, piece: TimedPiece) -> np.ndarray:
    """Queries inside and beyond the piece, at its knots (d = 0), its end, and nan / inf / -0.0."""
    inside = rng.uniform(piece.s[0] - 0.01, piece.s[-1] + 0.01, 64)
    special = [np.nan, np.inf, -np.inf, -0.0, 0.0, piece.s[-1], np.nextafter(piece.s[-1], -1.0)]
    return np.concatenate([inside, piece.s, special])


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")  # the Python path's nan lanes
@pytest.mark.parametrize("rounds", [0, 2, 8])  # fewer Newton rounds: more lanes left to bisection
@pytest.mark.parametrize("seed", range(40))
def test_time_at_same_floats_on_constructed_laws(cscan, both_ways, monkeypatch, seed, rounds):
    """Random jerk laws of 2-30 grid points (stalls: zero-length intervals and sd = 0 knots),
    queried inside, at the knots, past the ends and at nan / inf; some with nan / inf
    coefficients, some with a nan or an unsorted stretch in ``s`` (NumPy's search order)."""
    monkeypatch.setattr(trajectory, "_NEWTON_ROUNDS", rounds)
    rng = np.random.default_rng(seed)
    piece = _random_piece(rng, 2 if seed < 8 else int(rng.integers(3, 31)))
    if seed % 5 == 4:
        for a in (piece.sd, piece.sdd, piece.sddd):
            a[rng.integers(0, len(a))] = rng.choice([np.nan, np.inf, -np.inf])
    sq = _queries(rng, piece)
    if seed % 5 == 3 and len(piece.s) > 3:
        inner = piece.s[1:-1]
        inner[rng.integers(0, len(inner))] = np.nan
        inner[: len(inner) // 2] = inner[: len(inner) // 2][::-1].copy()
    both_ways(cscan, piece.time_at, sq)
    both_ways(cscan, piece.time_at, sq[::-1])  # unsorted, and a strided view
    both_ways(cscan, piece.time_at, np.array([]))


def _cycling_piece() -> TimedPiece:
    """tests/planners/test_exact_rewrites.py's constructed law with its three lanes: A plain
    Newton, B (sd = 1e-15) and C (-tau^3 + 2 tau - 2) cycling between tau = 0 and 1 (C then
    bisected)."""
    t, s = np.array([0.0, 2.0, 3.0, 5.0]), np.array([0.0, 1.0, 2.0, 5.0])
    sd, sdd, sddd = np.array([1.0, 1e-15, 2.0, 0.0]), np.array([0.0, -1.0, 0.0]), np.array([2.4, 1.8, -6.0])
    return TimedPiece(0.0, t, s, sd, sdd, None, True, sddd)  # type: ignore[arg-type]  # time_at reads no path


@pytest.mark.parametrize("rounds", [0, 1, 3, 4, 7, 8, 9])
def test_time_at_two_cycle_and_bisection_same_floats(cscan, both_ways, monkeypatch, rounds):
    """Newton's stop on a two-cycle at both parities of the rounds left (the round count moved),
    and the bisection of the lanes it leaves (lane C)."""
    monkeypatch.setattr(trajectory, "_NEWTON_ROUNDS", rounds)
    piece = _cycling_piece()
    sq = np.array([0.5, 1.0 + 1e-15, 4.0])
    out = both_ways(cscan, piece.time_at, sq)
    # lane C's cubic is below zero on all of [0, h = 2]: bisected towards h, away from 0 and 1
    assert 1.99 < out[2] - piece.t[2] < 2.0


def test_bad_arguments_raise(cscan):
    """Wrong dtype, shape or a read-only output: errors, not wrong floats."""
    a = np.zeros(4)
    with pytest.raises(TypeError):
        cscan.forward(np.zeros((3, 2), np.float32), np.zeros((3, 2)), a, np.ones(3), np.empty(4))
    with pytest.raises(ValueError):
        cscan.controllable(np.zeros((3, 2)), np.zeros((3, 2)), a, np.ones(2), np.empty(4))
    with pytest.raises((ValueError, BufferError)):
        cscan.controllable(np.zeros((3, 4))[:, ::2], np.zeros((3, 2)), a, np.ones(3), np.empty(4))
    ro = np.empty(4)
    ro.flags.writeable = False
    with pytest.raises((ValueError, BufferError)):
        cscan.controllable(np.zeros((3, 2)), np.zeros((3, 2)), a, np.ones(3), ro)
    with pytest.raises(TypeError):
        cscan.time_at(a, a, a, a[:3], a[:3], a)
    with pytest.raises(ValueError):  # r (N-1, 2n) given as (N-1, n)
        cscan.rows(np.zeros((4, 2)), np.zeros((4, 2)), a, np.ones(2), np.ones(2), np.empty((3, 2)), np.empty((3, 2)), a)
