"""Planner node in-process on the harness clock, with kinematic agents simulated by the test (patrol_sim.SimAgent):
agent discovery and assignment, coverage progress, agent loss, SetCoverageArea validation, restart recovery."""

from __future__ import annotations

import math

import pytest
import yaml
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point32, Polygon
from visualization_msgs.msg import MarkerArray

from uas_msgs.msg import AgentState, Assignment, Corridor, CorridorMap, Obstacle, TrafficTrack, TrafficTracks
from uas_msgs.srv import SetCoverageArea
from uas_planner.assignment import Waypoint
from uas_planner.patrol_sim import SimAgent
from uas_planner.planner_node import PlannerNode
from uas_sim import qos

AREA = {"polygon": [[0, 0], [200, 0], [200, 100], [0, 100]],
        "obstacles": [{"name": "tower", "kind": "tower", "footprint": [[90, 40], [110, 40], [110, 60], [90, 60]],
                       "height": 30.0}],
        "sensor_range": 20.0, "orientation_deg": 0.0, "decay_time": 300.0, "patrol_altitude": 30.0}
DT = 0.25


class World:
    """A planner node plus a probe playing N agents (states out, assignments in) and a corridor-map listener."""

    def __init__(self, ros, n, state_file="", starts=None, **params):
        self.ros = ros
        self.state_file = state_file
        self.probe = ros.helper_node("probe")
        self.sims = [SimAgent(i, *(starts[i] if starts else (0.0, 10.0 + 30.0 * i))) for i in range(n)]
        self.state_pubs = {i: self.probe.create_publisher(AgentState, f"/uav{i}/state", qos.periodic())
                           for i in range(n)}
        self.assignments: dict[int, list[Assignment]] = {i: [] for i in range(n)}
        for i in range(n):
            self.probe.create_subscription(Assignment, f"/uav{i}/assignment", self._on_assignment, qos.latched())
        self.maps: list[CorridorMap] = []
        self.probe.create_subscription(CorridorMap, "/planner/corridors", self.maps.append, qos.latched())
        self.markers: list[MarkerArray] = []
        self.probe.create_subscription(MarkerArray, "/planner/planner/markers", self.markers.append, qos.newest())
        self.client = self.probe.create_client(SetCoverageArea, "/planner/set_coverage_area")
        self.silent: set[int] = set()
        self.node = None
        self.params = params
        self.start_planner()

    def start_planner(self):
        self.node = self.ros.add(PlannerNode(**self.ros.node_kwargs(
            namespace="planner", area_yaml=yaml.safe_dump(AREA), state_file=self.state_file, period=1.0,
            agent_timeout=2.0, speed=10.0, state_save_period=1.0, **self.params)))
        self.publish_states()
        self.ros.spin_until(lambda: (self.node._discover(), len(self.node.agents) == len(self.sims))[1],
                            what="planner discovering the agents")

    def stop_planner(self):
        self.ros.executor.remove_node(self.node)
        self.ros.nodes.remove(self.node)
        self.node.destroy_node()

    def _on_assignment(self, msg):
        self.assignments[msg.agent_id].append(msg)
        self.sims[msg.agent_id].path = [Waypoint(w.position.x, w.position.y, w.position.z, w.speed, w.corridor_id)
                                        for w in msg.waypoints]

    def publish_states(self, mode=AgentState.MODE_PATROL):
        sec, frac = divmod(self.ros.now, 1.0)
        for a in self.sims:
            if a.agent_id in self.silent:
                continue
            m = AgentState(agent_id=a.agent_id, mode=mode)
            m.header.stamp = Time(sec=int(sec), nanosec=int(frac * 1e9))
            m.position.x, m.position.y, m.position.z = a.x, a.y, 30.0
            m.velocity.x, m.velocity.y = a.vx, a.vy
            m.plan_revision = self.assignments[a.agent_id][-1].revision if self.assignments[a.agent_id] else 0
            self.state_pubs[a.agent_id].publish(m)

    def run(self, seconds):
        for _ in range(round(seconds / DT)):
            for a in self.sims:
                if a.agent_id not in self.silent:
                    a.fly(DT)
            self.publish_states()
            self.ros.step(DT)

    def call(self, req):
        self.ros.spin_until(lambda: self.client.service_is_ready(), what="service")
        fut = self.client.call_async(req)
        self.ros.spin_until(fut.done, what="service response")
        return fut.result()


def _statuses(cmap):
    return [c.status for c in cmap.corridors]


def test_agents_discovered_assigned_and_coverage_progresses(ros):
    w = World(ros, 2)
    w.run(2.0)
    assert all(w.assignments[i] for i in range(2)), "every agent gets an assignment"
    first = [w.assignments[i][-1].corridor_ids[0] for i in range(2)]
    assert first[0] != first[1]
    cmap = w.maps[-1]
    assert cmap.sensor_range == 20.0 and len(cmap.corridors) >= 5 and cmap.obstacles[0].kind == Obstacle.KIND_TOWER
    assert w.markers and any(m.ns == "corridors" for m in w.markers[-1].markers)
    w.run(40.0)
    assert Corridor.STATUS_COVERED in _statuses(w.maps[-1])
    assert w.node.planner.recovered_from == "agents"


def test_lost_agent_corridors_are_redistributed(ros):
    w = World(ros, 2)
    w.run(3.0)
    w.silent.add(1)                                   # agent 1 stops publishing
    w.run(2.0 + 1.0 + 2 * DT)                         # agent_timeout + one planning period
    cmap = w.maps[-1]
    assert all(c.assigned_agent != 1 for c in cmap.corridors)
    assert 1 not in w.node.planner.plans


def test_disabled_agent_is_dropped_at_once(ros):
    w = World(ros, 1)
    w.run(2.0)
    for _ in range(round(1.0 / DT) + 1):
        w.publish_states(mode=AgentState.MODE_DISABLED)
        ros.step(DT)
    assert all(c.assigned_agent != 0 for c in w.maps[-1].corridors)


def _request(area=((0, 0), (100, 0), (100, 80), (0, 80)), obstacles=(), sensor=20.0, decay=100.0, alt=30.0):
    def poly(ring):
        return Polygon(points=[Point32(x=float(x), y=float(y)) for x, y in ring])
    req = SetCoverageArea.Request(area=poly(area), sensor_range=sensor, orientation_deg=90.0, decay_time=decay,
                                  patrol_altitude=alt)
    req.obstacles = [Obstacle(name=f"o{i}", kind=Obstacle.KIND_HANGAR, footprint=poly(o), height=10.0)
                     for i, o in enumerate(obstacles)]
    return req


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"area": ((0, 0), (100, 80), (100, 0), (0, 80))}, "area.boundary"),           # self-intersecting
    ({"area": ((0, 0), (math.nan, 0), (100, 80))}, "area.boundary"),
    ({"sensor": 0.0}, "sensor_range"),
    ({"sensor": 500.0}, "sensor_range"),
    ({"obstacles": [((150, 10), (160, 10), (160, 20))]}, "area.obstacles[0]"),
    ({"decay": -1.0}, "refresh_time"),
])
def test_invalid_coverage_area_refused_and_map_kept(ros, kwargs, field):
    w = World(ros, 1)
    w.run(1.0)
    before = w.node.planner.mission
    resp = w.call(_request(**kwargs))
    assert not resp.accepted and field in resp.reason
    assert w.node.planner.mission == before
    w.run(1.0)
    assert w.maps[-1].sensor_range == 20.0 and len(w.maps[-1].area.points) == 4


def test_valid_coverage_area_replaces_the_map(ros):
    w = World(ros, 1)
    w.run(1.0)
    old = w.maps[-1].revision
    resp = w.call(_request(obstacles=[((40, 30), (60, 30), (60, 50), (40, 50))]))
    assert resp.accepted and resp.reason == "" and resp.revision > old
    w.run(1.0)
    cmap = w.maps[-1]
    assert cmap.orientation_deg == 90.0 and cmap.decay_time == 100.0 and len(cmap.obstacles) == 1
    assert all(p.x <= 100.0 for c in cmap.corridors for p in (c.start, c.end))
    assert all(wp.position.x <= 100.0 for wp in w.assignments[0][-1].waypoints)


def test_bad_agent_state_rejected_and_counted(ros):
    w = World(ros, 1)
    w.run(1.0)
    bad = AgentState(agent_id=0, mode=AgentState.MODE_PATROL)
    bad.header.stamp = Time(sec=int(ros.now) + 1)
    bad.position.x = math.nan
    w.state_pubs[0].publish(bad)
    wrong = AgentState(agent_id=7, mode=AgentState.MODE_PATROL)
    w.state_pubs[0].publish(wrong)
    w.run(1.0)
    assert w.node.rejected.get("agent state: non-finite position/velocity/stamp") == 1
    assert w.node.rejected.get("agent_id does not match topic") == 1
    assert math.isfinite(w.node.planner.agents[0].obs.position[0])


def test_restart_recovers_from_state_file_or_agents(ros, tmp_path):
    path = str(tmp_path / "planner_state.json")
    w = World(ros, 2, state_file=path)
    w.run(30.0)
    times = w.node.planner.corridor_times()
    rev = w.maps[-1].revision
    w.stop_planner()
    w.run(2.0)                                        # agents keep flying their last assignment meanwhile
    n_before = [len(w.assignments[i]) for i in range(2)]
    w.start_planner()
    assert w.node.planner is None                     # built at its first period, when the sim clock runs
    w.run(1.0 + DT)
    assert w.node.planner.recovered_from == "file"
    assert w.node.planner.corridor_times().keys() == times.keys()
    assert all(w.node.planner.corridor_times()[c] >= t for c, t in times.items())
    w.run(1.0)
    assert w.maps[-1].revision > rev
    assert all(len(w.assignments[i]) > n_before[i] for i in range(2))
    assert all(w.assignments[i][-1].revision > w.assignments[i][n_before[i] - 1].revision for i in range(2))
    # no file: the map comes from area_yaml and the agents keep the corridor they are flying
    w.stop_planner()
    w.state_file = str(tmp_path / "absent" / "none.json")
    w.start_planner()
    w.run(1.0 + DT)
    assert w.node.planner.recovered_from == "agents" and w.node.planner.adopted >= 1


def test_traffic_track_is_forecast_in_the_corridor_map(ros):
    """The planner forecasts the track (strategic deconfliction): the map's keep-out shows where it is expected
    over the next minute; corridors are not cut, they are scheduled around it."""
    w = World(ros, 1, forecast_radius=25.0)
    before = len(w.maps[-1].corridors) if w.maps else None
    w.run(1.0)
    pub = w.probe.create_publisher(TrafficTracks, "/traffic/tracks", qos.periodic())
    ros.spin_until(lambda: pub.get_subscription_count() == 1, what="tracks matching")
    trk = TrafficTrack(track_id=7, cooperative=False)
    trk.position.x, trk.position.y, trk.position.z = 60.0, -800.0, 40.0     # low, northbound over the area
    trk.velocity.y = 30.0
    msg = TrafficTracks(tracks=[trk])
    msg.header.stamp = Time(sec=int(ros.now))
    pub.publish(msg)
    w.run(1.5)
    cmap = w.maps[-1]
    assert cmap.keep_out and cmap.keep_out[0].kind == Obstacle.KIND_KEEP_OUT and cmap.corridors
    assert before is None or len(cmap.corridors) == before
    assert w.node.planner.forecast is not None
