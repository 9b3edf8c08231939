"""Kinematic patrol simulation for tests and benchmarks: agents fly straight lines at their waypoint speed between
waypoints of their latest assignment and report observations to a Planner, which runs every planning period.

Not a vehicle model (that is uas_sim): it isolates the planner's own efficiency from control and dynamics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .assignment import Waypoint
from .metrics import coverage_fraction
from .planner import AgentObservation, Planner


@dataclass
class SimAgent:
    agent_id: int
    x: float
    y: float
    path: list[Waypoint] = field(default_factory=list)
    vx: float = 0.0
    vy: float = 0.0

    def fly(self, dt: float) -> list[tuple[float, float, float]]:
        """Advance dt [s] along the path, through as many waypoints as the step reaches; returns the waypoints
        passed as (time into the step [s], x, y) so that the state stream can include the turns."""
        left, self.vx, self.vy = dt, 0.0, 0.0
        corners = []
        while self.path and left > 0.0:
            w = self.path[0]
            d = math.hypot(w.x - self.x, w.y - self.y)
            step = w.speed * left
            if d > 0.0:
                self.vx, self.vy = w.speed * (w.x - self.x) / d, w.speed * (w.y - self.y) / d
            if step >= d:
                self.x, self.y = w.x, w.y
                left -= d / w.speed
                self.path.pop(0)
                corners.append((dt - left, self.x, self.y))
            else:
                self.x += (w.x - self.x) * step / d
                self.y += (w.y - self.y) * step / d
                left = 0.0
        return corners


@dataclass
class SimResult:
    times: list[float]
    fractions: list[float]
    planner: Planner


def simulate(planner: Planner, agents: list[SimAgent], t_end: float, dt: float = 0.5,
             stop_at: float | None = None, t0: float = 0.0, events=None) -> SimResult:
    """Run until t_end [s] (or until the coverage fraction of the visible cells >= stop_at).
    `events(t, planner, agents)` is called before each planning step (to kill agents, change tracks...).
    Returns the coverage-fraction series (over Planner.visible() cells)."""
    t, next_plan = t0, t0
    times, fractions = [], []
    layout, visible = planner.layout, planner.visible()
    for a in agents:
        planner.observe(AgentObservation(a.agent_id, (a.x, a.y, planner.mission.altitude), t))
    while t <= t_end + 1e-9:
        if t >= next_plan - 1e-9:
            if events is not None:
                events(t, planner, agents)
            out = planner.step(t)
            for a in agents:
                if a.agent_id in out.assignments:
                    a.path = list(out.assignments[a.agent_id].waypoints)
            next_plan += planner.config.period
            if planner.layout is not layout:            # re-decomposed: other cells are visible
                layout, visible = planner.layout, planner.visible()
        times.append(t)
        fractions.append(coverage_fraction(planner.grid, within=visible))
        if stop_at is not None and fractions[-1] >= stop_at:
            break
        for a in agents:
            z = planner.mission.altitude
            for tc, x, y in a.fly(dt):       # states at the turns: as if published at a high rate
                if tc < dt:
                    planner.observe(AgentObservation(a.agent_id, (x, y, z), t + tc, (a.vx, a.vy, 0.0)))
            planner.observe(AgentObservation(a.agent_id, (a.x, a.y, z), t + dt, (a.vx, a.vy, 0.0)))
        t += dt
    return SimResult(times, fractions, planner)
