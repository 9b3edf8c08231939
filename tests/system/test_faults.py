"""Fault injection across real processes (issue #9, item 2): small accelerated scenarios, one fault each.

Every test writes a small scenario (3 agents 62 m apart, a 150 m x 40 m area of north-south corridors, RTF 2.5),
runs it with the launcher's own `plan_processes` / `ProcessSet` (recorder, traffic, planner, reach, agents, clock:
real OS processes), injects the fault while watching sim time through the launcher's `RunMonitor`, and asserts on
what the nodes published, read back from the run's recording (log time = sim time). Wall-clock figures are sim
time / RTF (DDS liveliness leases are wall time). docs/faults-and-multihost.md lists what each test shows.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import yaml

from uas_bringup.launch_plan import plan_processes
from uas_bringup.launcher import ProcessSet, prepare_run_dir
from uas_bringup.monitor import RunMonitor
from uas_bringup.scenario import parse_scenario
from uas_msgs.msg import AgentState, Corridor, CorridorMap, ReachTube
from uas_sim import qos
from uas_sim.recorder_node import decoded
from uas_sim.ros_env import ros_environment

pytestmark = pytest.mark.system
RTF = 2.5
DOMAIN = int(os.environ.get("UAS_FAULT_DOMAIN") or 60 + os.getpid() % 20)  # 60-79; concurrent runs must not share
STARTUP_TIMEOUT_S = 90.0
# a departure far east, flying away: a real track that never comes near the agents (well clear is 610 m)
FAR_RUNWAY = {"name": "09", "threshold": [2500, 600, 0], "course_deg": 90.0, "length": 2000.0}
FAR_DEPARTURE = [{"kind": "departure", "runway": "09", "start_time": 0.0, "category": "small", "icao": 0x4CA2D1,
                  "callsign": "EXS41K"}]


def scenario_data(name: str, *, duration: float = 40.0, flights: list | None = None, faults: list | None = None,
                  nodes: dict | None = None) -> dict:
    """A parse_scenario-valid small scenario: 3 agents south of a 150 m x 40 m area (6 corridors)."""
    return {
        "schema_version": 1, "name": name, "origin": {"lat": 52.46, "lon": 5.52, "alt": 0.0},
        "duration": duration, "real_time_factor": RTF, "seed": 3,
        "area": {"polygon": [[-75, -20], [75, -20], [75, 20], [-75, 20]], "sensor_range": 25.0,
                 "orientation_deg": 90.0, "decay_time": 60.0, "patrol_altitude": 8.0},
        "agents": {"count": 3, "start_line": [[-62, -24], [62, -24]]},
        "traffic": {"runways": [FAR_RUNWAY], "flights": flights or []},
        "safety": {"uncertified": True},  # the Hummingbird has no valid tracking-error certificate
        "faults": faults or [], "nodes": nodes or {},
    }


def t_of(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class FaultRun:
    """One run of real processes, driven from the test: start, wait for sim time, kill/restart, read back."""

    def __init__(self, data: dict, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                 without: frozenset[str] = frozenset()) -> None:
        src = tmp_path / f"{data['name']}.yaml"
        src.write_text(yaml.safe_dump(data))
        self.scenario = parse_scenario(data, source=str(src))
        self.specs = plan_processes(self.scenario, without=without)
        self.run_dir, params = prepare_run_dir(self.scenario, tmp_path / "run", self.specs)
        self.recording = self.run_dir / "recording.mcap"
        env = ros_environment(DOMAIN)
        for k, v in env.items():  # the monitor's context reads the domain at init; restored at teardown
            monkeypatch.setenv(k, v)
        self.procs = ProcessSet(env, self.run_dir / "logs", params)
        self.monitor = RunMonitor(self.scenario)
        self.events: dict[str, float] = {}   # what the test did, at which sim time
        self.heard: dict[str, float] = {}    # node kind -> sim time of its last message seen by the monitor
        for kind, topic, cls in (("planner", "/planner/corridors", CorridorMap),
                                 ("reach", "/reach/tubes", ReachTube)):
            self.monitor.node.create_subscription(cls, topic, lambda _m, k=kind: self._heard(k), qos.newest())
        self.wall: dict[str, float] = {}     # ... and at which monotonic wall time

    def _heard(self, kind: str) -> None:
        self.heard[kind] = self.monitor.sim_time

    def published_since(self, kind: str, sim_t: float) -> bool:
        return self.heard.get(kind, -1.0) > sim_t

    def start(self) -> None:
        for spec in self.specs[:-1]:
            self.procs.start(spec)
        expected = {s.fqn for s in self.specs[:-1]}
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while not expected <= self.monitor.node_fqns():
            self.monitor.spin(0.1)
            assert not self.procs.dead_unexpectedly(), self.logs()
            assert time.monotonic() < deadline, f"not up: {sorted(expected - self.monitor.node_fqns())}"
        self.procs.start(self.specs[-1])

    def run_until(self, sim_t: float, wall_timeout: float = 60.0) -> None:
        deadline = time.monotonic() + wall_timeout
        while self.monitor.sim_time < sim_t:
            self.monitor.spin(0.05)
            assert not self.procs.dead_unexpectedly(), "a process died:\n" + self.logs()
            assert time.monotonic() < deadline, f"sim time {self.monitor.sim_time:.1f} < {sim_t} after " \
                f"{wall_timeout} s wall"

    def spin_for(self, seconds: float) -> None:
        """Process callbacks for `seconds` of wall time (spin_once returns at the first callback)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.monitor.spin(min(0.05, max(0.0, end - time.monotonic())))

    def mark(self, what: str) -> None:
        self.events[what], self.wall[what] = self.monitor.sim_time, time.monotonic()

    def kill(self, kind: str, ident: int = 0) -> None:
        proc = self.procs.find(kind, ident)
        assert proc is not None, f"no running {kind}{ident}"
        self.procs.kill(proc)
        self.mark(f"kill {proc.spec.label}")

    def restart(self, kind: str) -> None:
        """Start the process of `kind` again and wait until it publishes again (its node in the graph is not enough:
        the constructor may still be loading)."""
        spec = next(s for s in self.specs if s.kind == kind)
        self.mark(f"restart {kind}")
        self.procs.start(spec)
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while not self.published_since(spec.kind, self.events[f"restart {kind}"]):
            self.monitor.spin(0.1)
            assert not self.procs.dead_unexpectedly(), self.logs()
            assert time.monotonic() < deadline, f"{spec.fqn} not back"
        self.mark(f"{kind} back")

    def alive(self) -> list[str]:
        return [p.spec.label for p in self.procs.running if p.popen.poll() is None]

    def stop(self) -> None:
        self.monitor.close()
        self.procs.stop_all()

    def logs(self, lines: int = 25) -> str:
        return "\n".join(f"----- {p.spec.label} (exit {p.popen.poll()}) -----\n{p.tail(lines)}"
                         for p in self.procs.running)

    def log(self, label: str) -> str:
        return (self.run_dir / "logs" / f"{label}.log").read_text(errors="replace")

    def messages(self, *topics: str) -> list[tuple[float, str, object]]:
        """(log time = sim time [s], topic, message) of the recording, in log order."""
        return [(rec.log_time_ns * 1e-9, rec.topic, msg) for rec, msg in decoded(str(self.recording), list(topics))]


@pytest.fixture
def fault_run(tmp_path, monkeypatch, request):
    runs: list[FaultRun] = []

    def make(data: dict, **kw) -> FaultRun:
        run = FaultRun(data, tmp_path, monkeypatch, **kw)
        runs.append(run)
        run.start()
        return run
    yield make
    for run in runs:
        logs = run.logs(40)
        run.stop()
        rep = getattr(request.node, "rep_call", None)
        if rep is not None and rep.failed:
            print(logs)


def states_by_agent(run: FaultRun) -> dict[int, list[tuple[float, AgentState]]]:
    out: dict[int, list] = defaultdict(list)
    for t, _topic, m in run.messages(*(f"/uav{a.agent_id}/state" for a in run.scenario.agents)):
        out[m.agent_id].append((t, m))
    return out


def diagnostics(run: FaultRun, name: str) -> list[tuple[float, dict[str, str]]]:
    return [(t, {kv.key: kv.value for kv in s.values}) for t, _tp, m in run.messages("/diagnostics")
            for s in m.status if s.name == name]


# ---------------------------------------------------------------------------------------------------------------
def test_agent_killed_corridors_redistributed_and_reach_drops_it_after_its_state_times_out(fault_run):
    run = fault_run(scenario_data("fault_agent", duration=60.0))
    run.run_until(20.0)
    run.kill("agent", 1)
    run.run_until(run.events["kill agent1"] + 25.0)
    run.stop()
    t_kill = run.events["kill agent1"]
    maps = [(t, m) for t, _tp, m in run.messages("/planner/corridors")]
    before = next(m for t, m in reversed(maps) if t < t_kill)
    owned = {c.corridor_id for c in before.corridors if c.assigned_agent == 1}
    assert owned, "agent 1 had corridors before it was killed"
    # the planner notices (no corridor assigned to agent 1 any more) and opens its corridors to the survivors
    t_lost = next(t for t, m in maps if t > t_kill and all(c.assigned_agent != 1 for c in m.corridors))
    states = states_by_agent(run)
    last_state = max(t_of(s.header.stamp) for _t, s in states[1])
    print(f"agent 1 (corridors {sorted(owned)}) killed at sim {t_kill:.2f} s (last state {last_state:.2f} s); "
          f"dropped by the planner at {t_lost:.2f} s ({(t_lost - t_kill) / RTF:.2f} s wall at the nominal RTF)")
    # Two paths drop it: the liveliness lease (1 s wall, usually first) and `agent_timeout` (2 s of sim time since
    # its last state). The second is sim time, so it holds however loaded the host: every map the planner computes
    # later than that excludes agent 1 (the wall-time lease is not asserted — in CI a starved planner once computed
    # no map for 2.3 s and then reported all three agents lost at once)
    agent_timeout = 2.0  # planner config agent_timeout
    # (a map is stamped after its step, so the first map stamped past the timeout may have been computed before it;
    # the second was computed after the first was stamped)
    late = [m for _t, m in maps if t_of(m.header.stamp) > last_state + agent_timeout + 0.01]
    assert len(late) >= 2, "no corridor maps after agent_timeout"
    assert all(c.assigned_agent != 1 for m in late[1:] for c in m.corridors), \
        "the planner must drop a dead agent within agent_timeout"
    assert all(c.assigned_agent != 1 for t, m in maps if t >= t_lost for c in m.corridors)
    assert "agent 1 lost" in run.log("planner")
    # the survivors' assignments change, and agent 1's corridors go to them
    assigns = [(t, m) for t, tp, m in run.messages("/uav0/assignment", "/uav2/assignment") if t > t_kill]
    assert assigns and min(t for t, _m in assigns) <= t_lost + 0.5
    taken = {c.corridor_id: c.assigned_agent for t, m in maps if t >= t_lost for c in m.corridors
             if c.corridor_id in owned and c.assigned_agent in (0, 2)}
    assert taken, f"none of agent 1's corridors {sorted(owned)} was assigned to a survivor"
    assert set(taken) <= {c for _t, m in assigns for c in m.corridor_ids}
    covered_after = {c.corridor_id for t, m in maps if t > t_lost for c in m.corridors
                     if c.status == c.STATUS_COVERED and t_of(c.last_covered) > t_lost}
    assert covered_after, "coverage must continue after the agent is lost"
    assert max(t for t, _s in states[1]) <= t_kill + 0.5
    assert all(s[-1][1].mode == AgentState.MODE_PATROL or s[-1][1].mode == AgentState.MODE_EMERGENCY_AVOID
               for i, s in states.items() if i != 1)
    # reach: the dead agent's tube is predicted while its last state is younger than state_timeout (1 s), then
    # dropped (docs/reachability.md); the survivors' tubes go on
    tubes = [m for _t, _tp, m in run.messages("/reach/tubes") if m.owner_kind == m.OWNER_AGENT]
    last_tube_1 = max(t_of(m.header.stamp) for m in tubes if m.owner_id == 1)
    print(f"agent 1 last state stamp {last_state:.2f} s, last tube {last_tube_1:.2f} s")
    assert last_state - 0.05 <= last_tube_1 <= last_state + 1.0 + 0.25
    # every reach cycle within state_timeout of the last state still predicts agent 1 (not dropped at once); the
    # cycle runs on wall time in the node's worker, so a loaded host may leave fewer cycles in that window
    cycles = {t_of(m.header.stamp) for m in tubes if last_state + 0.05 < t_of(m.header.stamp) < last_state + 0.9}
    with_1 = {t_of(m.header.stamp) for m in tubes if m.owner_id == 1}
    assert cycles, "no reach cycle within 0.9 s of sim time after the agent's last state"
    assert cycles <= with_1, f"cycles without the dead agent's tube before state_timeout: {sorted(cycles - with_1)}"
    assert max(t_of(m.header.stamp) for m in tubes if m.owner_id == 0) > t_kill + 20.0


def half_width(zonotope) -> float:
    """Largest half-width of a zonotope's interval hull [m] (sum of |generators| per row)."""
    n, m = len(zonotope.center), zonotope.num_generators
    return max(sum(abs(g) for g in zonotope.generators[i * m:(i + 1) * m]) for i in range(n))


def horizontal_area(zonotope) -> float:
    """Area of a zonotope's horizontal (x, y) projection [m²]: 4 Σ_{i<j} |det(g_i, g_j)| over its generators. The
    reach node keeps, per interval, whichever of two sound aircraft sets is smaller by this measure, so it grows with
    the age of a coasting track where a half-width may not (the choice can switch to a set that is smaller in area
    but wider along an axis: CI of 2026-12-17)."""
    m = zonotope.num_generators
    gx, gy = np.asarray(zonotope.generators[:m]), np.asarray(zonotope.generators[m:2 * m])
    return 4.0 * float(np.abs(np.outer(gx, gy) - np.outer(gy, gx))[
        np.triu_indices(m, 1)].sum())


def test_traffic_feed_stops_tracks_coast_with_growing_tubes_then_agents_hold(fault_run):
    run = fault_run(scenario_data("fault_traffic", duration=60.0, flights=FAR_DEPARTURE))
    run.run_until(16.0)
    run.kill("traffic")
    run.run_until(run.events["kill traffic"] + 14.0)
    run.stop()
    t_kill = run.events["kill traffic"]
    tracks = [t for t, _tp, m in run.messages("/traffic/tracks") if m.tracks]
    assert tracks and max(tracks) <= t_kill + 0.1
    # reach: the track coasts, its tube's initial set grows with the age of the track, until track_timeout (10 s)
    # (computed tubes only: a grown cached tube of a period that overran its budget is wider than the next computed
    # one, so fallbacks on a loaded host would break the monotonicity below without anything being wrong)
    aircraft = [m for _t, _tp, m in run.messages("/reach/tubes") if m.owner_kind == m.OWNER_AIRCRAFT]
    tubes = [(t_of(m.header.stamp), half_width(m.sets[0]), horizontal_area(m.sets[0])) for m in aircraft
             if not m.conservative_fallback]
    last_track = max(tracks)
    # (the last fed tubes: in CI a stalled host once left no computed tube in the last 2 s before the kill)
    before = [(w, a) for t, w, a in tubes if t <= last_track][-5:]
    coast = sorted((t - last_track, w, a) for t, w, a in tubes if t > last_track + 0.5)
    assert before, "no computed aircraft tube while the feed was up"
    assert coast, "no computed aircraft tube while the track coasted"
    print(f"aircraft tube half-width: {max(w for w, _a in before):.0f} m fed, {coast[0][1]:.0f} m -> "
          f"{coast[-1][1]:.0f} m coasting {coast[0][0]:.1f}..{coast[-1][0]:.1f} s")
    assert coast[-1][1] > max(w for w, _a in before) + 50.0
    areas = [a for _age, _w, a in coast]
    assert all(b >= a * (1 - 1e-9) for a, b in itertools.pairwise(areas)), areas
    # dropped after track_timeout (10 s): the last tube of the track, computed or grown from the cache, is at most
    # 10 s (+ one period of stamping slack) after its last report, and a late one exists
    ages = [t_of(m.header.stamp) - last_track for m in aircraft if t_of(m.header.stamp) > last_track]
    assert 8.0 <= max(ages) <= 10.5, "the coasting track is dropped after track_timeout (10 s)"
    # agents: fly on while the track coasts, then hold (DISABLED, cause traffic lost) — never patrol on. Timed by the
    # agents' own stamps: on a loaded CI host the recorder received a state sent 5 s after the kill at 0.05 s, and
    # an agent stalled past both timeouts holds with cause "link lost" (checked first), the same fail-safe
    for i, states in states_by_agent(run).items():
        after = [s for _t, s in states if t_of(s.header.stamp) > t_kill]
        first = next(s for s in after if s.mode == AgentState.MODE_DISABLED)
        t_hold = t_of(first.header.stamp)
        print(f"agent {i}: DISABLED ({first.mode_cause}) {t_hold - t_kill:.1f} s after the feed stopped")
        assert first.mode_cause.startswith("traffic lost") or first.mode_cause.startswith("link lost")
        assert 2.0 <= t_hold - t_kill <= 6.0                      # traffic_timeout 3 s (link_timeout 5 s, stalled)
        held = [s for s in after if t_of(s.header.stamp) > t_hold]
        assert all(s.mode == AgentState.MODE_DISABLED for s in held)
        last = held[-1]
        assert last.position.z > 5.0 and math.hypot(last.velocity.x, last.velocity.y) < 0.5   # holding in the air


def test_reach_killed_agents_fly_conservatively_and_say_so(fault_run):
    run = fault_run(scenario_data("fault_reach", duration=60.0))
    run.run_until(16.0)
    run.kill("reach")
    run.run_until(run.events["kill reach"] + 8.0)
    run.stop()
    t_kill = run.events["kill reach"]
    reach_timeout = 2.0  # modes.reach_timeout (controller.yaml)
    for i, states in states_by_agent(run).items():
        fed = [s for t, s in states if t_kill - 5.0 < t < t_kill]
        assert any(s.health == AgentState.HEALTH_OK for s in fed)  # (a loaded host may miss a check or two)
        late = [s for t, s in states if t > t_kill + reach_timeout + 1.0]
        assert late and all(s.health == AgentState.HEALTH_DEGRADED and "no tube checks" in s.health_detail
                            for s in late)
        assert all(s.mode in (AgentState.MODE_PATROL, AgentState.MODE_EMERGENCY_AVOID) for s in late)
        speeds = [math.hypot(s.velocity.x, s.velocity.y) for s in late[len(late) // 2:]
                  if s.mode == AgentState.MODE_PATROL]
        assert speeds, "no PATROL samples late after the kill"
        p90 = float(np.percentile(speeds, 90))
        print(f"agent {i}: degraded after the reach node died, ground speed p90 {p90:.2f}, max {max(speeds):.2f} m/s")
        # degraded_speed_scale x max_speed (+ tracking); p90, as a stalled host makes the tracker catch up briefly
        assert p90 <= 0.5 * 5.0 + 0.5
        diags = [d for t, d in diagnostics(run, f"agent{i}") if t > t_kill + reach_timeout + 1.0]
        assert diags and all(d.get("mode") for d in diags)
    levels = [s.level for t, _tp, m in run.messages("/diagnostics") if t > t_kill + reach_timeout + 1.0
              for s in m.status if s.name.startswith("agent")]
    assert levels and all(lv == b"\x01" or lv == 1 for lv in levels)   # WARN: conservative behaviour


def test_planner_killed_and_restarted_agents_keep_flying_and_the_map_is_recovered(fault_run, tmp_path):
    state_file = tmp_path / "planner_state.json"
    run = fault_run(scenario_data("fault_planner", duration=60.0,
                                  nodes={"planner": {"state_file": str(state_file), "state_save_period": 2.0}}))
    run.run_until(18.0)
    run.kill("planner")
    saved_at = json.loads(state_file.read_text())["saved_at"]   # the dead planner's last save [sim s]
    run.run_until(run.events["kill planner"] + 6.0)
    run.restart("planner")
    run.run_until(run.events["planner back"] + 10.0)
    run.stop()
    t_kill, t_restart = run.events["kill planner"], run.events["restart planner"]
    maps = [(t, m) for t, _tp, m in run.messages("/planner/corridors")]
    before = next(m for t, m in reversed(maps) if t < t_kill)
    after = [(t, m) for t, m in maps if t > t_restart]
    assert after, "the restarted planner publishes its map"
    assert not [t for t, _m in maps if t_kill + 0.5 < t < t_restart]
    # agents keep flying their last assignment while the planner is down (transient_local assignments)
    for i, states in states_by_agent(run).items():
        gap = [s for t, s in states if t_kill + 0.5 < t < t_restart]   # (an assignment may be in flight at t_kill)
        rev = gap[0].plan_revision if gap else -1
        assert gap and all(s.plan_revision == rev and s.mode in (AgentState.MODE_PATROL,
                                                                 AgentState.MODE_EMERGENCY_AVOID) for s in gap)
        moved = math.dist((gap[0].position.x, gap[0].position.y), (gap[-1].position.x, gap[-1].position.y))
        print(f"agent {i}: flew {moved:.1f} m on revision {rev} while the planner was down")
        assert moved > 5.0
        assert states[-1][1].mode in (AgentState.MODE_PATROL, AgentState.MODE_EMERGENCY_AVOID)
    # the restarted planner recovered its map from the state file and says so (log and diagnostics)
    log = run.log("planner")
    assert "recovered from state file" in log, log[-2000:]
    diag = [d for t, d in diagnostics(run, "planner") if t > t_restart]
    assert diag and diag[-1]["recovered_from"] == "file"
    first = after[0][1]
    assert first.revision >= before.revision
    kept = {c.corridor_id: t_of(c.last_covered) for c in before.corridors if c.status == c.STATUS_COVERED}
    assert kept, "some corridor was covered before the planner was killed"
    # the file holds the map of the planner's last save (every state_save_period of its own cycles, which lag the
    # clock on a loaded host): coverage gained after that save is lost (CI saw a corridor covered at 12.9 s come
    # back uncovered after a kill at 18 s, and 12.30 s restored for a corridor re-covered at 12.50 s). What the
    # planner had published before the save must survive, unchanged or newer — not every coverage *stamped* before
    # it: a state stamped 12.90 s was processed after a save at 15.00 s that held 12.83 s (CI, loaded host).
    final = after[-1][1]
    again = {c.corridor_id: (c.status, t_of(c.last_covered)) for c in final.corridors}
    print(f"covered before the kill {kept} (last save {saved_at:.2f} s, kill at {t_kill:.2f} s); after the "
          f"restart {again}")
    assert t_kill - 2.0 - 5.0 < saved_at <= t_kill + 1e-6    # state_save_period 2 s, plus a lag of a few seconds
    at_save = next(m for t, m in reversed(maps) if t < t_kill and t_of(m.header.stamp) <= saved_at + 1e-6)
    saved = {c.corridor_id: t_of(c.last_covered) for c in at_save.corridors if c.status == c.STATUS_COVERED}
    assert saved, "some corridor was covered more than one save period before the kill"
    assert all(again[k][0] == Corridor.STATUS_COVERED and again[k][1] >= v - 1e-6
               for k, v in saved.items()), "coverage state survives the restart"
    # and the run continues: assignments from the new planner, corridors assigned to the live agents
    assert {c.assigned_agent for _t, m in after[-3:] for c in m.corridors} - {-1} <= {0, 1, 2}
    assert any(c.assigned_agent >= 0 for c in after[-1][1].corridors)


# ---------------------------------------------------------------------------------------------------------------
NAN, HUGE = float("nan"), 1e12
BAD_REVISION = 9999  # carried by every bad assignment: it must never become an agent's plan revision
FAKE_STATE_REVISION = 7777  # marks the bad AgentStates of the burst in the recording (they are not the agents')


def bad_inputs(now_stamp) -> list[tuple[str, object]]:
    """(topic, message) of the burst: NaN, huge values, unknown ids and wrong frames on every input topic."""
    from geometry_msgs.msg import Point
    from std_msgs.msg import Header

    from uas_msgs.msg import Assignment, ModeCommand, TrafficTrack, TrafficTracks, TubeAlert, Waypoint

    def header(frame: str = "world") -> Header:
        return Header(stamp=now_stamp, frame_id=frame)

    def state(agent_id: int, xyz, frame: str = "world") -> AgentState:
        return AgentState(header=header(frame), agent_id=agent_id, mode=AgentState.MODE_PATROL,
                          position=Point(x=xyz[0], y=xyz[1], z=xyz[2]), plan_revision=FAKE_STATE_REVISION)

    def track(track_id: int, xyz, sigma: float = 1.0) -> TrafficTrack:
        t = TrafficTrack(track_id=track_id, position=Point(x=xyz[0], y=xyz[1], z=xyz[2]), last_update=now_stamp)
        t.position_sigma.x = t.position_sigma.y = t.position_sigma.z = sigma
        return t

    def assignment(agent_id: int, xyz, frame: str = "world") -> Assignment:
        return Assignment(header=header(frame), agent_id=agent_id, revision=BAD_REVISION,
                          waypoints=[Waypoint(position=Point(x=xyz[0], y=xyz[1], z=xyz[2]), speed=4.0)])

    out: list[tuple[str, object]] = []
    for i in (0, 1):
        out += [(f"/uav{i}/state", state(i, (NAN, 0.0, 8.0))), (f"/uav{i}/state", state(i, (HUGE, -HUGE, 8.0))),
                (f"/uav{i}/state", state(77, (0.0, 0.0, 8.0))), (f"/uav{i}/state", state(i, (900.0, 900.0, 8.0),
                                                                                         "base_link"))]
        out += [(f"/uav{i}/assignment", assignment(i, (NAN, 0.0, 8.0))),
                (f"/uav{i}/assignment", assignment(i, (HUGE, 0.0, 8.0))),
                (f"/uav{i}/assignment", assignment(42, (0.0, 0.0, 8.0))),
                (f"/uav{i}/assignment", assignment(i, (500.0, 500.0, 8.0), "base_link"))]
        out += [(f"/uav{i}/alert", TubeAlert(header=header(), agent_id=42, severity=3)),
                (f"/uav{i}/alert", TubeAlert(header=header(), agent_id=i, severity=200)),
                (f"/uav{i}/alert", TubeAlert(header=header(), agent_id=i, severity=3, other_kind=9)),
                (f"/uav{i}/alert", TubeAlert(header=header("base_link"), agent_id=i, severity=3))]
        out += [(f"/uav{i}/mode_cmd", ModeCommand(header=header(), command=c)) for c in (0, 99, 255)]
    out += [("/traffic/tracks", TrafficTracks(header=header(), tracks=[track(500, (NAN, 0.0, 100.0))])),
            ("/traffic/tracks", TrafficTracks(header=header(), tracks=[track(501, (HUGE, HUGE, HUGE))])),
            ("/traffic/tracks", TrafficTracks(header=header(), tracks=[track(502, (0.0, 0.0, 50.0), sigma=-5.0)])),
            ("/traffic/tracks", TrafficTracks(header=header(), tracks=[track(503, (10.0, 0.0, 50.0)),
                                                                       track(503, (20.0, 0.0, 50.0))])),
            ("/traffic/tracks", TrafficTracks(header=header("base_link"), tracks=[track(504, (0.0, 0.0, 8.0))]))]
    return out


def bad_areas():
    from geometry_msgs.msg import Point32, Polygon

    from uas_msgs.srv import SetCoverageArea

    def req(ring, sensor_range=25.0, decay=60.0, alt=8.0):
        return SetCoverageArea.Request(area=Polygon(points=[Point32(x=x, y=y) for x, y in ring]),
                                       sensor_range=sensor_range, decay_time=decay, patrol_altitude=alt)
    square = [(-50.0, -50.0), (50.0, -50.0), (50.0, 50.0), (-50.0, 50.0)]
    return [req([(NAN, 0.0), (10.0, 0.0), (0.0, 10.0)]), req([(0, 0), (10, 10), (10, 0), (0, 10)]),  # bow tie
            req(square, sensor_range=-1.0), req(square, sensor_range=NAN), req(square, decay=0.0),
            req([(-HUGE, -HUGE), (HUGE, -HUGE), (HUGE, HUGE), (-HUGE, HUGE)]), req([(0.0, 0.0), (1.0, 1.0)])]


def call(run: FaultRun, client, request, timeout: float = 20.0):
    deadline = time.monotonic() + timeout
    assert client.wait_for_service(timeout_sec=timeout)
    future = client.call_async(request)
    while not future.done():
        run.monitor.spin(0.05)
        assert time.monotonic() < deadline, f"no response from {client.srv_name}"
    return future.result()


def test_bad_message_burst_nothing_crashes_last_good_state_holds_rejections_counted(fault_run):
    from rclpy.qos import QoSProfile

    from uas_msgs.srv import SetAgentMode, SetCoverageArea

    run = fault_run(scenario_data("fault_burst", duration=60.0, flights=FAR_DEPARTURE))
    run.run_until(14.0)
    node = run.monitor.node
    profiles = {"state": qos.periodic(), "assignment": qos.latched(), "alert": qos.events(),
                "mode_cmd": qos.events(), "tracks": qos.periodic()}
    burst = bad_inputs(builtin_now(run))
    pubs = {}
    for topic, msg in burst:
        if topic not in pubs:
            pubs[topic] = node.create_publisher(type(msg), topic, profiles.get(topic.rsplit("/", 1)[-1],
                                                                                QoSProfile(depth=10)))

    def unmatched() -> list[str]:   # every subscriber of the topic (recorder, nodes) matched our publisher
        return [t for t, p in pubs.items()
                if p.get_subscription_count() < max(2, len(node.get_subscriptions_info_by_topic(t)))]
    deadline = time.monotonic() + 15.0
    while unmatched():
        run.monitor.spin(0.05)
        assert time.monotonic() < deadline, unmatched()
    map_before = run.monitor.coverage
    run.mark("burst")
    for _repeat in range(5):
        for topic, msg in bad_inputs(builtin_now(run)):
            if not topic.endswith("/assignment"):
                pubs[topic].publish(msg)
        run.spin_for(0.05)
    # latched, depth 1 at the subscriber: one at a time, and three rounds, as a stalled agent process reads only
    # the newest (CI lost agent 1's single "assignment for another agent" under load)
    for _repeat in range(3):
        for topic, msg in bad_inputs(builtin_now(run)):
            if topic.endswith("/assignment"):
                pubs[topic].publish(msg)
                run.spin_for(0.3)
    area = node.create_client(SetCoverageArea, "/planner/set_coverage_area")
    answers = [call(run, area, r) for r in bad_areas()]
    mode = node.create_client(SetAgentMode, "/uav0/set_mode")
    mode_answers = [call(run, mode, SetAgentMode.Request(command=c)) for c in (0, 77, 255)]
    run.mark("burst done")
    run.run_until(run.events["burst done"] + 6.0)
    alive = run.alive()
    run.stop()
    # nothing crashed
    assert set(alive) >= {"traffic", "planner", "reach", "agent0", "agent1", "agent2", "clock", "recorder"}
    assert not [a for a in answers if a.accepted], [a.reason for a in answers]
    assert all(a.reason for a in answers)
    assert not [a for a in mode_answers if a.accepted]
    # the last good state holds: agents on their planner assignments, inside the area, in the air
    t0 = run.events["burst"]
    by_agent = states_by_agent(run)
    for i in (0, 1, 2):
        states = [(t, s) for t, s in by_agent[i] if s.plan_revision != FAKE_STATE_REVISION]
        after = [s for t, s in states if t > t0]
        assert after and all(s.plan_revision != BAD_REVISION for _t, s in states), f"agent {i} took a bad plan"
        assert all(s.mode in (AgentState.MODE_PATROL, AgentState.MODE_EMERGENCY_AVOID) for s in after), \
            {s.mode_cause for s in after}
        assert all(abs(s.position.x) < 100 and abs(s.position.y) < 60 and s.position.z > 4.0 for s in after)
    maps = [m for t, _tp, m in run.messages("/planner/corridors") if t > t0]
    assert maps and all(len(m.corridors) == 6 and len(m.area.points) == 4 for m in maps)
    assert run.monitor.coverage >= map_before
    tubes = [m for t, _tp, m in run.messages("/reach/tubes") if t > t0]
    assert tubes and all(m.owner_id in (0, 1, 2) for m in tubes if m.owner_kind == m.OWNER_AGENT)
    assert all(abs(c) < 1e5 for m in tubes for z in m.sets for c in z.center)
    assert not [m.owner_id for m in tubes if m.owner_kind == m.OWNER_AIRCRAFT and m.owner_id >= 500]
    # the rejections are counted in /diagnostics
    for name, needle in (("planner", ""), ("reach", "rejected["), ("agent0", "rejected: "),
                         ("agent1", "rejected: ")):
        last = [d for t, d in diagnostics(run, name) if t > run.events["burst done"]][-1]
        counters = {k: v for k, v in last.items() if needle in k and k not in (
            "recovered_from", "map_revision", "corridors", "agents", "cycle_ms")}
        print(f"{name}: {counters}")
        assert counters, f"{name} shows no rejection counters: {last}"
        if name.startswith("agent"):
            causes = {k.split(": ", 1)[1].split(":")[0] for k in counters}
            assert causes >= {"assignment", "alert", "mode command", "neighbour state", "tracks"}, causes
            assert {k for k in counters if k.startswith("rejected: assignment")} >= {
                f"rejected: assignment: {c}" for c in ("non-finite waypoint", "implausible waypoint",
                                                       "assignment for another agent",
                                                       "assignment in frame other than world")}


def builtin_now(run: FaultRun):
    """The current sim time as a stamp (the bad messages are current: rejected for what they say, not their age)."""
    from builtin_interfaces.msg import Time

    sec = math.floor(run.monitor.sim_time)
    return Time(sec=sec, nanosec=int((run.monitor.sim_time - sec) * 1e9))
