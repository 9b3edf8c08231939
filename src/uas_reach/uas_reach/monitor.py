"""ReachMonitor: the reach node's core — latest agent states and tracks in, all tubes and conflicts out, per period.

Why a core class: the node only converts messages and publishes; everything that decides (staleness, tubes, the
deadline and the fallback, conflict bookkeeping) is here and tested without ROS.

Fallback (issue 6): if the period's budget runs out, the objects not yet computed keep their previous tube,
re-gridded to the new period and *grown*: each new interval takes the convex hull of the cached sets that overlap
it; intervals beyond the cached horizon take the last cached set grown by the speed bound times the extra time
(plus twice the tracking-error box for agents). Cached tubes remain sound: they enclose every motion from an older
state, which includes the motion from the current one.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from uas_reach.aircraft import AircraftModelConfig, AircraftTrack, aircraft_tube
from uas_reach.collision import CollisionConfig, Conflict, Cylinder, check_all
from uas_reach.config import ReachConfig
from uas_reach.models import (
    AgentSnapshot,
    KinematicEnvelope,
    TrackingErrorBound,
    agent_tube,
    step_times,
)
from uas_reach.tube import ReachTube


def regrid_grown(tube: ReachTube, now: float, n_steps: int, dt: float, speed: np.ndarray, extra: np.ndarray):
    """A cached tube on the grid starting at ``now`` (module docstring); ``speed`` (3,) [m/s], ``extra`` (3,) [m]."""
    sets = []
    for t0, t1 in step_times(n_steps, dt, offset=now):
        idx = np.flatnonzero((tube.times[:, 1] > t0) & (tube.times[:, 0] < t1))
        covered = idx.size and tube.times[idx[0], 0] <= t0 and tube.times[idx[-1], 1] >= t1
        if covered:
            z = tube.sets[idx[0]]
            for k in idx[1:]:
                z = z.convex_hull(tube.sets[k])
        else:
            z = tube.sets[-1].add_box(speed * max(0.0, t1 - tube.t_end) + extra)
        sets.append(z.reduce(8))
    return ReachTube(step_times(n_steps, dt, offset=now), sets)


@dataclass
class CycleResult:
    now: float
    agent_tubes: dict[int, ReachTube]
    aircraft_tubes: dict[int, ReachTube]
    fallback: set[tuple[str, int]]  # ("agent" | "aircraft", id) whose tube is a grown cached one
    conflicts: list[Conflict]
    cleared: list[tuple[int, int, int]]  # (agent id, other id, other kind) whose conflict ended this period
    compute_time: float  # s (wall)
    overrun: bool  # the budget ran out (some tubes are fallbacks) or the whole cycle exceeded the period


@dataclass
class ReachMonitor:
    cfg: ReachConfig
    agent_envelope: KinematicEnvelope
    aircraft_model: AircraftModelConfig
    agents: dict[int, AgentSnapshot] = field(default_factory=dict)
    tracks: dict[int, AircraftTrack] = field(default_factory=dict)
    _cache: dict[tuple[str, int], ReachTube] = field(default_factory=dict)
    _active: set[tuple[int, int, int]] = field(default_factory=set)

    def __post_init__(self) -> None:
        c = self.cfg
        self.error = TrackingErrorBound(
            c.tracking_error_horizontal, c.tracking_error_vertical, c.tracking_error_velocity, c.tracking_error_velocity
        )
        self.collision = CollisionConfig(
            Cylinder(c.agent_separation, c.agent_separation_vertical),
            Cylinder(c.well_clear_horizontal, c.well_clear_vertical),
            Cylinder(c.nmac_horizontal, c.nmac_vertical),
            int(c.polygon_half_sides),
            math.ceil(min(c.agent_horizon, c.horizon) / c.time_step - 1e-9),
        )

    def update_agent(self, snap: AgentSnapshot) -> bool:
        """Keep the newest state per agent; False (rejected) if older than the one held."""
        old = self.agents.get(snap.agent_id)
        if old is not None and snap.stamp < old.stamp:
            return False
        self.agents[snap.agent_id] = snap
        return True

    def update_tracks(self, tracks: list[AircraftTrack]) -> None:
        for t in tracks:
            old = self.tracks.get(t.track_id)
            if old is None or t.stamp >= old.stamp:
                self.tracks[t.track_id] = t

    def drop_stale(self, now: float) -> list[tuple[str, int]]:
        gone = [("agent", i) for i, s in self.agents.items() if now - s.stamp > self.cfg.state_timeout]
        gone += [("aircraft", i) for i, t in self.tracks.items() if now - t.stamp > self.cfg.track_timeout]
        for kind, i in gone:
            (self.agents if kind == "agent" else self.tracks).pop(i, None)
            self._cache.pop((kind, i), None)
        return gone

    def cycle(self, now: float, deadline: float | None = None) -> CycleResult:
        """All tubes on the grid starting at ``now`` and all pair checks; ``deadline`` is a perf_counter time."""
        start = time.perf_counter()
        deadline = start + self.cfg.budget_fraction * self.cfg.period if deadline is None else deadline
        self.drop_stale(now)
        c, n = self.cfg, self.cfg.n_steps
        fallback: set[tuple[str, int]] = set()
        a_tubes: dict[int, ReachTube] = {}
        c_tubes: dict[int, ReachTube] = {}
        env = self.agent_envelope
        a_speed = np.array([env.max_speed, env.max_speed, max(env.max_climb, env.max_descent)])
        jobs = [("aircraft", i) for i in self.tracks] + [("agent", i) for i in self.agents]  # aircraft first
        for key in jobs:
            kind, i = key
            out = c_tubes if kind == "aircraft" else a_tubes
            if time.perf_counter() > deadline and key in self._cache:
                if kind == "aircraft":
                    e = self.aircraft_model.envelope(self.tracks[i].category)
                    speed, extra = np.array([e.max_speed, e.max_speed, max(e.max_climb, e.max_descent)]), 0.0
                else:
                    speed, extra = a_speed, 2 * self.error.position
                out[i] = regrid_grown(self._cache[key], now, n, c.time_step, speed, np.zeros(3) + extra)
                fallback.add(key)
                continue
            if kind == "aircraft":
                tube = aircraft_tube(self.tracks[i], now, n, c.time_step, self.aircraft_model)
            else:
                tube = agent_tube(self.agents[i], env, self.error, now, n, c.time_step)
            out[i] = tube
            self._cache[key] = tube
        conflicts = check_all(a_tubes, c_tubes, self.collision)
        active = {(cf.agent_id, cf.other_id, int(cf.other_kind)) for cf in conflicts}
        cleared = sorted(self._active - active)
        self._active = active
        elapsed = time.perf_counter() - start
        overrun = bool(fallback) or elapsed > c.period
        return CycleResult(now, a_tubes, c_tubes, fallback, conflicts, cleared, elapsed, overrun)
