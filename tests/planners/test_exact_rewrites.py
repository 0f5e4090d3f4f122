"""The speed rewrites of issue 13 give the same floats, bit for bit, as the code they replaced.

Each reference below is the replaced code, verbatim; the tests run it beside the new code on
the calls a real plan makes (every robot, random strokes) and compare the bytes. Run on the same
machine as the new code, a reference holds where a stored digest would not (another LAPACK or
SIMD path changes both alike). It guards a rewrite only: when its function is changed on
purpose (other numbers), delete the reference and its test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planners import _accel, dense_check, path_speeds, retime, trajectory
from planners._np import clip, solve1
from planners._spline import d3_sides_by_joint, d12_by_joint
from planners.ik import JointPathSolver
from planners.jerk import CubicLaw, _law_at, spline_d3_sides
from planners.path_speeds import TipGain
from planners.trajectory import TimedPiece


def _time_at_before(self: TimedPiece, s_query: np.ndarray) -> np.ndarray:
    """TimedPiece.time_at before issue 13 (np.clip; np.all, np.errstate and 0.5 * sdd per round)."""
    sq = np.clip(np.asarray(s_query, float), self.s[0], self.s[-1])
    i = np.clip(np.searchsorted(self.s, sq, side="right") - 1, 0, len(self.sdd) - 1)
    d = sq - self.s[i]
    if self.sddd is not None:
        h = np.diff(self.t)[i]
        sd, sdd, sddd = self.sd[i], self.sdd[i], self.sddd[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            den = sd + np.sqrt(np.maximum(sd * sd + 2.0 * sdd * d, 0.0))
            tau = np.clip(np.where(den > 0, 2.0 * d / den, 0.5 * h), 0.0, h)
        tol = 1e-14 * (np.abs(np.diff(self.s))[i] + 1e-300)

        def cubic(x, k=slice(None)):
            return x * (sd[k] + x * (0.5 * sdd[k] + x * sddd[k] / 6.0)) - d[k]

        end = sq >= self.s[-1]
        tau[end] = h[end]
        end |= d <= 0.0
        tau[d <= 0.0] = 0.0
        for _ in range(8):
            f = cubic(tau)
            if np.all(np.abs(f) <= tol):
                break
            g = sd + tau * (sdd + 0.5 * sddd * tau)
            with np.errstate(divide="ignore", invalid="ignore"):
                nt = tau - f / g
            tau = np.where(np.isfinite(nt) & ~end, np.clip(nt, 0.0, h), tau)
        left = np.flatnonzero((np.abs(cubic(tau)) > tol) & ~end)
        if len(left):
            lo, hi = np.zeros(len(left)), h[left]
            mid = 0.5 * (lo + hi)
            for _ in range(48):
                f = cubic(mid, left)
                if np.all(np.abs(f) <= tol[left]):
                    break
                lo, hi = np.where(f < 0, mid, lo), np.where(f < 0, hi, mid)
                mid = 0.5 * (lo + hi)
            tau[left] = mid
        return self.t[i] + np.where(d > 0.0, tau, 0.0)
    root = np.sqrt(np.maximum(self.sd[i] ** 2 + 2.0 * self.sdd[i] * d, 0.0))
    den = self.sd[i] + root
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(den > 0, 2.0 * d / den, 0.0)
    return self.t[i] + tau


def _newton_before(self: JointPathSolver, q, target, max_iter):
    """JointPathSolver._newton before issue 13 (np.linalg.solve; e.min() and e.max())."""
    from pydrake.multibody.tree import JacobianWrtVariable

    tol = self.settings.tol_m
    for _ in range(max_iter + 1):
        e = target - self._fk2(q)
        if -tol < e.min() and e.max() < tol:
            return q, e, True
        if _ == max_iter:
            break
        J = self.plant.CalcJacobianTranslationalVelocity(
            self._ctx, JacobianWrtVariable.kQDot, self._tip, self._p_T, self._world, self._world
        )
        q = np.minimum(np.maximum(q + J.T @ np.linalg.solve(J @ J.T + self._lam2, e), self._lo), self._hi)
    return q, e, False


def _filter_law_before(t, s, sd, sdd, w) -> CubicLaw:
    """jerk.filter_law before issue 13 (the law at its four sets of times in four calls)."""
    t, s, sd, sdd = (np.asarray(x, float) for x in (t, s, sd, sdd))
    h = np.diff(t)
    r = s[:-1] - s[0]
    cum = np.r_[0.0, np.cumsum(h * (r + h * (0.5 * sd[:-1] + sdd * h / 6.0)))]
    u = np.unique(np.r_[t, t + w])
    u = u[np.r_[True, np.diff(u) > 1e-12]]
    u[-1] = t[-1] + w
    p1, v1, a1, i1 = _law_at(t, s, sd, sdd, cum, u)
    p0, v0, a0, i0 = _law_at(t, s, sd, sdd, cum, u - w)
    mid = 0.5 * (u[:-1] + u[1:])
    am1 = _law_at(t, s, sd, sdd, cum, mid)[2]
    am0 = _law_at(t, s, sd, sdd, cum, mid - w)[2]
    f = s[0] + (i1 - i0) / w
    f[0], f[-1] = s[0], s[-1]
    fd = np.maximum((p1 - p0) / w, 0.0)
    fd[0] = fd[-1] = 0.0
    fdd = (v1 - v0) / w
    fdd[0] = 0.0
    return CubicLaw(t=u, s=f, sd=fd, sdd=fdd[:-1], sddd=(am1 - am0) / w)


def _static_bound_before(r, w, h2):
    """path_speeds._static_bound before issue 13 (every ordered pair of rows)."""
    fin = np.isfinite(r)
    rr = np.where(fin, r, 0.0)
    ww = np.where(fin, w, 0.0)
    slope = ww[:, None, :] - ww[:, :, None]
    both = fin[:, :, None] & fin[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        pair = np.where(both & (slope > 0.0), (rr[:, :, None] + rr[:, None, :]) / slope, np.inf)
        c = ww - 1.0 / h2[:, None]
        reach = np.where(fin & (c > 0.0), rr / c, np.inf)
    return np.minimum(pair.min(axis=(1, 2)), reach.min(axis=1))


def _jerk_check_before(
    piece: TimedPiece,
    v_max,
    a_max,
    j_max,
    rate_hz: float,
    tip_speed_limit: float | None,
    tip_gain: TipGain | None,
    target: float,
) -> dense_check.Check:
    """planners.dense_check.jerk_check (then retime._jerk_check) before P2 of issue 13 ((len(tl), n)
    arrays from four CubicSpline calls)."""
    n = max(int(math.ceil(piece.duration * rate_hz)) + 1, 2)
    tl = np.concatenate([np.linspace(0.0, piece.duration, n), piece.t, piece.time_at(piece.path.x)])
    s, sd, sdd, sddd = piece.law(tl)
    i_left = clip(np.searchsorted(piece.t, tl, side="left") - 1, 0, len(piece.sdd) - 1)
    sddd_left = piece.sddd[i_left] if piece.sddd is not None else np.zeros(len(tl))
    path = piece.path
    d1, d2 = path(s, 1), path(s, 2)
    d3_sides = spline_d3_sides(path, s)
    rv = np.max(np.abs(d1 * sd[:, None]) / v_max, axis=1)
    ra = np.max(np.abs(d2 * (sd * sd)[:, None] + d1 * sdd[:, None]) / a_max, axis=1)
    if tip_speed_limit is not None:
        tip = sd if tip_gain is None else tip_gain(path(s), d1 * sd[:, None])
        rv = np.maximum(rv, tip / tip_speed_limit)
    centre = 3.0 * d2 * (sd * sdd)[:, None]
    sd3 = (sd**3)[:, None]
    # The four one-sided jerks (q''' side x sddd side), each as its path-shape part
    # q''' sd^3 + 3 q'' sd sdd and its time-law part q' sddd: r4[2 a + b] of shapes[a], laws[b].
    shapes = [d3 * sd3 + centre for d3 in d3_sides]
    laws = [d1 * jj[:, None] for jj in (sddd, sddd_left)]
    r4 = np.empty((4, *d1.shape))  # (4, len(tl), n)
    for m in range(4):
        np.add(shapes[m // 2], laws[m % 2], out=r4[m])
    np.abs(r4, out=r4)
    r4 /= j_max
    rj_all = r4.max(axis=0)
    k = np.unravel_index(int(np.argmax(rj_all)), rj_all.shape)
    m = int(np.argmax(r4[:, k[0], k[1]]))  # the first side with the largest jerk
    shape, law_part = shapes[m // 2], laws[m % 2]
    rj = rj_all.max(axis=1)
    stretch = np.maximum(np.maximum(rv / target, np.sqrt(ra / target)), np.cbrt(rj / target))
    return dense_check.Check(
        float(rv.max()), float(ra.max()), float(rj_all[k]), bool(abs(law_part[k]) >= abs(shape[k])), s, sd, stretch
    )


def _spy(monkeypatch, module, name: str) -> list[tuple[tuple, object]]:
    """Record every call of ``module.name`` (its arguments and result) from now on."""
    calls: list[tuple[tuple, object]] = []
    real = getattr(module, name)

    def spy(*args):
        out = real(*args)
        calls.append((args, out))
        return out

    monkeypatch.setattr(module, name, spy)
    return calls


def _same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def test_time_at_same_floats_on_a_plans_calls(planner, make_random_plan, monkeypatch):
    """Every time_at call of two plans (jerk-limited and jerk-free; the dense checks' laws, the
    waypoint times, the final check's breakpoint times) against the replaced code."""
    calls: list[tuple[TimedPiece, np.ndarray, np.ndarray]] = []
    new = TimedPiece.time_at

    def spy(self, s_query):
        out = new(self, s_query)
        calls.append((self, np.array(s_query, float), out))
        return out

    monkeypatch.setattr(trajectory.TimedPiece, "time_at", spy)
    pen_plan = make_random_plan(planner, np.random.default_rng(13))
    for jerk_limit in (True, False):
        planner.plan_pen_plan(pen_plan, jerk_limit=jerk_limit)
    assert len(calls) > 10
    assert any(p.sddd is not None for p, _, _ in calls) and any(p.sddd is None for p, _, _ in calls)
    for piece, sq, out in calls:
        assert _same(out, _time_at_before(piece, sq))
        dense = np.linspace(piece.s[0] - 1e-3, piece.s[-1] + 1e-3, 257)  # outside the piece too
        assert _same(new(piece, dense), _time_at_before(piece, dense))


def _cycling_piece(sddd_a: float, sdd_a: float, lane_c: bool) -> TimedPiece:
    """A constructed jerk law (not a planner's), an interval a lane: lane A (h = 2 s) is plain
    Newton; lane B (h = 1 s, sd = 1e-15, d = 1e-15) cycles between tau = 1 (failing the
    tolerance, its step clipped to 0) and tau = 0 (within it: |d| <= 1e-14, its step clipped
    to 1); lane C (``lane_c``: -tau^3 + 2 tau - 2) cycles between 1 and 0, both failing it."""
    t, s = np.array([0.0, 2.0, 3.0, 5.0]), np.array([0.0, 1.0, 2.0, 5.0])
    sd, sdd, sddd = np.array([1.0, 1e-15, 2.0, 0.0]), np.array([sdd_a, -1.0, 0.0]), np.array([sddd_a, 1.8, -6.0])
    if not lane_c:
        t, s, sd, sdd, sddd = t[:3], s[:3], np.r_[sd[:2], 0.0], sdd[:2], sddd[:2]
    return TimedPiece(0.0, t, s, sd, sdd, None, True, sddd)  # type: ignore[arg-type]  # time_at reads no path


@pytest.mark.parametrize(
    ("sddd_a", "sdd_a", "d_a", "lane_c", "cycle_round", "b_at_zero"),
    [
        (2.4, 0.0, 0.5, False, 4, True),  # A settles, B's next is 0: odd rounds left, nt within tol
        (2.4, 0.0, 0.5, True, 4, False),  # ... and C's next fails the tolerance: tau kept (B at 1)
        (-0.6, -1.0, 0.9, False, 3, False),  # A stuck at its clip (h): even rounds left, nt (B at 1)
    ],
)
def test_time_at_two_cycle_stop_same_floats(monkeypatch, sddd_a, sdd_a, d_a, lane_c, cycle_round, b_at_zero):
    """time_at's stop on a two-cycle gives the floats of all the Newton rounds: both parities of
    the rounds left, the tolerance check inside it passing (B ends at tau = 0, no bisection) or
    failing or not taken (B ends at tau = 1, bisected) - cases no planner's data reaches. The
    Python path's (tests/planners/test_cscan.py compares the compiled one with it)."""
    monkeypatch.setattr(_accel, "cscan", None)
    answers: list[bool] = []
    settled = trajectory._settled

    def spy(*args):
        answers.append(settled(*args))
        return answers[-1]

    monkeypatch.setattr(trajectory, "_settled", spy)
    piece = _cycling_piece(sddd_a, sdd_a, lane_c)
    sq = np.array([d_a, 1.0 + 1e-15, 4.0][: 2 + lane_c])
    out = piece.time_at(sq)
    assert answers == [False] * (cycle_round - 1) + [True]  # the stop is taken, at that round
    assert _same(out, _time_at_before(piece, sq))
    assert (out[1] == 2.0) == b_at_zero


def test_ik_newton_same_floats(planner, make_random_plan, monkeypatch):
    """The joint path (every waypoint's joints and errors) with the replaced Newton step."""
    pen_plan = make_random_plan(planner, np.random.default_rng(7))
    now = planner.solver.solve(pen_plan)
    monkeypatch.setattr(JointPathSolver, "_newton", _newton_before)
    before = planner.solver.solve(pen_plan)
    assert _same(now.q, before.q) and _same(now.tip_error_m, before.tip_error_m)
    assert now.n_fallback == before.n_fallback


@pytest.mark.parametrize("dtype", [float, np.int64])
def test_clip_is_np_clip(dtype):
    """planners._np.clip gives np.clip's numbers, signed zeros, nan and inf included."""
    rng = np.random.default_rng(0)
    if dtype is float:
        a = np.r_[rng.normal(size=200), -0.0, 0.0, np.nan, np.inf, -np.inf]
        lo, hi = 0.0, np.abs(rng.normal(size=len(a)))
    else:
        a, lo, hi = rng.integers(-20, 20, size=200), 0, 9
    assert _same(clip(a, lo, hi), np.clip(a, lo, hi))


def test_solve1_is_np_linalg_solve():
    """planners._np.solve1 gives np.linalg.solve's numbers on the Newton step's systems
    (J J^T + lambda^2 I, 6 x 6, J of 7 or 6 joints)."""
    rng = np.random.default_rng(0)
    for n in (7, 6) * 50:
        J = rng.normal(size=(6, n))
        a, b = J @ J.T + 1e-8 * np.eye(6), rng.normal(size=6)
        assert _same(solve1(a, b, signature="dd->d"), np.linalg.solve(a, b))


def test_filter_law_and_static_bound_same_floats(planner, make_random_plan, monkeypatch):
    """Every filter_law and _static_bound call of a jerk-limited plan against the replaced code
    (the Python path, where _rows calls _static_bound; test_cscan.py compares the compiled one)."""
    monkeypatch.setattr(_accel, "cscan", None)
    laws = _spy(monkeypatch, retime, "filter_law")
    bounds = _spy(monkeypatch, path_speeds, "_static_bound")
    planner.plan_pen_plan(make_random_plan(planner, np.random.default_rng(5)))
    assert len(laws) >= 2 and len(bounds) >= 1
    for args, law in laws:
        before = _filter_law_before(*args)
        assert all(_same(getattr(law, f), getattr(before, f)) for f in ("t", "s", "sd", "sdd", "sddd"))
    for args, bound in bounds:
        assert _same(bound, _static_bound_before(*args))


def test_spline_derivatives_by_joint_are_scipys(planner, make_random_plan):
    """planners._spline's q', q'' and one-sided q''' equal CubicSpline's (transposed) byte for
    byte: random and breakpoint coordinates, just below each breakpoint, both ends and beyond
    them, every piece of a plan."""
    plan = planner.plan_pen_plan(make_random_plan(planner, np.random.default_rng(11)))
    rng = np.random.default_rng(0)
    for piece in plan.trajectory.pieces:
        path = piece.path
        s = np.r_[rng.uniform(path.x[0], path.x[-1], 200), path.x, np.nextafter(path.x[1:], -np.inf)]
        s = np.r_[s, path.x[0] - 1e-3, np.nextafter(path.x[-1], np.inf), path.x[-1] + 1e-3]  # beyond the ends too
        d1, d2 = d12_by_joint(path, s)
        assert _same(d1.T.copy(), path(s, 1)) and _same(d2.T.copy(), path(s, 2))
        assert all(_same(a.T.copy(), b) for a, b in zip(d3_sides_by_joint(path, s), spline_d3_sides(path, s)))


def test_jerk_check_same_floats(planner, make_random_plan, monkeypatch):
    """Every dense jerk check of two plans (the default and one with a tip speed limit) against
    the replaced code, every field."""
    checks = _spy(monkeypatch, retime, "jerk_check")
    pen_plan = make_random_plan(planner, np.random.default_rng(17))
    planner.plan_pen_plan(pen_plan)
    planner.plan_pen_plan(pen_plan, tip_speed_limit=0.05)
    assert len(checks) >= 4
    fields = ("rv", "ra", "rj", "law_dominated", "s", "sd", "stretch")
    for args, check in checks:
        before = _jerk_check_before(*args)
        assert all(_same(getattr(check, f), getattr(before, f)) for f in fields)


def _lowered_cap_before(grid, sd, check, w):
    """retime._lowered_cap before P2 of issue 13 (the whole (samples, grid) test)."""
    bad = check.stretch > 1.0
    sb, kb = check.s[bad], check.stretch[bad]
    reach = np.maximum(check.sd[bad] * w, 0.0)
    h = np.diff(grid)
    hg = np.r_[h[:1], np.maximum(h[:-1], h[1:]), h[-1:]]  # the larger neighbouring grid interval
    near = np.abs(grid[None, :] - sb[:, None]) <= (reach[:, None] + hg[None, :])
    k = np.where(near, kb[:, None], 1.0).max(axis=0)
    return np.where(k > 1.0, sd / k, np.inf)


def test_lowered_cap_same_floats(planner, make_random_plan, monkeypatch):
    """Every local slow-down's lowered cap of a few random plans against the replaced code."""
    caps = _spy(monkeypatch, retime, "_lowered_cap")
    rng = np.random.default_rng(29)
    for _ in range(3):
        planner.plan_pen_plan(make_random_plan(planner, rng))
    assert len(caps) >= 1
    for (grid, sd, check, w), cap in caps:
        assert _same(cap, _lowered_cap_before(grid, sd, check, w))


@pytest.mark.parametrize("seed", range(4))
def test_lowered_cap_same_floats_on_random_checks(seed):
    """The candidate filter against the whole (samples, grid) test on constructed checks the
    plans rarely give: uneven grids, samples beyond the grid and clustered, zero, huge and nan
    reaches (a nan passes nowhere), a single bad sample."""
    rng = np.random.default_rng(seed)
    grid = np.cumsum(rng.uniform(0.0, 1.0, 60) ** 3)
    sd_grid = rng.uniform(0.0, 2.0, len(grid))
    m, mixed = 40, 0
    s = np.r_[rng.uniform(grid[0] - 1.0, grid[-1] + 1.0, m - 5), np.full(5, grid[7])]
    sd = rng.choice([0.0, 1e-3, 0.5, 50.0, np.nan], m)
    for n_bad in (1, 7, m):
        stretch = np.ones(m)
        stretch[rng.choice(m, n_bad, replace=False)] = rng.uniform(1.01, 3.0, n_bad)
        check = dense_check.Check(0.0, 0.0, 0.0, False, s, sd, stretch)
        for w in (0.0, 0.02, 0.5):
            cap = retime._lowered_cap(grid, sd_grid, check, w)
            assert _same(cap, _lowered_cap_before(grid, sd_grid, check, w))
            mixed += bool(np.isfinite(cap).any() and np.isinf(cap).any())
    assert mixed >= 3  # cases that lower the cap at some grid points, not at all
