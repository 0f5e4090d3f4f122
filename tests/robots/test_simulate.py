"""The writing simulation: contact only on pen-down, tracking per robot and controller,
determinism, divergence, the drives (rotor inertia, friction, saturation).

The digit-like test path is a two-stroke "4" (a bent stroke and a vertical bar, so there is a
pen-up hop between strokes), 25 mm tall, planned by the planners' real pipeline without a tip
speed limit (the fastest, hardest case). Each robot is simulated once with the ideal controller
(exact inverse dynamics, kp 1e5: the strict contact tests) and once with its real interface
(:mod:`robots.control_params`) on the same plant. Thresholds come from measured values (see the
comments) with a margin of about 2x: tight enough to catch a regression, loose enough for
the other robots and platforms.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.geometry import Role

from planners.planner import Planner
from robots.errors import SimulationError
from robots.registry import get_robot, robot_names
from robots.scene import ContactSettings
from robots.simulate import (
    SimResult,
    SimSettings,
    Simulator,
    discrete_references,
    get_simulator,
    measure,
    paper_coordinates,
    press_profile,
    press_timing,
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


_CACHE: dict[tuple[str, str], tuple[Planner, Simulator, object, SimResult]] = {}
_PLANS: dict[str, tuple[Planner, object]] = {}


def _setup(name: str, controller: str = "ideal"):
    if name not in _PLANS:
        planner = Planner(get_robot(name))
        _PLANS[name] = (planner, planner.plan(four_strokes(), height_m=0.025))
    if (name, controller) not in _CACHE:
        planner, plan = _PLANS[name]
        sim = Simulator(get_robot(name), SimSettings(controller=controller))
        _CACHE[name, controller] = (planner, sim, plan, sim.run(plan.trajectory))
    return _CACHE[name, controller]


@pytest.fixture(params=robot_names())
def robot_run(request):
    """The ideal controller's run of the "4" on each robot."""
    planner, sim, plan, result = _setup(request.param)
    return get_robot(request.param), sim, plan, result


@pytest.fixture(params=robot_names())
def real_run(request):
    """The real interface's run of the "4" on each robot."""
    planner, sim, plan, result = _setup(request.param, "real")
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
    from robots.control_commands import _smoothstep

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
    # Contact never happens while the plan has the pen up, and more than 2 ms away from a
    # pen-down run the force stays below half the ink threshold (measured: at most 0.0044 /
    # 0 / 0.0095 N, the touch of a tip that lifts a few um late against the friction the
    # ideal model lacks).
    assert not np.any(contact & ~down)
    near = np.zeros_like(down)
    for a, b in runs(down):
        near[max(0, a - 2) : b + 2] = True
    assert np.all(res.contact_force[~near] < 0.5 * sim.settings.ink_force_n)
    # Pressed strokes: the spring-loaded holder and the paper in series take the commanded depth,
    # so the steady force is (preload + k_h d + m_slider g) / (1 + k_h / k_paper) (the arm gives
    # way a little; measured 1.088 / 1.087 / 1.086 times (preload + k_h d) / (1 + k_h / k_paper),
    # the slider's weight being 1.092 of it).
    steady = np.zeros_like(down)
    for a, b in runs(down):
        steady[a + 40 : b - 40] = True
    f = res.contact_force[steady]
    h, d = sim.settings.holder, sim.settings.pen_down_depth_m
    k_h, k_c = h.stiffness_n_per_m, sim.settings.contact.point_stiffness
    f_nominal = (h.preload_n + k_h * d + 9.81 * h.slider_mass_kg) / (1.0 + k_h / k_c)
    assert 0.9 * f_nominal < np.median(f) < 1.02 * f_nominal
    assert f.min() > 0.5 * f_nominal
    # The ink (the rigid tip, i.e. the holder's nib at rest) lies on the paper, at most the
    # commanded depth into it: the holder takes the rest.
    area = spec.writing_area
    for stroke in res.ink:
        depth = area.z - stroke @ area.normal
        assert np.all(depth > 0.0) and np.all(depth < 1.05 * d)
        assert np.all(area.contains(stroke))


# Measured, ideal controller on the plant with rotor inertia, friction and pen, the nib on the
# holder's pen lift pressed 3 mm (2-stroke "4", 25 mm, no tip speed limit; iiwa / panda / ur5e):
# tip error while drawing 0.0072 / 0.0079 / 0.0088 mm rms and 0.0084 / 0.0096 / 0.0130 mm max,
# ink DTW 0.0221 / 0.0229 / 0.0288 mm (against the planned strokes; 0.0076 / 0.0088 / 0.0131 mm
# with an earlier placement of the planners' smoothing spline), joint error 3.6e-6 / 3.1e-6 /
# 1.5e-5 rad rms and 8.2e-6 / 1.5e-5 / 3.7e-5 rad max; contact on 100 % of the pen-down samples
# of both strokes and 0 % of the pen-up ones. Bounds: about twice those.
LIMITS = {
    "iiwa": dict(tip_rms=0.015, tip_max=0.017, dtw=0.045, joint_rms=8e-6, joint_max=2e-5),
    "panda": dict(tip_rms=0.016, tip_max=0.02, dtw=0.046, joint_rms=7e-6, joint_max=3e-5),
    "ur5e": dict(tip_rms=0.018, tip_max=0.026, dtw=0.058, joint_rms=3e-5, joint_max=8e-5),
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
    # The pen lift touches on the first pen-down sample and lets go after the last one (measured:
    # every pen-down sample in contact).
    assert all(f == 1.0 for f in m.stroke_contact_fractions)
    assert m.down_contact_fraction == 1.0
    assert m.up_contact_fraction == 0.0
    assert m.strokes_drawn == m.strokes_planned == 2
    d = sim.settings.pen_down_depth_m * 1e3
    assert 0.75 * d < m.tip_depth_mm < 1.03 * d  # the rigid tip pressed d, less the arm's give
    # The plan itself stays within the robot's limits (the simulation adds the press).
    assert plan.limits.within(1.005)
    d = m.to_dict()
    assert set(d) == {"tracking", "pen"}
    assert {"joint_rms_rad", "joint_max_rad", "tip_rms_mm", "tip_max_mm", "ink_dtw_mm"} <= set(d["tracking"])
    assert {"strokes_planned", "strokes_drawn", "down_contact_fraction", "up_contact_fraction"} <= set(d["pen"])


# The rigid pen (no holder, no pen lift) pressed 0.4 mm by the ramp from rest (hover 0, 20 ms
# ramp; PenPress._ramp_commands), ideal controller, the same "4" and plan; measured (iiwa /
# panda / ur5e): tip rms 0.0031 / 0.0054 / 0.0165 mm, max 0.0041 / 0.0066 / 0.0193 mm, ink
# DTW 0.0174 / 0.0172 / 0.0242 mm, tip depth 0.374 / 0.367 / 0.375 mm, every pen-down sample
# in contact and no pen-up one. Bounds about twice those.
RIGID_LIMITS = {
    "iiwa": dict(tip_rms=0.0062, tip_max=0.0082, dtw=0.035),
    "panda": dict(tip_rms=0.011, tip_max=0.013, dtw=0.035),
    "ur5e": dict(tip_rms=0.033, tip_max=0.039, dtw=0.049),
}


@pytest.mark.parametrize("name", robot_names())
def test_the_rigid_pens_ramp_press_still_writes(name):
    spec = get_robot(name)
    plan = _setup(name)[2]
    rigid = SimSettings(controller="ideal", holder=None, hover_m=0.0, pen_down_depth_m=0.4e-3, press_ramp_s=0.02)
    sim = Simulator(spec, rigid)
    assert sim.scene.holder_instance is None and sim.scene.plant.num_positions() == spec.dof
    res = sim.run(plan.trajectory)
    m, lim = measure(res, None, spec), RIGID_LIMITS[name]
    assert m.tip_rms_mm <= lim["tip_rms"] and m.tip_max_mm <= lim["tip_max"] and m.ink_dtw_mm <= lim["dtw"], m
    assert m.down_contact_fraction >= 0.995 and m.up_contact_fraction <= 0.005, m
    assert m.strokes_drawn == m.strokes_planned == 2
    assert 0.3 < m.tip_depth_mm < 0.41  # pressed 0.4 mm, less the arm's give
    assert sim.describe()["plant"]["pen_holder"] is None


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
    fresh = Simulator(spec, SimSettings(controller="ideal")).run(plan.trajectory)  # a new diagram
    for other in (again, fresh):
        assert np.array_equal(first.q, other.q)
        assert np.array_equal(first.contact_force, other.contact_force)
        assert len(first.ink) == len(other.ink)
        assert all(np.array_equal(a, b) for a, b in zip(first.ink, other.ink))
        assert measure(first, None, spec).to_dict() == measure(other, None, spec).to_dict()


@pytest.mark.parametrize("controller", ["real", "ideal"])
@pytest.mark.parametrize("name", robot_names())
def test_the_fast_diagram_gives_the_reference_results_bit_for_bit(name, controller):
    """No PID integrator state, no arm collision geometry, the friction fixed by the monitor:
    every logged sample equals the reference diagram's (Drake's PID systems, the full geometry,
    the friction as a LeafSystem) bit for bit, on the "4" with its contact, lift and hop."""
    _, sim, plan, _ = _setup(name, controller)
    ref = Simulator(get_robot(name), SimSettings(controller=controller), reference=True)
    assert ref._root.num_continuous_states() == get_robot(name).dof and sim._root.num_continuous_states() == 0
    assert sim.scene.scene_graph is not None
    inspector = sim.scene.scene_graph.model_inspector()
    assert set(inspector.GetAllGeometryIds()) == {sim.scene.tip_geometry, sim.scene.paper_geometry}
    assert len(inspector.GetAllGeometryIds(Role.kProximity)) == 2
    fast, slow = sim.run(plan.trajectory, record=True), ref.run(plan.trajectory, record=True)
    assert np.max(fast.contact_force) > 0.5 and fast.strokes_drawn == 2  # the run writes
    for field in ("q", "v", "tau_cmd", "contact_force", "tip"):
        assert np.array_equal(getattr(fast, field), getattr(slow, field)), field


def test_integral_action_keeps_drakes_controller_and_the_time_based_monitor(monkeypatch):
    """A position interface with ``ki > 0`` (none ships one) keeps Drake's
    ``InverseDynamicsController`` with its integrator's state: the monitor then finds its
    samples by the context's time, and the run equals the reference diagram's bit for bit."""
    import dataclasses

    import robots.simulate as simulate_module

    _, _, plan, plain = _setup("iiwa", "real")  # (before the patch: the shipped ki = 0)
    iface = dataclasses.replace(simulate_module.interface_for("iiwa"), ki=300.0)
    monkeypatch.setattr(simulate_module, "interface_for", lambda name: iface)
    spec, settings = get_robot("iiwa"), SimSettings(controller="real")
    sim, ref = Simulator(spec, settings), Simulator(spec, settings, reference=True)
    assert sim._root.num_continuous_states() == spec.dof and not sim._on_grid and sim._friction is not None
    fast, slow = sim.run(plan.trajectory), ref.run(plan.trajectory)
    assert not np.array_equal(fast.q, plain.q)  # the integral action acts
    for field in ("q", "tau_cmd", "contact_force"):
        assert np.array_equal(getattr(fast, field), getattr(slow, field)), field


@pytest.mark.parametrize("name", ["iiwa", "panda"])
def test_the_contact_forces_read_after_the_run_are_each_steps_own(name):
    """The monitor keeps a copy of the contact results where there is a contact and the forces
    are read from the copies after the run: bit for bit what reading each step's results during
    the run gives (the way before), on the "4" with its strokes."""
    _, _, plan, _ = _setup(name, "real")
    sim = Simulator(get_robot(name), SimSettings(controller="real"))
    during: dict[int, float] = {}

    def reading(root):
        status = sim._monitor(root)
        j = sim._log.next - 1 + sim._ahead  # the sample whose force the port gives now
        if j <= sim._log.last:
            results, f = sim._contact_port.Eval(sim._pctx), 0.0
            for i in range(results.num_point_pair_contacts()):
                info = results.point_pair_contact_info(i)
                f += abs(float(info.contact_force() @ info.point_pair().nhat_BA_W))
            during[j] = f
        return status

    sim._simulator.set_monitor(reading)
    res = sim.run(plan.trajectory)
    assert sorted(during) == list(range(1, res.n_samples)) and res.strokes_drawn == 2
    expected = np.zeros(res.n_samples)
    expected[list(during)] = list(during.values())
    assert np.max(expected) > 0.5 and np.array_equal(res.contact_force, expected)


@pytest.mark.parametrize("view", ["_arm_velocities", "_friction_out"])
def test_a_lost_state_or_friction_view_stops_the_run(view):
    """The monitor reads the arm's velocities from a view of the plant's state and writes the
    friction into a view of the plant's fixed input; a view that no longer is Drake's (here a
    detached copy) is caught by the check every ``_CHECK_EVERY`` steps, not run on silently."""
    _, _, plan, _ = _setup("iiwa", "real")
    sim = Simulator(get_robot("iiwa"), SimSettings(controller="real"))
    setattr(sim, view, getattr(sim, view).copy())
    with pytest.raises(SimulationError, match="lost its step or state"):
        sim.run(plan.trajectory)


def test_free_motion_is_tracked_exactly():
    # Without contact the discrete references make the ideal 1 kHz loop follow the plan up to
    # the Coulomb friction its exact model lacks (measured 8.5e-6 rad; without the discrete
    # references the loop would lag by about dt |qdd| / omega).
    spec = get_robot("iiwa")
    traj = FreeMotion(spec)
    ideal = SimSettings(controller="ideal")
    res = simulate(spec, traj, settings=ideal, record=True)
    assert res.strokes_planned == 0 and res.strokes_drawn == 0
    assert np.all(res.contact_force == 0.0)
    assert np.abs(res.q - res.q_cmd).max() < 2e-5
    assert np.array_equal(res.q_cmd, res.q_plan)
    assert res.v is not None and res.tau is not None and np.all(np.isfinite(res.tau))
    assert res.times[-1] == pytest.approx(traj.duration + SimSettings().settle_s)
    assert np.isfinite(res.real_time_rate) and res.real_time_rate > 0
    m = measure(res, None, spec)
    assert m.strokes_planned == 0 and m.ink_dtw_mm == 0.0 and m.down_contact_fraction == 1.0
    # The module-level helper reuses one diagram per robot and settings.
    assert get_simulator(spec, ideal) is get_simulator(spec, SimSettings(controller="ideal"))
    assert get_simulator(spec, SimSettings(kp=2e5, kd=2 * math.sqrt(2e5))) is not get_simulator(spec)
    assert get_simulator(spec) is not get_simulator(spec, ideal)


def test_zero_length_trajectory():
    spec = get_robot("ur5e")
    traj = FreeMotion(spec, duration=0.0, amplitude=0.0)
    res = simulate(spec, traj, settings=SimSettings(controller="ideal"))
    assert res.n_samples == round(SimSettings().settle_s / SimSettings().time_step_s) + 1
    # at rest (measured 7.6e-8 rad: the pen holder's slider settling on its compliant stop)
    assert np.abs(res.q - spec.q_home + [0, 0.2, 0, 0, 0, 0]).max() < 3e-7


def test_diverging_controller_raises():
    spec = get_robot("iiwa")
    # kd dt = 6 > 2: the sampled loop is unstable; the drives' torque limits keep it bounded
    # (bang-bang between the limits), and the run is refused for its saturation.
    sim = Simulator(spec, SimSettings(kp=9e6, kd=6e3, controller="ideal"))
    with pytest.raises(SimulationError, match="saturate") as info:
        sim.run(FreeMotion(spec))
    assert info.value.exit_code == 3
    assert "\n" not in str(info.value)

    class Jump(FreeMotion):
        def sample(self, t):
            q, qd, qdd = super().sample(t)
            q[np.atleast_1d(t) > 0.2] += 0.5  # a command the arm cannot follow
            return q, qd, qdd

    with pytest.raises(SimulationError, match="diverged: the joint tracking error") as info:
        Simulator(spec, SimSettings(controller="ideal", max_saturated_fraction=1.0)).run(Jump(spec))
    assert info.value.exit_code == 3 and "\n" not in str(info.value)


def test_a_non_finite_contact_force_read_after_the_run_is_divergence(monkeypatch):
    """The forces are read after the run (the monitor's checks during it see the state only):
    a non-finite one at a sample no check during the run looks at, with a finite state, still
    fails the run as divergence, at that sample's time."""
    spec = get_robot("iiwa")
    sim = Simulator(spec, SimSettings(controller="ideal"))
    forces = sim._normal_forces

    def with_a_nan(contacts, S):
        force = forces(contacts, S)
        force[7] = np.nan  # 7 % _CHECK_EVERY != 0: during the run no check was made at 7 ms
        return force

    monkeypatch.setattr(sim, "_normal_forces", with_a_nan)
    with pytest.raises(SimulationError, match=r"diverged: the state became non-finite at t = 0\.007 s") as info:
        sim.run(FreeMotion(spec))
    assert info.value.exit_code == 3 and "\n" not in str(info.value)
    monkeypatch.undo()
    assert np.all(sim.run(FreeMotion(spec)).contact_force == 0.0)  # the same run without it passes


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


# --------------------------------------------------------------------------------------------
# The real interfaces and the drives
# --------------------------------------------------------------------------------------------

# Measured, real interface (the same "4", plant and plan; the spring-loaded holder pressed 3 mm
# with its pen lift, the writing force fed forward by the iiwa and the Panda; iiwa / panda /
# ur5e): tip error 1.11 / 0.24 / 0.056 mm rms and 1.91 / 0.42 / 0.114 mm max, ink DTW 0.67 / 0.098
# / 0.021 mm, joint error 1.6e-3 / 3.5e-4 / 7.9e-5 rad rms and 4.5e-3 / 1.0e-3 / 3.6e-4 rad max,
# pen-down contact 99.8 / 100.0 / 100.0 % (the iiwa's first stroke touches one 1 ms sample
# late), pen-up contact 0.00 % on all three, largest torque 0.43 / 0.71 / 0.66 of the limit,
# never saturated. (The 1 mm hover and 2 mm swoop before the pen lift gave 95.5 / 97.9 / 100.0 %
# and 0.67 / 0.33 / 0.00 %.) Why the iiwa and the Panda miss the tip aim: docs/results.md (issue
# 12). Bounds: errors about twice those, contact at the aim (0.5 %).
REAL_LIMITS = {
    "iiwa": dict(tip_rms=2.2, tip_max=3.8, dtw=1.4, joint_rms=3.3e-3, joint_max=9e-3, down=0.995, up=0.005),
    "panda": dict(tip_rms=0.48, tip_max=0.85, dtw=0.2, joint_rms=7e-4, joint_max=2.1e-3, down=0.995, up=0.005),
    "ur5e": dict(tip_rms=0.11, tip_max=0.23, dtw=0.042, joint_rms=1.6e-4, joint_max=7.2e-4, down=0.995, up=0.005),
}


def test_real_interface_tracking_within_measured_bounds(real_run):
    spec, sim, plan, res = real_run
    m = measure(res, None, spec)
    lim = REAL_LIMITS[spec.name]
    assert m.tip_rms_mm <= lim["tip_rms"] and m.tip_max_mm <= lim["tip_max"], m
    assert m.ink_dtw_mm <= lim["dtw"], m
    assert m.joint_rms_rad <= lim["joint_rms"] and m.joint_max_rad <= lim["joint_max"], m
    assert m.down_contact_fraction >= lim["down"] and m.up_contact_fraction <= lim["up"], m
    assert m.strokes_drawn == m.strokes_planned == 2
    assert 0.0 < m.max_torque_ratio < 1.0 and m.saturated_fraction == 0.0
    d = m.to_dict()["tracking"]
    assert d["max_torque_ratio"] == m.max_torque_ratio and d["saturated_fraction"] == 0.0


def test_real_interface_is_not_the_ideal_one(real_run):
    spec, sim, plan, res = real_run
    ideal = measure(_setup(spec.name)[3], None, spec)
    real = measure(res, None, spec)
    # Measured ratios of the tip rms, real / ideal: 310 (iiwa), 180 (panda), 5.6 (ur5e).
    assert real.tip_rms_mm > 2.0 * ideal.tip_rms_mm
    assert real.joint_rms_rad > 3.0 * ideal.joint_rms_rad
    c = sim.describe()["controller"]
    rate = {"iiwa": 200.0, "panda": 1000.0, "ur5e": 500.0}[spec.name]
    assert c["controller"] == "real" and c["rate_hz"] == rate
    assert _setup(spec.name)[1].describe()["controller"]["kind"] == "ideal"


def test_the_controllers_describe_their_interfaces():
    iiwa = Simulator(get_robot("iiwa")).describe()
    assert iiwa["controller"]["kp_per_s2"] == 100.0 and iiwa["controller"]["kd_per_s"] == 20.0
    assert iiwa["controller"]["torque_feedforward"] is True
    panda = _setup("panda", "real")[1].describe()
    assert panda["controller"]["stiffness_n_m_per_rad"] == [600, 600, 600, 600, 250, 150, 50]
    assert panda["controller"]["damping_n_m_s_per_rad"] == [50, 50, 50, 50, 30, 25, 15]
    ur = _setup("ur5e", "real")[1].describe()
    assert ur["controller"]["servoj_gain"] == 600.0 and ur["controller"]["kp_per_s2"] == 600.0**2 / 4
    for d in (iiwa, panda, ur):
        assert "pen's mass" in d["plant"]["controller_model_leaves_out"]
        assert len(d["plant"]["effort_limit_n_m"]) == len(d["plant"]["rotor_inertia_kg_m2"])


def test_the_plant_has_what_the_nominal_model_leaves_out():
    spec = get_robot("panda")
    sim = _setup("panda", "real")[1]
    plant, cplant = sim.scene.plant, sim._ctrl_scene.plant
    q = spec.q_home
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, sim.scene.arm, q)
    cctx = cplant.CreateDefaultContext()
    cplant.SetPositions(cctx, q)
    # The plant has one more joint, the pen holder's (the controller's model does not know it).
    assert plant.num_positions() == spec.dof + 1 and cplant.num_positions() == spec.dof
    arm = plant.GetVelocitiesFromArray(sim.scene.arm, np.arange(plant.num_velocities(), dtype=float)).astype(int)
    # The rotor inertia is in both (the maker's model has it); the pen's mass only in the plant.
    dM = plant.CalcMassMatrix(ctx)[np.ix_(arm, arm)] - cplant.CalcMassMatrix(cctx)
    assert np.all(np.abs(dM) < 0.05) and np.max(np.abs(dM)) > 1e-3  # measured 0.0082
    g_plant = plant.GetVelocitiesFromArray(sim.scene.arm, plant.CalcGravityGeneralizedForces(ctx))
    g_model = cplant.CalcGravityGeneralizedForces(cctx)
    assert 0.01 < np.max(np.abs(g_plant - g_model)) < 0.5  # 30 g at the end of the arm
    bare = Simulator(spec, SimSettings(model_rotor_inertia=False))
    bctx = bare._ctrl_scene.plant.CreateDefaultContext()
    bare._ctrl_scene.plant.SetPositions(bctx, q)
    diag = np.diag(cplant.CalcMassMatrix(cctx) - bare._ctrl_scene.plant.CalcMassMatrix(bctx))
    assert np.allclose(diag, sim.drive.reflected_inertia)
    assert "rotor inertia" in bare.describe()["plant"]["controller_model_leaves_out"]
    # Viscous friction is the plant's joint damping (the iiwa's 0.5 N m s/rad).
    iiwa = _setup("iiwa", "real")[1]
    joint = iiwa.scene.plant.GetJointByName("iiwa_joint_2")
    assert joint.default_damping() == 0.5
    assert iiwa._ctrl_scene.plant.GetJointByName("iiwa_joint_2").default_damping() == 0.0


def test_coulomb_friction_system_and_the_identified_panda_model():
    from pydrake.systems.framework import BasicVector  # noqa: F401  (Drake system under test)

    from robots.control import CoulombFriction
    from robots.control_params import DRIVES

    drive = DRIVES["panda"]
    v = np.array([-0.3, -0.01, 0.0, 0.02, 0.5, 1.0, -2.0])
    # Gaz et al.'s sigmoid, as published: phi1 / (1 + exp(-phi2 (v + phi3))) - const; ours is
    # the torque acting on the joint, its negative.
    phi1 = 2 * np.array(drive.coulomb)
    phi2 = 2 / np.array(drive.coulomb_width)
    phi3 = np.array(drive.coulomb_offset)
    gaz = phi1 / (1 + np.exp(-phi2 * (v + phi3))) - phi1 / (1 + np.exp(-phi2 * phi3))
    assert np.allclose(drive.friction_torque(v), -gaz, atol=1e-12)
    assert np.allclose(drive.friction_torque(np.zeros(7)), 0.0)
    system = CoulombFriction(drive)
    ctx = system.CreateDefaultContext()
    system.get_input_port(0).FixValue(ctx, np.r_[np.zeros(7), v])
    assert np.allclose(system.get_output_port(0).Eval(ctx), drive.friction_torque(v))
    # The monitor's in-place torque: the system's output bit for bit, placed in the rows of an
    # out_map (a holder's extra joint keeps its value); a map that is no placement in consecutive
    # rows is refused.
    assert np.array_equal(system.torque(v), system.get_output_port(0).Eval(ctx))
    placed, out = CoulombFriction(drive, out_map=np.eye(8)[:, :7]), np.full(8, 5.0)
    assert placed.torque(v, out=out) is out
    assert np.array_equal(out[:7], system.torque(v)) and out[7] == 5.0
    after, out = CoulombFriction(drive, out_map=np.eye(8)[:, 1:]), np.full(8, 5.0)  # a joint before the arm's
    assert np.array_equal(after.torque(v, out=out)[1:], system.torque(v)) and out[0] == 5.0
    for bad in (2 * np.eye(8)[:, :7], np.eye(8)[:, [0, 1, 2, 3, 4, 5, 7]]):
        with pytest.raises(ValueError, match="consecutive rows"):
            CoulombFriction(drive, out_map=bad)
    comp = CoulombFriction(drive, sign=-1.0)
    cctx = comp.CreateDefaultContext()
    comp.get_input_port(0).FixValue(cctx, np.r_[np.zeros(7), v])
    assert np.allclose(comp.get_output_port(0).Eval(cctx), -drive.friction_torque(v))


def test_staircase_streams_the_plan_half_a_period_ahead():
    from robots.control import held, staircase

    dt = 1e-3
    times = np.arange(23) * dt
    q = np.column_stack([times, times**2])
    idx, qh, vh = staircase(times, q, 0.005, dt)
    assert idx.tolist() == [0, 5, 10, 15, 20]
    assert np.allclose(qh[:, 0], [0.002, 0.007, 0.012, 0.017, 0.022])  # the last sample at the end
    assert np.allclose(vh[1:4, 0], 1.0) and np.all(vh[0] == 0.0)
    pp = held(times[idx], qh, dt)
    at = np.array([pp.value(t)[0, 0] for t in times])
    assert np.allclose(at[:5], 0.002) and np.allclose(at[5:10], 0.007) and np.allclose(at[20:], 0.022)


def test_saturating_drives_make_the_run_impossible():
    from robots.measure import torque_measures

    spec = get_robot("panda")
    # Up to 0.6 rad in 0.2 s: beyond the Panda's 12 N m wrists (measured: 13x the limit, while
    # the ideal kp = 1e5 loop chatters against it, saturated at 44 % of the samples).
    fast = FreeMotion(spec, duration=0.2, amplitude=0.3)
    with pytest.raises(SimulationError, match="saturate") as info:
        simulate(spec, fast, settings=SimSettings(controller="ideal"))
    assert info.value.exit_code == 3 and "\n" not in str(info.value)
    res = simulate(spec, fast, settings=SimSettings(controller="ideal", max_saturated_fraction=1.0), record=True)
    m = measure(res, None, spec)
    assert m.max_torque_ratio > 1.0 and 0.01 < m.saturated_fraction < 1.0
    assert np.all(np.abs(res.tau) <= res.effort_limit + 1e-9)  # the drives applied at most their limit
    assert torque_measures(np.array([[1.0, -3.0], [0.5, 0.5]]), np.array([2.0, 2.0])) == (1.5, 0.5)
    assert torque_measures(None, None) == (0.0, 0.0)


def test_swoop_offset_crosses_the_paper_fast_at_the_events():
    from robots.control_commands import swoop_offset, swoop_support

    depth, hover, ramp, hover_s, x_in, x_out = 2e-3, 1e-3, 0.06, 0.05, 1e-5, 8e-5
    t_on, t_off = 0.5, 0.9
    t = np.arange(0.0, 1.4, 1e-4)
    o = swoop_offset(t, t_on, t_off, depth, hover, ramp, hover_s, x_in, x_out)
    lo, hi = swoop_support(t_on, t_off, ramp, hover_s)
    assert np.all(o[(t < lo) | (t > hi)] == 0.0)
    assert np.interp(t_on, t, o) == pytest.approx(x_in, abs=2e-7)
    assert np.interp(t_off, t, o) == pytest.approx(x_out, abs=2e-7)
    assert o.min() == pytest.approx(-hover) and o.max() == pytest.approx(depth)
    before = t < t_on - 0.01
    assert np.all(o[before] <= 0.0) and o[before].min() == pytest.approx(-hover)  # above the plan first
    assert np.all(o[(t > t_on + ramp) & (t < t_off - ramp)] == pytest.approx(depth))
    v = np.gradient(o, t)
    assert np.interp(t_on, t, v) > 0.08 and np.interp(t_off, t, v) < -0.08  # about 0.09 m/s, not from rest
    a = np.gradient(v, t)
    assert np.abs(a).max() < 5.77 * (hover + depth) / ramp**2 * 1.01  # C2, the quintic's peak
    # Two strokes too close for both hover phases: the first stays at the hover, the second adds
    # its press to it without a rise of its own.
    first = swoop_offset(t, 0.3, 0.5, depth, hover, ramp, hover_s, x_in, x_out, back=False)
    second = swoop_offset(t, 0.6, 0.8, depth, hover, ramp, hover_s, x_in, x_out, rise=False)
    both = first + second
    assert np.all(both[(t > 0.54) & (t < 0.56)] == pytest.approx(-hover))
    assert np.interp(0.6, t, both) == pytest.approx(x_in, abs=2e-7) and both[-1] == pytest.approx(0.0)


def test_the_writing_force_is_fed_forward_where_the_interface_has_a_torque_channel(real_run):
    spec, sim, plan, res = real_run
    from robots.pen_lift import pressing_force

    ctrl = sim.describe()["controller"]
    assert ctrl["contact_feedforward"] is (spec.name != "ur5e")  # servoj has no torque channel
    tau = sim._press.contact_torques(res.q_cmd, res.pen_down)
    assert np.all(tau[~res.pen_down] == 0.0) and np.all(np.any(tau[res.pen_down] != 0.0, axis=1))
    # Virtual work: tau . dq = -F n . (tip displacement), the arm pushing down with the force the
    # holder writes with (checked against forward kinematics).
    s = sim.settings
    force = pressing_force(s.holder, s.contact, s.pen_down_depth_m)
    assert 1.1 < force < 1.3  # 1.22 N for the default holder pressed 3 mm
    k = int(np.flatnonzero(res.pen_down)[10])
    dq = 1e-6 * np.linspace(1.0, -0.5, spec.dof)
    tips = sim.tip_positions(np.stack([res.q_cmd[k] + dq, res.q_cmd[k] - dq]))
    dz = float((tips[0] - tips[1]) @ spec.writing_area.normal) / 2.0
    assert float(tau[k] @ dq) == pytest.approx(-force * dz, rel=1e-4)
