"""End-to-end on the kinematic simulation: first full coverage near the lower bound, continuous patrol keeps
idleness bounded by the decay time, and losing an agent mid-run still completes coverage."""

import random

import pytest

from uas_planner.config import CoverageArea, PlannerConfig
from uas_planner.metrics import coverage_lower_bound, first_full_coverage, idleness
from uas_planner.patrol_sim import SimAgent, simulate
from uas_planner.planner import Planner

RECT = CoverageArea(((0, 0), (400, 0), (400, 160), (0, 160)))
CFG = PlannerConfig(sensor_range=20.0, orientation_deg=0.0, speed=10.0, refresh_time=1e6)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_first_full_coverage_close_to_lower_bound(n):
    p = Planner(CFG, CFG.mission(RECT), 0.0)
    rng = random.Random(n)
    agents = [SimAgent(i, rng.uniform(0, 400), rng.uniform(0, 160)) for i in range(n)]
    r = simulate(p, agents, 2000.0, stop_at=1.0)
    t_full = first_full_coverage(r.times, r.fractions)
    lb = coverage_lower_bound(p.grid.free_area, n, 20.0, 10.0)
    assert t_full is not None and lb <= t_full <= 1.5 * lb


def test_continuous_patrol_bounds_idleness():
    cfg = PlannerConfig(sensor_range=20.0, orientation_deg=0.0, speed=10.0, refresh_time=120.0)
    p = Planner(cfg, cfg.mission(RECT), 0.0)
    agents = [SimAgent(0, 0.0, 0.0), SimAgent(1, 400.0, 160.0)]
    worst = []

    def sample(t, planner, _agents):
        if t >= 300.0:
            worst.append(idleness(planner.grid, t).worst)

    simulate(p, agents, 900.0, events=sample)
    # one sweep of the whole area by two agents takes ~170 s; no cell may wait much longer than two sweeps
    assert max(worst) < 2 * 170.0 + 60.0
    assert all(i.status.name != "UNCOVERED" for i in p.corridor_map(900.0).corridors)


def test_coverage_completes_after_losing_an_agent():
    p = Planner(CFG, CFG.mission(RECT), 0.0)
    agents = [SimAgent(i, 0.0, 20.0 + 40.0 * i) for i in range(3)]

    def kill(t, _planner, ags):
        if t >= 40.0 and len(ags) == 3:
            ags.pop()                                 # agent 2 stops publishing

    r = simulate(p, agents, 2000.0, stop_at=1.0, events=kill)
    assert r.fractions[-1] == 1.0
    assert 2 not in p.plans
