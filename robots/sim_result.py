"""One simulated run's samples (:class:`SimResult`), split out of :mod:`robots.simulate` (which
re-exports it)."""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

from robots.measure import runs
from robots.sim_settings import SimSettings

__all__ = ["PER_SAMPLE", "SimResult"]


PER_SAMPLE = {"per_sample": True}
"""Field metadata of :class:`SimResult`: an array with one row per sample (cut by :meth:`SimResult.slice`)."""


@dataclass(frozen=True, eq=False)
class SimResult:
    """One simulated run, sampled at every step (S samples, ``times = k dt``).

    Attributes
    ----------
    robot : str
    joint_names : tuple[str, ...]
    times : np.ndarray
        (S,) s.
    q : np.ndarray
        (S, n) simulated joint positions (rad).
    q_cmd : np.ndarray
        (S, n) commanded positions (the plan plus the pen-down press, rad).
    q_plan : np.ndarray
        (S, n) planned positions (rad).
    tip : np.ndarray
        (S, 3) simulated pen-tip positions (m, world).
    planned_tip : np.ndarray
        (S, 3) planned pen-tip positions (m, world; on the paper while the pen is down).
    contact_force : np.ndarray
        (S,) normal contact force on the pen tip (N).
    in_contact : np.ndarray
        (S,) bool, ``contact_force > ink_force_n``.
    pen_down : np.ndarray
        (S,) bool, the plan's pen flag.
    ink : list of np.ndarray
        The ink strokes: the tip's track (M_i, 3) (m, world) over each run of contact.
    ink_times : list of np.ndarray
        (M_i,) times of the ink samples (s).
    duration : float
        Duration of the trajectory (s); the run lasts ``duration + settle_s``.
    wall_time_s : float
        Wall time of the physics (Drake's ``AdvanceTo``), s.
    real_time_rate : float
        Simulated time / ``wall_time_s``.
    cpu_time_s : float
        CPU time of the physics (the process's), which other jobs on the machine do not
        inflate.
    post_time_s : float
        Wall time of preparing the commands and, after the run, of reading the contact forces
        from the monitor's copies of the contact results and of the forward kinematics.
    settings : SimSettings
    v : np.ndarray or None
        (S, n) joint velocities (rad/s), with ``record=True``.
    tau : np.ndarray or None
        (S, n) torques the drives applied (the commanded ones, saturated; N m) over the step
        that starts at each sample, with ``record=True``.
    tau_cmd : np.ndarray or None
        (S, n) the controller's commanded torques before saturation (N m).
    effort_limit : np.ndarray or None
        (n,) the drives' torque limits (N m).
    """

    robot: str
    joint_names: tuple[str, ...]
    times: np.ndarray = field(metadata=PER_SAMPLE)
    q: np.ndarray = field(metadata=PER_SAMPLE)
    q_cmd: np.ndarray = field(metadata=PER_SAMPLE)
    q_plan: np.ndarray = field(metadata=PER_SAMPLE)
    tip: np.ndarray = field(metadata=PER_SAMPLE)
    planned_tip: np.ndarray = field(metadata=PER_SAMPLE)
    contact_force: np.ndarray = field(metadata=PER_SAMPLE)
    in_contact: np.ndarray = field(metadata=PER_SAMPLE)
    pen_down: np.ndarray = field(metadata=PER_SAMPLE)
    ink: list[np.ndarray]
    ink_times: list[np.ndarray]
    duration: float
    wall_time_s: float
    real_time_rate: float
    cpu_time_s: float
    post_time_s: float
    settings: SimSettings
    v: np.ndarray | None = field(default=None, metadata=PER_SAMPLE)
    tau: np.ndarray | None = field(default=None, metadata=PER_SAMPLE)
    tau_cmd: np.ndarray | None = field(default=None, metadata=PER_SAMPLE)
    effort_limit: np.ndarray | None = None

    @property
    def n_samples(self) -> int:
        return len(self.times)

    @property
    def strokes_planned(self) -> int:
        """Number of pen-down runs of the plan."""
        return len(runs(self.pen_down))

    @property
    def strokes_drawn(self) -> int:
        """Number of separate ink strokes (runs of contact)."""
        return len(self.ink)

    def slice(self, a: int, b: int) -> SimResult:
        """The part ``[a, b)`` of the run: every per-sample field (those marked
        :data:`PER_SAMPLE`, so a new one is cut too) and the ink drawn between its first and
        last sample's times; the other fields are kept."""
        t0, t1 = float(self.times[a]), float(self.times[b - 1])
        ink, ink_t = [], []
        for pts, ts in zip(self.ink, self.ink_times):
            keep = (ts >= t0 - 1e-12) & (ts <= t1 + 1e-12)
            if np.count_nonzero(keep) >= 1:
                ink.append(pts[keep])
                ink_t.append(ts[keep])
        cut = {
            f.name: getattr(self, f.name)[a:b]
            for f in fields(self)
            if f.metadata.get("per_sample") and getattr(self, f.name) is not None
        }
        return replace(self, ink=ink, ink_times=ink_t, **cut)
