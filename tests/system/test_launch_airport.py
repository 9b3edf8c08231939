"""The main job, end to end: `uas-launch` runs a shortened, accelerated default (airport) scenario as real
processes; every node comes up, the agents take off and patrol, the helicopter crossing raises tube alerts, no NMAC
happens, the report is written from the recording, and no process is left behind; a Foxglove client connected to
the run's live view (`--foxglove PORT`) receives decodable agent states and traffic tracks in sim time. Then the
recording is replayed through the report again and gives the same metrics."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from foxglove_client import FoxgloveClient
from rclpy.serialization import deserialize_message

from uas_msgs.msg import AgentState, TrafficTracks

pytestmark = pytest.mark.system
BIN = Path(sys.executable).parent
DURATION_S = float(os.environ.get("UAS_TEST_LAUNCH_DURATION", "60"))
RTF = float(os.environ.get("UAS_TEST_LAUNCH_RTF", "1.0"))
LIVE_TOPICS = ("/uav0/state", "/traffic/tracks")


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def watch_live(port: int, proc: subprocess.Popen, topics: tuple[str, ...]) -> dict:
    """Connect to the run's live Foxglove view as soon as it is up; what a viewer got from it."""
    deadline = time.monotonic() + 120.0
    while proc.poll() is None and time.monotonic() < deadline:
        try:
            with FoxgloveClient(f"ws://127.0.0.1:{port}") as client:
                client.wait(lambda: set(topics) <= set(client.channels), timeout=60.0, what="live topics")
                for i, topic in enumerate(topics):
                    client.subscribe(topic, i + 1)
                client.wait(lambda: all(client.frames_of(t) for t in topics) and client.times, timeout=60.0,
                            what="live frames")
                return {t: client.frames_of(t) for t in topics} | {"times": list(client.times),
                                                                    "channels": dict(client.channels)}
        except OSError:   # not listening yet
            time.sleep(0.5)
    return {}


@pytest.fixture(scope="module")
def airport_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("airport") / "run"
    domain = 150 + os.getpid() % 80
    port = free_port()
    logs = out.parent / "stdout.txt", out.parent / "stderr.txt"   # files: a full pipe would stall the launcher
    with logs[0].open("w") as stdout, logs[1].open("w") as stderr:
        proc = subprocess.Popen(
            [str(BIN / "uas-launch"), "airport", "--duration", str(DURATION_S), "--rtf", str(RTF), "--out",
             str(out), "--domain-id", str(domain), "--foxglove", str(port)], stdout=stdout, stderr=stderr, text=True)
        try:
            live = watch_live(port, proc, LIVE_TOPICS)
            proc.wait(timeout=DURATION_S / RTF + 240)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return out, subprocess.CompletedProcess(proc.args, proc.returncode, *(p.read_text() for p in logs)), live


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}").exists() and "zombie" not in Path(f"/proc/{pid}/status").read_text().lower()


def test_run_succeeds_and_leaves_no_process(airport_run):
    out, proc, _ = airport_run
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    pids = json.loads((out / "pids.json").read_text())
    assert {"traffic", "planner", "reach", "clock", "recorder", "agent0"} <= set(pids)
    assert [label for label, pid in pids.items() if _alive(pid)] == []
    assert "[launch] done: exit 0" in proc.stdout


def test_agents_patrol_alerts_happen_and_no_nmac(airport_run):
    out, _, _ = airport_run
    metrics = json.loads((out / "report" / "metrics.json").read_text())
    assert metrics["counts"]["agents"] == 5 and metrics["counts"]["aircraft"] >= 2
    assert metrics["violations"]["nmac"]["count"] == 0
    assert metrics["closest_approach"]["agent_agent"]["distance"] > 1.0  # no agent collision
    assert metrics["alerts"]["total"] > 0, "the helicopter crossing must raise tube alerts"
    modes = metrics["time_in_mode_s"]
    assert len(modes) == 5 and all(m.get("patrol", 0.0) > 0.0 for m in modes.values()), modes
    assert metrics["coverage"]["final_fraction"] > 0.0
    assert metrics["reach"]["samples"] > 0
    for name in ("map.png", "coverage_age.png", "separation.png", "modes.png"):
        assert (out / "report" / name).stat().st_size > 10_000


def test_report_from_the_recording_is_reproducible(airport_run, tmp_path):
    out, _, _ = airport_run
    again = subprocess.run([str(BIN / "uas-report"), str(out / "recording.mcap"), "--out", str(tmp_path)],
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr[-2000:]
    first = json.loads((out / "report" / "metrics.json").read_text())
    second = json.loads((tmp_path / "metrics.json").read_text())
    assert first == second


def test_a_foxglove_client_watches_the_run_live(airport_run):
    _, _, live = airport_run
    assert live, "could not watch the live view"
    assert live["channels"]["/traffic/tracks"]["schemaName"] == "uas_msgs/msg/TrafficTracks"
    states = [deserialize_message(f.payload, AgentState) for f in live["/uav0/state"]]
    tracks = [deserialize_message(f.payload, TrafficTracks) for f in live["/traffic/tracks"]]
    assert all(s.agent_id == 0 for s in states) and tracks
    assert all(f.log_time_ns > 0 for f in live["/uav0/state"]) and max(live["times"]) > 0  # sim time


def test_the_run_folder_is_a_rosbag2_bag(airport_run):
    """`ros2 bag info <run folder>` / rosbags open it: metadata.yaml lists recording.mcap and its counts."""
    from rosbags.highlevel import AnyReader

    out, _, _ = airport_run
    with AnyReader([out]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert reader.message_count == sum(counts.values()) > 0
    assert counts["/uav0/state"] > 0 and counts["/traffic/tracks"] > 0
