"""The writing simulation: contact only on pen-down, tracking per robot, determinism, divergence.

The digit-like test path is a two-stroke "4" (a bent stroke and a vertical bar, so there is a
pen-up hop between strokes), 25 mm tall, planned by the planners' real pipeline without a tip
speed limit (the fastest, hardest case). Thresholds come from measured values (see the
comments) with a margin of about 2x: tight enough to catch a regression, loose enough for
the other robots and platforms.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planners.planner import Planner
from robots.errors import SimulationError
from robots.registry import get_robot, robot_names
from robots.scene import ContactSettings
from robots.simulate import (
    SimResult,
    SimSettings,
    Simulator,
    discrete_references,
    dtw_mean_distance,
    get_simulator,
    measure,
    paper_coordinates,
    press_profile,
    press_timing,
    resample_polyline,
    runs,
    simulate,
)


def four_strokes() -> list[np.ndarray]:
    """A two-stroke "4" in 40 x 40 image pixels (x right, y down)."""
    s = np.linspace(0.0, 1.0, 60)[:, None]
    a = np.array([25.0, 8.0])
    b = np.array([12.0, 25.0])
    c = np.array([29.0, 25.0])
    first = np.concatenate([a + s * (b - a), b + s[1:] * (c - b)])
    second = np.array([23.0, 15.0]) + s * np.array([0.0, 17.0])
    return [first, second]


_CACHE: dict[str, tuple[Planner, Simulator, object, SimResult]] = {}


def _setup(name: str):
    if name not in _CACHE:
        spec = get_robot(name)
        planner = Planner(spec)
        plan = planner.plan(four_strokes(), height_m=0.025)
        sim = Simulator(spec)
        _CACHE[name] = (planner, sim, plan, sim.run(plan.trajectory))
    return _CACHE[name]


@pytest.fixture(params=robot_names())
def robot_run(request):
    planner, sim, plan, result = _setup(request.param)
    return get_robot(request.param), sim, plan, result


class FreeMotion:
    """A smooth joint motion in the air (pen never down): a duck-typed trajectory."""

    def __init__(self, spec, duration: float = 0.4, amplitude: float = 0.05):
        self.spec = spec
        self.duration = duration
        self.joint_names = spec.joint_names
        self.amplitude = amplitude
        self.q0 = spec.q_home.copy()
        self.q0[1] -= 0.2  # lift the pen well clear of the paper

    def sample(self, t):
        t = np.atleast_1d(np.asarray(t, float))
        T = max(self.duration, 1e-9)
        x = np.clip(t / T, 0.0, 1.0)
        s = x**3 * (10 - 15 * x + 6 * x * x)
        ds = 30 * x * x * (1 - x) ** 2 / T
        dds = 60 * x * (1 - x) * (1 - 2 * x) / T**2
        w = self.amplitude * np.linspace(1.0, -1.0, len(self.joint_names))
        return self.q0 + np.outer(s, w), np.outer(ds, w), np.outer(dds, w)

    def pen_down(self, t):
        return np.zeros(len(np.atleast_1d(t)), bool)


# --------------------------------------------------------------------------------------------
# Pure helpers
# --------------------------------------------------------------------------------------------


def test_runs_of_flags():
    assert runs(np.array([0, 1, 1, 0, 1, 0, 0, 1], bool)) == [(1, 3), (4, 5), (7, 8)]
    assert runs(np.zeros(4, bool)) == []
    assert runs(np.ones(3, bool)) == [(0, 3)]
    assert runs(np.zeros(0, bool)) == []


def test_press_profile_is_a_c2_ramp():
    t = np.linspace(-0.01, 0.21, 22001)
    r, dr, ddr = press_profile(t, 0.0, 0.2, 0.02)
    assert r[0] == 0.0 and r[-1] == 0.0
    assert np.allclose(r[(t > 0.03) & (t < 0.17)], 1.0)
    assert np.all((r >= 0.0) & (r <= 1.0))
    h = t[1] - t[0]
    # The derivatives are those of r, and continuous (no jump larger than one step's worth).
    assert np.allclose(np.gradient(r, h)[5:-5], dr[5:-5], atol=2e-3 * np.abs(dr).max())
    assert np.allclose(np.gradient(dr, h)[5:-5], ddr[5:-5], atol=2e-3 * np.abs(ddr).max())
    assert np.abs(np.diff(ddr)).max() < 0.01 * np.abs(ddr).max()
    # Peak press acceleration of the quintic ramp: 10 sqrt(3) / 3 / T^2.
    assert np.abs(ddr).max() == pytest.approx(10 * math.sqrt(3) / 3 / 0.02**2, rel=1e-3)
    # An interval shorter than two ramps never reaches full depth.
    assert press_profile(np.array([0.01]), 0.0, 0.02, 0.02)[0][0] < 0.3


def test_press_timing_obeys_its_bounds():
    dt, depth, ramp = 1e-3, 4e-4, 0.02
    x_t, x_q = 2e-5, 6e-6
    # A plan that decelerates onto the paper at 4 m/s^2: h = 2 tau^2.
    h = 0.5 * 4.0 * (np.arange(1, 22) * dt) ** 2
    lead = press_timing(h, depth, ramp, x_t, x_q, dt)
    assert 0.0 < lead < ramp
    from robots.simulate import _smoothstep

    j = np.arange(1, 22) * dt
    assert np.all(depth * _smoothstep((lead - j) / ramp)[0] - h <= x_q + 1e-12)
    at_event = depth * _smoothstep(np.array([lead / ramp]))[0][0]
    assert at_event >= 1.5 * x_q  # clearly pressing at the event itself
    # A plan that sits on the paper before the event leaves less lead (but obeys the bound).
    flat = press_timing(np.zeros(21), depth, ramp, x_t, x_q, dt)
    assert flat < lead
    assert np.all(depth * _smoothstep((flat - j) / ramp)[0] <= x_q + 1e-12)
    # Nothing around the event: the full lead that reaches the target.
    full = press_timing(np.zeros(0), depth, ramp, x_t, x_q, dt)
    assert depth * _smoothstep(np.array([full / ramp]))[0][0] == pytest.approx(x_t, rel=0.02)


def test_discrete_references_reproduce_the_semi_implicit_update(rng):
    dt = 1e-3
    q = np.cumsum(rng.normal(size=(50, 3)), axis=0) * 1e-3
    v0 = np.zeros(3)
    v, a = discrete_references(q, v0, np.zeros(3), dt)
    # v+ = v + dt a, q+ = q + dt v+ replays q exactly from (q0, v0).
    qs, vs = q[0].copy(), v0.copy()
    for k in range(49):
        vs = vs + dt * a[k]
        qs = qs + dt * vs
        assert np.allclose(qs, q[k + 1], atol=1e-15)
        assert np.allclose(vs, v[k + 1], atol=1e-12)
    single_v, single_a = discrete_references(q[:1], v0, np.ones(3), dt)
    assert np.array_equal(single_v, v0[None]) and np.array_equal(single_a, np.ones((1, 3)))


def test_resample_polyline():
    p = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    r = resample_polyline(p, 0.1)
    assert len(r) == 21
    assert np.allclose(np.linalg.norm(np.diff(r, axis=0), axis=1), 0.1)
    assert np.allclose(r[[0, -1]], p[[0, -1]])
    assert resample_polyline(p[:1], 0.1).shape == (1, 2)
    assert resample_polyline(np.zeros((3, 2)), 0.1).shape == (1, 2)


def _dtw_brute(a, b):
    N, M = len(a), len(b)
    D = np.full((N + 1, M + 1), np.inf)
    L = np.zeros((N + 1, M + 1))
    D[0, 0] = 0.0
    for i in range(1, N + 1):
        for j in range(1, M + 1):
            opts = [(D[i - 1, j - 1], L[i - 1, j - 1]), (D[i - 1, j], L[i - 1, j]), (D[i, j - 1], L[i, j - 1])]
            k = min(range(3), key=lambda t: (opts[t][0], t))
            D[i, j] = np.linalg.norm(a[i - 1] - b[j - 1]) + opts[k][0]
            L[i, j] = opts[k][1] + 1
    return D[N, M] / L[N, M]


@pytest.mark.parametrize("n,m", [(1, 1), (1, 6), (6, 1), (9, 17), (25, 12)])
def test_dtw_matches_the_textbook_recursion(rng, n, m):
    a, b = rng.normal(size=(n, 2)), rng.normal(size=(m, 2))
    assert dtw_mean_distance(a, b) == pytest.approx(_dtw_brute(a, b), rel=1e-12)


def test_dtw_degenerate_cases():
    a = np.column_stack([np.linspace(0, 1, 11), np.zeros(11)])
    assert dtw_mean_distance(a, a) == 0.0
    assert dtw_mean_distance(a, a + [0.0, 0.3]) == pytest.approx(0.3)
    with pytest.raises(ValueError):
        dtw_mean_distance(np.zeros((0, 2)), a)


def test_paper_coordinates_follow_the_area():
    area = get_robot("iiwa").writing_area
    c = np.asarray(area.centre)
    p = np.array([c, c + 0.01 * np.asarray(area.right), c + 0.02 * np.asarray(area.up) + 0.005 * area.normal])
    assert np.allclose(paper_coordinates(p, area), [[0, 0], [0.01, 0], [0, 0.02]])


def test_settings_are_checked():
    with pytest.raises(ValueError, match="kp"):
        SimSettings(kp=-1.0)
    with pytest.raises(ValueError, match="pen_down_depth_m"):
        SimSettings(pen_down_depth_m=float("nan"))
    s = SimSettings()
    assert s.kd == pytest.approx(2 * math.sqrt(s.kp))  # critically damped
    assert s.to_dict()["contact_stiffness_n_per_m"] == ContactSettings().point_stiffness


# --------------------------------------------------------------------------------------------
# Simulated writing, every robot
# --------------------------------------------------------------------------------------------


def test_contact_only_on_pen_down(robot_run):
    spec, sim, plan, res = robot_run
    assert res.strokes_planned == 2
    down, contact = res.pen_down, res.in_contact
    # Contact never happens while the plan has the pen up, and the force is exactly zero
    # more than 2 ms away from a pen-down run.
    assert not np.any(contact & ~down)
    near = np.zeros_like(down)
    for a, b in runs(down):
        near[max(0, a - 2) : b + 2] = True
    assert np.all(res.contact_force[~near] == 0.0)
    # Pressed strokes: the steady force is about stiffness x depth (the arm gives way a little).
    steady = np.zeros_like(down)
    for a, b in runs(down):
        steady[a + 40 : b - 40] = True
    f = res.contact_force[steady]
    k, d = sim.settings.contact.point_stiffness, sim.settings.pen_down_depth_m
    assert 0.85 * k * d < np.median(f) < 1.0 * k * d
    assert f.min() > 0.5 * k * d
    # The ink lies on the paper, at most the commanded depth into it.
    area = spec.writing_area
    for stroke in res.ink:
        depth = area.z - stroke @ area.normal
        assert np.all(depth > 0.0) and np.all(depth < 1.05 * d)
        assert np.all(area.contains(stroke))


# Measured (2-stroke "4", 25 mm, no tip speed limit; iiwa / panda / ur5e): tip error while
# drawing 0.014 / 0.057 / 0.067 mm rms and 0.019 / 0.069 / 0.081 mm max, ink DTW 0.0045 /
# 0.037 / 0.026 mm, joint error 1.5e-5 / 5.4e-5 / 8.0e-5 rad rms and 7.1e-5 / 3.1e-4 / 3.3e-4 rad
# max; contact on 100 % of the pen-down samples of both strokes and 0 % of the pen-up ones.
# Bounds: about twice those.
LIMITS = {
    "iiwa": dict(tip_rms=0.03, tip_max=0.04, dtw=0.012, joint_rms=3e-5, joint_max=1.5e-4),
    "panda": dict(tip_rms=0.11, tip_max=0.14, dtw=0.07, joint_rms=1.1e-4, joint_max=6e-4),
    "ur5e": dict(tip_rms=0.13, tip_max=0.16, dtw=0.055, joint_rms=1.6e-4, joint_max=7e-4),
}


def test_tracking_within_measured_bounds(robot_run):
    spec, sim, plan, res = robot_run
    m = measure(res, None, spec)
    lim = LIMITS[spec.name]
    assert m.tip_rms_mm <= lim["tip_rms"]
    assert m.tip_max_mm <= lim["tip_max"]
    assert m.ink_dtw_mm <= lim["dtw"]
    assert m.joint_rms_rad <= lim["joint_rms"]
    assert m.joint_max_rad <= lim["joint_max"]
    # At most one 1 ms sample of a stroke without contact (measured: none).
    assert all(f >= 1.0 - 1.0 / (b - a) - 1e-12 for f, (a, b) in zip(m.stroke_contact_fractions, runs(res.pen_down)))
    assert m.down_contact_fraction >= 0.995
    assert m.up_contact_fraction == 0.0
    assert m.strokes_drawn == m.strokes_planned == 2
    assert 0.3 < m.tip_depth_mm < 0.41  # pressed 0.4 mm, less the arm's give
    # The plan itself stays within the robot's limits (the simulation adds the 0.4 mm press).
    assert plan.limits.within(1.005)
    d = m.to_dict()
    assert set(d) == {"tracking", "pen"}
    assert {"joint_rms_rad", "joint_max_rad", "tip_rms_mm", "tip_max_mm", "ink_dtw_mm"} <= set(d["tracking"])
    assert {"strokes_planned", "strokes_drawn", "down_contact_fraction", "up_contact_fraction"} <= set(d["pen"])


def test_tip_error_is_measured_in_the_paper_plane(robot_run):
    spec, sim, plan, res = robot_run
    # The planned tip (Drake FK of the planned joints) is on the paper while the pen is down.
    area = spec.writing_area
    assert np.allclose(res.planned_tip[res.pen_down] @ area.normal, area.z, atol=1e-7)
    base = measure(res, None, spec)
    # Shifting the planned path along the normal changes nothing; in the plane, everything.
    shifted = res.planned_tip + 0.003 * area.normal
    assert measure(res, shifted, spec).tip_rms_mm == pytest.approx(base.tip_rms_mm, abs=1e-9)
    sideways = res.planned_tip + 0.001 * np.asarray(area.right)
    assert measure(res, sideways, spec).tip_rms_mm > base.tip_rms_mm + 0.9
    with pytest.raises(ValueError):
        measure(res, res.planned_tip[:10], spec)


def test_same_input_same_result():
    spec = get_robot("panda")
    planner, sim, plan, first = _setup("panda")
    again = sim.run(plan.trajectory)  # the same diagram reused
    fresh = Simulator(spec).run(plan.trajectory)  # a new diagram
    for other in (again, fresh):
        assert np.array_equal(first.q, other.q)
        assert np.array_equal(first.contact_force, other.contact_force)
        assert len(first.ink) == len(other.ink)
        assert all(np.array_equal(a, b) for a, b in zip(first.ink, other.ink))
        assert measure(first, None, spec).to_dict() == measure(other, None, spec).to_dict()


def test_free_motion_is_tracked_exactly():
    # Without contact the discrete references make the 1 kHz loop follow the plan to
    # rounding error (the analytic references would lag by about dt |qdd| / omega).
    spec = get_robot("iiwa")
    traj = FreeMotion(spec)
    res = simulate(spec, traj, record=True)
    assert res.strokes_planned == 0 and res.strokes_drawn == 0
    assert np.all(res.contact_force == 0.0)
    assert np.abs(res.q - res.q_cmd).max() < 1e-9
    assert np.array_equal(res.q_cmd, res.q_plan)
    assert res.v is not None and res.tau is not None and np.all(np.isfinite(res.tau))
    assert res.times[-1] == pytest.approx(traj.duration + SimSettings().settle_s)
    assert np.isfinite(res.real_time_rate) and res.real_time_rate > 0
    m = measure(res, None, spec)
    assert m.strokes_planned == 0 and m.ink_dtw_mm == 0.0 and m.down_contact_fraction == 1.0
    # The module-level helper reuses one diagram per robot and settings.
    assert get_simulator(spec) is get_simulator(spec)
    assert get_simulator(spec, SimSettings(kp=2e5, kd=2 * math.sqrt(2e5))) is not get_simulator(spec)


def test_zero_length_trajectory():
    spec = get_robot("ur5e")
    traj = FreeMotion(spec, duration=0.0, amplitude=0.0)
    res = simulate(spec, traj)
    assert res.n_samples == round(SimSettings().settle_s / SimSettings().time_step_s) + 1
    assert np.abs(res.q - spec.q_home + [0, 0.2, 0, 0, 0, 0]).max() < 1e-9


def test_diverging_controller_raises():
    spec = get_robot("iiwa")
    # kd dt = 6 > 2: the sampled loop is unstable and the error explodes within a few steps.
    sim = Simulator(spec, SimSettings(kp=9e6, kd=6e3))
    with pytest.raises(SimulationError, match="diverged") as info:
        sim.run(FreeMotion(spec))
    assert info.value.exit_code == 3
    assert "\n" not in str(info.value)


def test_wrong_robot_or_broken_trajectory_raises():
    iiwa, ur5e = get_robot("iiwa"), get_robot("ur5e")
    with pytest.raises(SimulationError, match="not those of iiwa"):
        simulate(iiwa, FreeMotion(ur5e))

    class Broken(FreeMotion):
        def sample(self, t):
            q, qd, qdd = super().sample(t)
            q[3] = np.nan
            return q, qd, qdd

    with pytest.raises(SimulationError, match="finite"):
        simulate(iiwa, Broken(iiwa))
    bad = FreeMotion(iiwa)
    bad.duration = float("inf")
    with pytest.raises(SimulationError, match="duration"):
        simulate(iiwa, bad)
    with pytest.raises(SimulationError, match="planned_tip_path"):
        simulate(iiwa, FreeMotion(iiwa), planned_tip_path=np.zeros((3, 3)))
