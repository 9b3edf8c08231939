"""Traffic node in-process on the harness clock: fixed-rate TrafficTracks with the periodic QoS, markers,
diagnostics, combined sources (scripted + replay + MAVLink in), agents out as ADSB_VEHICLE, config errors, and a
dead feed noticed through liveliness."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from pymavlink import mavutil
from rclpy.event_handler import SubscriptionEventCallbacks
from visualization_msgs.msg import Marker, MarkerArray

from uas_msgs.msg import AgentState, SimTruth, TrafficTrack, TrafficTracks
from uas_sim import qos, truth
from uas_sim.traffic.traffic_node import TrafficNode

T0 = 1000.0  # the harness clock starts here; scripted flights are in sim time
AIRPORT = {
    "runways": [{"name": "28", "threshold": [1500.0, 0.0, 0.0], "course_deg": 280.0, "length": 2500.0}],
    "flights": [
        {
            "kind": "approach",
            "runway": "28",
            "category": "large",
            "icao": 0x4B1801,
            "callsign": "SWR1",
            "start_time": T0 - 60.0,
        },
        {
            "kind": "crossing",
            "category": "light",
            "cooperative": False,
            "start": [-6000.0, 4000.0, 900.0],
            "course_deg": 90.0,
            "start_time": T0 - 1.0,
        },
    ],
}
ORIGIN = [47.4647, 8.5492, 0.0]


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Probe:
    def __init__(self, ros):
        self.node = ros.helper_node("probe")
        self.tracks: list[TrafficTracks] = []
        self.markers: list[MarkerArray] = []
        self.diag: list[DiagnosticArray] = []
        self.liveliness_lost = 0
        events = SubscriptionEventCallbacks(liveliness=self._liveliness)
        self.node.create_subscription(
            TrafficTracks, "/traffic/tracks", self.tracks.append, qos.periodic(), event_callbacks=events
        )
        self.node.create_subscription(MarkerArray, "/traffic/traffic/markers", self.markers.append, qos.newest())
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diag.append, qos.newest())
        self.truth: list[SimTruth] = []
        self.node.create_subscription(SimTruth, truth.TOPIC, self.truth.append, truth.truth_qos())

    def _liveliness(self, event):
        if event.alive_count_change < 0:
            self.liveliness_lost += 1


def _node(ros, **params):
    base = {"origin": ORIGIN, "flights_yaml": yaml.safe_dump(AIRPORT), "radar_yaml": "{site: [0.0, 0.0, 10.0]}"}
    return ros.add(TrafficNode(**ros.node_kwargs(namespace="traffic", **{**base, **params})))


def test_scripted_tracks_at_fixed_rate_with_markers_and_diagnostics(ros):
    node = _node(ros)
    probe = Probe(ros)
    ros.spin_until(lambda: node._tracks_pub.get_subscription_count() == 1, what="tracks subscriber")
    ros.run_for(30.0, dt=0.1)
    assert len(probe.tracks) == pytest.approx(60, abs=2)  # 2 Hz for 30 s of sim time
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in probe.tracks])
    np.testing.assert_allclose(np.diff(stamps)[1:], 0.5, atol=1e-6)  # [0]: the timer starts on the first /clock
    last = probe.tracks[-1]
    assert last.header.frame_id == "world"
    coop = [t for t in last.tracks if t.icao_known]
    radar = [t for t in last.tracks if not t.icao_known]
    assert [t.icao_address for t in coop] == [0x4B1801] and coop[0].callsign == "SWR1"
    assert coop[0].source in (TrafficTrack.SOURCE_FUSED, TrafficTrack.SOURCE_ADSB)
    assert coop[0].emitter_category == TrafficTrack.EMITTER_LARGE and coop[0].cooperative
    assert len(radar) == 1 and radar[0].source == TrafficTrack.SOURCE_RADAR and not radar[0].cooperative
    # positions are the truth within the declared hard bounds
    now = stamps[-1]
    for msg in last.tracks:
        truth = min(
            (a.state(now) for a in node.service.aircraft if a.state(now) is not None),
            key=lambda s: np.hypot(*(s.pos[:2] - [msg.position.x, msg.position.y])),
        )
        err = np.abs(truth.pos - [msg.position.x, msg.position.y, msg.position.z])
        assert np.all(err <= [msg.position_bound.x, msg.position_bound.y, msg.position_bound.z])
        assert msg.position_sigma.x > 0 and msg.velocity_bound.x > 0
    markers = probe.markers[-1].markers
    assert len(probe.markers) == pytest.approx(30, abs=2)  # 1 Hz
    assert markers[0].action == Marker.DELETEALL and len(markers) == 2 + 2 * len(last.tracks)
    assert markers[1].type == Marker.LINE_LIST and len(markers[1].points) == 2 * len(last.tracks)
    names = {s.name for d in probe.diag for s in d.status}
    assert {"traffic: tracker_rejected", "traffic: scripted_radar", "traffic: node"} <= names
    # /sim/truth: the scripted flights exactly, with every picture; complete (no replay or live source)
    last_truth = probe.truth[-1]
    assert len(probe.truth) == pytest.approx(60, abs=2) and last_truth.header.stamp == last.header.stamp
    assert last_truth.kind == SimTruth.KIND_AIRCRAFT and last_truth.complete
    states = {i: a.state(now) for i, a in enumerate(node.service.aircraft)}
    assert sorted(b.id for b in last_truth.bodies) == sorted(i for i, st in states.items() if st is not None) == [0, 1]
    for b in last_truth.bodies:
        st = states[b.id]
        np.testing.assert_allclose([b.position.x, b.position.y, b.position.z], st.pos, atol=1e-9)
        np.testing.assert_allclose([b.velocity.x, b.velocity.y, b.velocity.z], st.vel, atol=1e-9)
        assert b.on_ground == st.on_ground


def test_replay_and_mavlink_sources_combine(ros, tmp_path):
    csv = tmp_path / "rec.csv"
    csv.write_text(
        "time,icao24,lat,lon,velocity,heading,vertrate,baroaltitude\n"
        + "".join(f"{5000 + k},3c6444,{47.48 + 0.0003 * k},8.53,60,0,0,1500\n" for k in range(100))
    )
    port = _free_udp_port()
    node = _node(
        ros,
        replay_yaml=yaml.safe_dump([{"file": str(csv), "time_offset": T0}]),
        mavlink_urls=[f"udpin:127.0.0.1:{port}"],
    )
    probe = Probe(ros)
    peer = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}")
    try:
        ros.spin_until(lambda: node._tracks_pub.get_subscription_count() == 1, what="tracks subscriber")
        for k in range(40):
            peer.mav.adsb_vehicle_send(
                0x4B18FF, 474700000 + 1000 * k, 85500000, 0, 1200000, 9000, 3000, 0, b"MAV1", 1, 0, 0x1FF, 0
            )
            time.sleep(0.005)
            ros.run_for(0.5, dt=0.1)
        icaos = {t.icao_address: t for t in probe.tracks[-1].tracks if t.icao_known}
        assert icaos[0x3C6444].source == TrafficTrack.SOURCE_ADSB
        assert icaos[0x4B18FF].source == TrafficTrack.SOURCE_MAVLINK and icaos[0x4B18FF].callsign == "MAV1"
        assert 0x4B1801 in icaos  # scripted traffic still there
        assert probe.truth and not probe.truth[-1].complete   # the replayed and MAVLink aircraft have no truth
    finally:
        peer.close()


def test_agents_are_announced_as_adsb_vehicle(ros):
    port = _free_udp_port()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")
    try:
        _node(ros, mavlink_out_yaml=yaml.safe_dump({"url": f"udpout:127.0.0.1:{port}", "agents": [1]}))
        probe = Probe(ros)
        pub = probe.node.create_publisher(AgentState, "/uav1/state", qos.periodic())
        ros.spin_until(lambda: pub.get_subscription_count() == 1, what="agent state subscriber")
        state = AgentState(agent_id=1)
        state.position.x, state.position.y, state.position.z = 100.0, 200.0, 30.0
        state.velocity.x = 5.0
        for _ in range(10):
            pub.publish(state)
            ros.run_for(0.5, dt=0.1)
        msg = gcs.recv_match(type="ADSB_VEHICLE", blocking=True, timeout=3.0)
        assert msg is not None and msg.emitter_type == 14 and msg.callsign == "UAV1"
        assert msg.hor_velocity == 500 and abs(msg.heading - 9000) <= 2
    finally:
        gcs.close()


def test_dead_feed_is_noticed_through_liveliness(ros):
    node = _node(ros)
    probe = Probe(ros)
    ros.spin_until(lambda: node._tracks_pub.get_subscription_count() == 1, what="tracks subscriber")
    ros.run_for(2.0, dt=0.1)
    ros.executor.remove_node(node)
    ros.nodes.remove(node)
    node.destroy_node()
    ros.spin_until(lambda: probe.liveliness_lost > 0, timeout=5.0, what="liveliness lost")


@pytest.mark.parametrize(
    "params,field",
    [
        ({"publish_rate": -1.0}, "publish_rate"),
        ({"radar_yaml": "{pd: 0}"}, "radar.pd"),
        ({"mavlink_urls": ["serial:/dev/ttyUSB0"]}, "mavlink_urls[0]"),
    ],
)
def test_bad_parameters_fail_at_start_naming_the_field(ros, params, field):
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]").replace(".", r"\.")):
        TrafficNode(**ros.node_kwargs(namespace="traffic", **params))
