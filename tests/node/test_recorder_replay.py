"""Recorder and replay nodes: in-process (discovery, QoS matching, latched late join, sim-time log times) and as
real processes (`uas-record` closed by SIGINT, `uas-replay` republishing with original types and timing)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest
import yaml
from foxglove_client import FoxgloveClient
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader

from uas_msgs.msg import AgentState, CorridorMap, TubeAlert
from uas_sim import qos
from uas_sim.bag_metadata import write_metadata
from uas_sim.recorder_node import RecorderNode, decoded
from uas_sim.recording import McapRecorder, OfferedQos, channels, is_complete, read_messages
from uas_sim.replay_node import ReplayNode

BIN = Path(sys.executable).parent   # console scripts of this venv


def _publishers(node: Node):
    state = node.create_publisher(AgentState, "/uav0/state", qos.periodic())
    corridors = node.create_publisher(CorridorMap, "/planner/corridors", qos.latched())
    alert = node.create_publisher(TubeAlert, "/reach/alerts", QoSProfile(
        depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    return state, corridors, alert


def test_recorder_records_every_topic_with_matching_qos(ros, tmp_path):
    out = tmp_path / "run.mcap"
    probe = ros.helper_node()
    state, corridors, alert = _publishers(probe)
    corridors.publish(CorridorMap(revision=7))          # before the recorder exists: must arrive as late joiner
    rec = ros.add(RecorderNode(**ros.node_kwargs(output=str(out), poll_period=0.1)))
    ros.spin_until(lambda: {"/uav0/state", "/planner/corridors", "/reach/alerts", "/clock"} <= set(rec.topics),
                   timeout=10.0, what="recorder to discover the topics")
    ros.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in (state, corridors, alert)), timeout=10.0,
                   what="recorder subscriptions to match")
    for k in range(20):
        state.publish(AgentState(agent_id=0, mode=AgentState.MODE_PATROL, plan_revision=k))
        if k == 10:
            alert.publish(TubeAlert(agent_id=0, severity=TubeAlert.SEVERITY_NMAC))
        ros.step(0.05)
    counts = rec.recorder.topic_counts  # /clock is recorded too: wait for each topic, not for a total
    ros.spin_until(lambda: counts["/uav0/state"] >= 20 and counts["/reach/alerts"] >= 1
                   and counts["/planner/corridors"] >= 1, timeout=5.0, what="messages recorded")
    rec.destroy_node()
    ros.nodes.remove(rec)
    ros.executor.remove_node(rec)

    assert is_complete(out)
    by_topic: dict[str, list] = {}
    for r, m in decoded(str(out)):
        by_topic.setdefault(r.topic, []).append((r.log_time_ns, m))
    assert [m.plan_revision for _, m in by_topic["/uav0/state"]] == list(range(20))
    assert [m.revision for _, m in by_topic["/planner/corridors"]] == [7]
    assert [m.severity for _, m in by_topic["/reach/alerts"]] == [TubeAlert.SEVERITY_NMAC]
    assert len(by_topic["/clock"]) >= 20
    log_s = [t * 1e-9 for t, _ in by_topic["/uav0/state"]]
    assert log_s[0] >= 1000.0 and log_s[-1] - log_s[0] == pytest.approx(0.95, abs=0.051)  # sim time, not wall
    ch = channels(out)
    assert ch["/planner/corridors"].offers[0].durability == "transient_local"
    assert ch["/reach/alerts"].offers[0].reliability == "best_effort"
    assert ch["/uav0/state"].offers[0].deadline_ns == 1_000_000_000
    # the folder is a rosbag2 bag: rosbags reads it, and accepts rclpy's type hashes for the embedded definitions
    meta = yaml.safe_load((tmp_path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    hashes = {t["topic_metadata"]["name"]: t["topic_metadata"]["type_description_hash"]
              for t in meta["topics_with_message_count"]}
    assert hashes["/uav0/state"].startswith("RIHS01_") and hashes["/planner/corridors"].startswith("RIHS01_")
    with AnyReader([tmp_path]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections if c.msgcount}  # also channels without messages
        assert counts == dict(rec.recorder.topic_counts)
        assert [reader.deserialize(raw, c.msgtype).plan_revision for c, _, raw in reader.messages()
                if c.topic == "/uav0/state"] == list(range(20))


def test_recorder_serves_the_same_stream_live_to_foxglove(ros, tmp_path):
    probe = ros.helper_node()
    state, corridors, _ = _publishers(probe)
    corridors.publish(CorridorMap(revision=4))
    rec = ros.add(RecorderNode(**ros.node_kwargs(output=str(tmp_path / "run.mcap"), poll_period=0.1,
                                                 foxglove_port=0)))
    assert rec.live is not None and rec.live.url.startswith("ws://127.0.0.1:")
    with FoxgloveClient(rec.live.url) as client:
        ros.spin_until(lambda: {"/uav0/state", "/planner/corridors"} <= set(client.channels), timeout=10.0,
                       what="the live view to advertise the topics")
        assert client.channels["/uav0/state"]["schemaName"] == "uas_msgs/msg/AgentState"
        client.subscribe("/uav0/state", 1)
        ros.spin_until(lambda: state.get_subscription_count() >= 1, timeout=10.0, what="recorder subscription")
        ros.step(0.3)   # let the subscribe request reach the server
        k = 0

        def streamed() -> bool:
            nonlocal k
            k += 1
            state.publish(AgentState(agent_id=2, plan_revision=k))
            ros.step(0.05)
            return len(client.frames_of("/uav0/state")) >= 5
        ros.spin_until(streamed, timeout=10.0, what="live AgentState frames")
        frames = client.frames_of("/uav0/state")
        msgs = [deserialize_message(f.payload, AgentState) for f in frames]
        assert all(m.agent_id == 2 for m in msgs) and [m.plan_revision for m in msgs] == sorted(
            m.plan_revision for m in msgs)
        assert all(f.log_time_ns >= 1000 * 10**9 for f in frames)   # log time = the node clock (sim time)
        ros.spin_until(lambda: any(t >= 1000 * 10**9 for t in client.times), timeout=5.0,
                       what="a sim-time broadcast")
        assert rec.recorder.topic_counts["/uav0/state"] >= len(frames)   # the file got them too


PERIODIC_OFFER = OfferedQos(depth=5, deadline_ns=1_000_000_000, liveliness_lease_ns=1_000_000_000)


def _write_recording(path, n=30, dt=0.1):
    with McapRecorder(path) as rec:
        rec.add_channel("/uav0/state", "uas_msgs/msg/AgentState", [PERIODIC_OFFER])
        rec.add_channel("/planner/corridors", "uas_msgs/msg/CorridorMap", [])
        rec.write("/planner/corridors", serialize_message(CorridorMap(revision=3)), 10**9)
        for k in range(n):
            rec.write("/uav0/state", serialize_message(AgentState(plan_revision=k)), 10**9 + round(k * dt * 1e9))


def test_replay_republishes_with_types_order_and_relative_timing(ros, tmp_path):
    path = tmp_path / "in.mcap"
    _write_recording(path)
    write_metadata(tmp_path)   # replayed as a bag folder
    probe = ros.helper_node()
    got: list[tuple[float, int]] = []
    probe.create_subscription(AgentState, "/uav0/state", lambda m: got.append((time.monotonic(), m.plan_revision)),
                              qos.periodic())   # the run's profile: the replay must offer a compatible deadline
    replay = ros.add(ReplayNode(**ros.node_kwargs(input=str(tmp_path), rate=2.0, exit_when_done=False, delay=1.0)))
    ros.spin_until(lambda: replay.playback.finished and len(got) == 30, timeout=15.0, what="replayed states")
    assert [r for _, r in got] == list(range(30))
    span = got[-1][0] - got[0][0]
    assert span == pytest.approx(29 * 0.1 / 2.0, abs=0.3)   # recorded 2.9 s at 2x


@pytest.mark.system
def test_record_and_replay_as_processes(processes, ros, tmp_path):
    exe_record, exe_replay = str(BIN / "uas-record"), str(BIN / "uas-replay")
    out = tmp_path / "proc.mcap"
    recorder = processes.start("recorder", [exe_record, "-o", str(out), "/uav0/state", "/planner/corridors"])
    probe = ros.helper_node()
    state, corridors, _ = _publishers(probe)
    corridors.publish(CorridorMap(revision=5))
    ros.spin_until(lambda: state.get_subscription_count() >= 1 and corridors.get_subscription_count() >= 1,
                   timeout=15.0, what="recorder process to subscribe")
    for k in range(10):
        state.publish(AgentState(plan_revision=k))
        time.sleep(0.02)   # pacing only
    ros.spin_until(lambda: [r.topic for r in read_messages(out)].count("/uav0/state") == 10, timeout=10.0,
                   what="the open file to hold the states (chunks flushed every second)")
    assert processes.stop(recorder) == 0
    assert is_complete(out)
    assert [r.topic for r in read_messages(out)].count("/uav0/state") == 10

    got: list[int] = []
    probe.create_subscription(AgentState, "/uav0/state", lambda m: got.append(m.plan_revision), qos.periodic())
    replay = processes.start("replay", [exe_replay, str(out), "--rate", "4", "--delay", "0.5",
                                        "--wait-for", "/uav0/state"])   # a loaded host can take > 3 s to match
    ros.spin_until(lambda: len(got) == 10, timeout=15.0, what="states from the replay process")
    assert got == list(range(10))
    deadline = time.monotonic() + 10.0
    while replay.popen.poll() is None and time.monotonic() < deadline:
        ros.executor.spin_once(timeout_sec=0.05)
    assert replay.popen.poll() == 0, "uas-replay exits 0 after the last message"


def _scene(path: Path) -> None:
    """Two agents crossing, one aircraft overhead, a map and an alert: enough for every report section."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import Point, Point32, Polygon

    from uas_msgs.msg import TrafficTrack, TrafficTracks

    def stamp(msg, ns):
        msg.header.stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9)
        return msg

    with McapRecorder(path) as rec:
        rec.add_channel("/planner/corridors", "uas_msgs/msg/CorridorMap", [OfferedQos(durability="transient_local")])
        for a in (0, 1):
            rec.add_channel(f"/uav{a}/state", "uas_msgs/msg/AgentState", [PERIODIC_OFFER])
        rec.add_channel("/traffic/tracks", "uas_msgs/msg/TrafficTracks", [PERIODIC_OFFER])
        rec.add_channel("/reach/alerts", "uas_msgs/msg/TubeAlert", [OfferedQos(depth=50)])
        cmap = CorridorMap(sensor_range=20.0, decay_time=60.0)
        cmap.area = Polygon(points=[Point32(x=x, y=y) for x, y in ((0., 0.), (100., 0.), (100., 100.), (0., 100.))])
        rec.write("/planner/corridors", serialize_message(stamp(cmap, 10**9)), 10**9)
        for k in range(50):
            ns = 10**9 + k * 10**8
            for a in (0, 1):
                s = AgentState(agent_id=a, mode=AgentState.MODE_PATROL)
                s.position = Point(x=2.0 * k if a == 0 else 50.0, y=50.0 if a == 0 else 2.0 * k, z=10.0)
                rec.write(f"/uav{a}/state", serialize_message(stamp(s, ns)), ns)
            if k % 10 == 5:
                tracks = TrafficTracks(tracks=[TrafficTrack(track_id=3, position=Point(x=5.0 * k, y=40.0, z=50.0))])
                rec.write("/traffic/tracks", serialize_message(stamp(tracks, ns)), ns)
            if k == 20:
                alert = TubeAlert(agent_id=0, other_id=1, severity=TubeAlert.SEVERITY_SEPARATION)
                rec.write("/reach/alerts", serialize_message(stamp(alert, ns)), ns)


@pytest.mark.system
def test_replaying_a_recording_reproduces_its_report(processes, ros, tmp_path):
    """uas-replay -> uas-record (two processes): the re-recorded file gives the same metrics (stamps are kept)."""
    import json

    from uas_bringup.report_figures import write_report

    original, again = tmp_path / "original.mcap", tmp_path / "again.mcap"
    _scene(original)
    recorder = processes.start("recorder", [str(BIN / "uas-record"), "-o", str(again), "--ros-args",
                                            "-p", "poll_period:=0.2"])
    topics = sorted(channels(original))
    replay = processes.start("replay", [str(BIN / "uas-replay"), str(original), "--rate", "4", "--delay", "0.5",
                                        "--wait-for", *topics])   # until the recorder subscribed to every topic
    deadline = time.monotonic() + 60.0
    while replay.popen.poll() is None and time.monotonic() < deadline:
        time.sleep(0.1)
    assert replay.popen.poll() == 0
    expected = sum(1 for _ in read_messages(original))
    ros.spin_until(lambda: sum(1 for _ in read_messages(again, topics)) == expected,
                   timeout=10.0, what="every replayed message in the new recording")
    assert processes.stop(recorder) == 0
    reports = []
    for path in (original, again):
        write_report(path, tmp_path / path.stem)
        doc = json.loads((tmp_path / path.stem / "metrics.json").read_text())
        doc.pop("recording")
        reports.append(doc)
    assert reports[0] == reports[1]
    assert reports[0]["alerts"]["total"] == 1 and reports[0]["closest_approach"]["agent_agent"]["agent_b"] == 1
