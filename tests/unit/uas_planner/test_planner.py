"""The planning cycle: decay re-queues corridors, agent loss redistributes, strategic deconfliction, revisions,
restart recovery."""

import math

import pytest
import shapely

from uas_planner.assignment import TaskKind
from uas_planner.config import CoverageArea, PlannerConfig
from uas_planner.forecast import ForecastTrack
from uas_planner.planner import AgentObservation, CorridorStatus, Planner
from uas_sim.traffic.prediction import TrackState

AREA = CoverageArea(((0, 0), (200, 0), (200, 100), (0, 100)))
CFG = PlannerConfig(sensor_range=20.0, orientation_deg=0.0, refresh_time=100.0, speed=10.0, agent_timeout=2.0,
                    forecast_radius=30.0, forecast_horizon=60.0)


def _track(tid, pos, vel, stamp=0.0, category=7):
    """A track as the planner gets it (uas_planner/conversions.py): 10 m / 1 m/s bounds, a rotorcraft."""
    return ForecastTrack(tid, TrackState(pos, vel, [10.0, 10.0, 8.0], [1.0, 1.0, 0.5], category, False, stamp))


def _planner(cfg=CFG, t=0.0):
    return Planner(cfg, cfg.mission(AREA), t)


def _obs(a, x, y, t, **kw):
    return AgentObservation(a, (x, y, 30.0), t, **kw)


def _fly_corridor(p, a, c, t0, reverse=False):
    """Feed states of agent a flying corridor c end to end at 10 m/s; returns the end time."""
    (x0, y0), (x1, y1) = (c.end, c.start) if reverse else (c.start, c.end)
    n = max(2, math.ceil(c.length / 10.0))
    for i in range(n + 1):
        f = i / n
        p.observe(_obs(a, x0 + f * (x1 - x0), y0 + f * (y1 - y0), t0 + f * c.length / 10.0))
    return t0 + c.length / 10.0


def test_decay_requeues_a_covered_corridor():
    p = _planner()
    c = p.corridors[2]
    t = _fly_corridor(p, 0, c, 0.0)
    info = {i.corridor.id: i for i in p.corridor_map(t).corridors}
    assert info[c.id].status is CorridorStatus.COVERED
    assert 100.0 <= info[c.id].deadline <= t + 100.0      # decays from the first-covered 95 % of its cells
    assert info[0].status is CorridorStatus.UNCOVERED
    later = info[c.id].deadline + 1.0
    assert {i.corridor.id: i for i in p.corridor_map(later).corridors}[c.id].status is CorridorStatus.DECAYED
    # with every other corridor fresh, the decayed one is queued again as COVER work
    for other in p.corridors.values():
        if other.id != c.id:
            _fly_corridor(p, 10 + other.id, other, later - 50.0)
    p.observe(_obs(1, c.start[0], c.start[1] + 1.0, later))
    out = p.step(later)
    task = p.plans[1].tasks[0]
    assert task.corridor_id == c.id and task.kind is TaskKind.COVER
    assert out.assignments[1].corridor_ids[0] == c.id


@pytest.mark.parametrize("how", ["timeout", "disabled", "liveliness"])
def test_lost_agent_corridors_redistributed_within_one_period(how):
    p = _planner(PlannerConfig(**{**CFG.__dict__, "tasks_per_agent": 1}))
    p.observe(_obs(0, 0.0, 10.0, 0.0))
    p.observe(_obs(1, 0.0, 30.0, 0.0))
    p.step(0.0)
    lost_task = p.plans[1].tasks[0].corridor_id
    t = 0.0
    # agent 0 is busy on its corridor; agent 1 stops (times out) / reports DISABLED / loses liveliness
    for k in range(1, 4):
        t = float(k)
        p.observe(_obs(0, 10.0 * k, 10.0, t))
        if how == "disabled":
            p.observe(_obs(1, 0.0, 30.0, t, available=False))
        elif how == "liveliness" and k == 1:
            p.set_alive(1, False)
        out = p.step(t)
        if out.lost:
            break
    assert out.lost == (1,)
    assert t <= (CFG.agent_timeout + CFG.period if how == "timeout" else CFG.period)
    assert 1 not in p.plans
    info = {i.corridor.id: i for i in out.map.corridors}
    assert info[lost_task].assigned_agent in (-1, 0)          # open again (taken by agent 0 when it needs work)


def test_redistribution_reaches_the_survivor():
    """Two corridors, two agents: the lost agent's corridor becomes the survivor's next task in the same cycle."""
    area = CoverageArea(((0, 0), (200, 0), (200, 40), (0, 40)))
    cfg = PlannerConfig(**{**CFG.__dict__, "tasks_per_agent": 2})
    p = Planner(cfg, cfg.mission(area), 0.0)
    p.observe(_obs(0, 0.0, 10.0, 0.0))
    p.observe(_obs(1, 0.0, 30.0, 0.0))
    p.step(0.0)
    mine = {t.corridor_id for t in p.plans[1].tasks}
    assert mine.isdisjoint(t.corridor_id for t in p.plans[0].tasks)
    p.observe(_obs(0, 5.0, 10.0, 3.0))
    out = p.step(3.0)                                 # agent 1 silent for 3 s > 2 s timeout
    assert out.lost == (1,)
    assert mine & {t.corridor_id for t in p.plans[0].tasks}
    assert 0 in out.assignments


def test_bad_observations_rejected_and_state_kept():
    p = _planner()
    assert p.observe(_obs(0, 10.0, 10.0, 5.0)) is None
    assert p.observe(_obs(0, math.nan, 10.0, 6.0)) == "non-finite position/velocity/stamp"
    assert p.observe(_obs(0, 1e12, 10.0, 6.0)) == "implausible position/velocity"
    assert p.observe(_obs(0, 50.0, 10.0, 4.0)) == "out-of-order stamp"
    assert p.agents[0].obs.position[0] == 10.0


def test_revision_changes_only_when_the_path_changes():
    p = _planner(PlannerConfig(**{**CFG.__dict__, "tasks_per_agent": 1}))
    p.observe(_obs(0, -5.0, 10.0, 0.0))
    out = p.step(0.0)
    rev = out.assignments[0].revision
    c = p.corridors[p.plans[0].tasks[0].corridor_id]
    p.observe(_obs(0, c.start[0] + 10.0, c.start[1], 1.0))          # entered: the path only got shorter
    assert 0 not in p.step(1.0).assignments
    p.observe(_obs(0, c.end[0], c.end[1], 20.0))                     # end reached: a new corridor
    out = p.step(20.0)
    assert out.assignments[0].revision == rev + 1
    # a restarted planner continues above the revision the agent reports
    q = _planner()
    q.observe(_obs(0, 0.0, 10.0, 30.0, plan_revision=41))
    assert q.step(30.0).assignments[0].revision == 42


def test_forecast_moves_the_agent_out_and_the_corridors_come_back():
    """A helicopter forecast over the east of a long area: the agent sweeping a corridor there is moved out (its
    current task dropped) to corridors that stay clear; the map's keep-out shows the forecast; when the track is
    gone, the east corridors are given again."""
    area = CoverageArea(((0, 0), (2000, 0), (2000, 100), (0, 100)))
    cfg = PlannerConfig(**{**CFG.__dict__, "orientation_deg": 90.0})
    p = Planner(cfg, cfg.mission(area), 0.0)
    p.observe(_obs(0, 1750.0, 0.0, 0.0))
    p.step(0.0)
    assert min(p.corridors[t.corridor_id].start[0] for t in p.plans[0].tasks) > 1600.0
    p.set_tracks([_track("h1", (1850.0, 50.0, 30.0), (0.0, 0.0, 0.0), 1.0)], 1.0)
    p.observe(_obs(0, 1750.0, 10.0, 1.0))
    out = p.step(1.0)
    assert p.moved_out == 1 and out.map.keepout and p.deferred
    first = p.corridors[p.plans[0].tasks[0].corridor_id]
    assert p.plans[0].tasks and first.start[0] < 1600.0     # west of the forecast: clear while it is swept
    assert not p.leg_clear(first.id, 50.0, 61.0)            # ... but not a minute later (the forecast grows)
    # an agent left without a clear corridor inside the forecast is sent to the nearest point outside it
    x, y = p._refuges(1.0, {0: (1850.0, 50.0)})[0]
    assert not p.keepout.contains(shapely.Point(x, y)) and x < 1850.0
    p.set_tracks([], 2.0)
    p.observe(_obs(0, 1700.0, 10.0, 2.0))
    p.step(2.0)
    assert p.forecast is None and not p.step(2.0).map.keepout


def test_state_file_roundtrip(tmp_path):
    p = _planner()
    p.observe(_obs(0, 0.0, 10.0, 0.0))
    p.observe(_obs(1, 200.0, 90.0, 0.0))
    p.step(0.0)
    _fly_corridor(p, 0, p.corridors[0], 0.0)
    p.observe(_obs(1, 195.0, 90.0, 20.0))
    p.step(20.0)
    path = tmp_path / "state.json"
    p.save(str(path), 20.0)
    q = Planner.load(str(path), CFG, 25.0)
    assert q.recovered_from == "file" and q.map_revision > p.map_revision
    assert q.mission == p.mission
    assert q.corridor_times() == p.corridor_times()
    assert {a: [(t.corridor_id, t.exit) for t in pl.tasks] for a, pl in q.plans.items()} == \
        {a: [(t.corridor_id, t.exit) for t in pl.tasks] for a, pl in p.plans.items()}
    q.observe(_obs(1, 200.0, 90.0, 25.0))
    assert q.step(25.0).assignments[1].revision > p.plans[1].revision
    with pytest.raises(ValueError, match="another run"):
        Planner.load(str(path), CFG, 5.0)                 # a clock that restarted: the file is from another run
    path.write_text("{not json")
    with pytest.raises(ValueError, match="state_file"):
        Planner.load(str(path), CFG, 0.0)


def test_agent_already_flying_a_corridor_keeps_it():
    """Restart without a state file: an agent moving along a corridor continues it in its direction of motion."""
    p = _planner()
    c = p.corridors[3]
    x, y = c.point_at(c.u0 + 80.0)
    p.observe(AgentObservation(0, (x, y, 30.0), 0.0, velocity=(-10.0, 0.0, 0.0)))
    p.step(0.0)
    t = p.plans[0].tasks[0]
    assert p.adopted == 1 and t.corridor_id == c.id and t.entered and t.exit == c.start


def test_set_mission_replaces_map_and_requeues():
    p = _planner()
    p.observe(_obs(0, 0.0, 10.0, 0.0))
    p.step(0.0)
    rev = p.map_revision
    m = CFG.mission(CoverageArea(((0, 0), (100, 0), (100, 100), (0, 100))))
    assert p.set_mission(m, 1.0) > rev
    out = p.step(1.0)
    assert 0 in out.assignments
    assert all(w.x <= 100.0 + 1e-9 for w in out.assignments[0].waypoints)


def test_dropped_tasks_publish_a_hold():
    """A forecast over the whole area defers every corridor: the agent is told to hold (empty path), not left
    flying its old path; when the aircraft has gone, it gets corridors again."""
    p = _planner()
    p.observe(_obs(0, 0.0, 10.0, 0.0))
    assert p.step(0.0).assignments[0].waypoints
    p.set_tracks([_track("ac1", (100.0, 50.0, 30.0), (0.0, 0.0, 0.0), 1.0)], 1.0)
    p.observe(_obs(0, 5.0, 10.0, 1.0))
    out = p.step(1.0)
    assert p.corridors and out.assignments[0].waypoints == ()
    assert all(t == math.inf for t in p.deferred.values())   # a hovering helicopter: not clear within the horizon
    p.set_tracks([], 2.0)
    p.observe(_obs(0, 5.0, 10.0, 2.0))
    assert p.step(2.0).assignments[0].waypoints


def test_geos_failure_on_a_layout_retries_snapped_then_keeps_the_previous_layout(monkeypatch):

    import uas_planner.planner as planner_module

    p = _planner()
    before = dict(p.corridors)
    real = planner_module.decompose_cells
    calls = []

    def flaky(free, *args, **kwargs):
        calls.append(free)
        if len(calls) == 1:
            raise shapely.errors.GEOSException("TopologyException: side location conflict")
        return real(free, *args, **kwargs)

    monkeypatch.setattr(planner_module, "decompose_cells", flaky)
    p._layout(remap=True)  # first attempt fails, the 1 cm snapped retry succeeds
    assert len(calls) == 2 and p.layout_errors == 0 and p.corridors

    def broken(free, *args, **kwargs):
        raise shapely.errors.GEOSException("TopologyException")

    monkeypatch.setattr(planner_module, "decompose_cells", broken)
    revision = p.map_revision
    p._layout(remap=True)  # both fail: the previous layout stays, counted, no exception
    assert p.layout_errors == 1 and p.map_revision == revision
    assert set(p.corridors) == set(before)
