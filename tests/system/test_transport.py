"""Across processes: every interface arrives intact, a service call works, node executables start from their
console script and from lib/<package>/ (the `ros2 run` location) and exit cleanly on SIGINT."""

from __future__ import annotations

import importlib
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from ros_harness import populated, wait_until
from uas_sim import qos
from uas_sim.topic_tool import to_plain

pytestmark = pytest.mark.system
REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
MESSAGES = sorted(p.stem for p in (REPO / "src" / "uas_msgs" / "msg").glob("*.msg"))


@pytest.mark.parametrize("name", ["AgentState", "TrafficTracks", "CorridorMap", "Assignment", "ReachTube",
                                  "TubeAlert", "ModeCommand"])
def test_message_crosses_processes(ros, processes, name):
    """The test process publishes; `uas-topic echo` in another process prints exactly what was sent."""
    cls = getattr(importlib.import_module("uas_msgs.msg"), name)
    sent = populated(cls, seed=11)
    node = ros.helper_node(f"xp_{name.lower()}")
    pub = node.create_publisher(cls, f"/xp/{name}", qos.latched())
    pub.publish(sent)  # latched: the echo process gets it whenever it matches
    echo = processes.start("echo", [str(BIN / "uas-topic"), "echo", f"/xp/{name}", "-n", "1", "--timeout", "20"])
    wait_until(lambda: echo.popen.poll() is not None, 30,
               poll=lambda: ros.executor.spin_once(timeout_sec=0.05), what="echo to exit")
    assert echo.popen.returncode == 0, echo.log_tail()
    printed = yaml.safe_load(echo.log_path.read_text().split("\n---")[0])
    assert printed == yaml.safe_load(yaml.safe_dump(to_plain(sent)))


def test_service_call_across_processes(ros, processes):
    from uas_msgs.srv import SetCoverageArea

    processes.start("peer", [sys.executable, str(REPO / "tests" / "peers" / "coverage_service_peer.py")])
    node = ros.helper_node("client")
    client = node.create_client(SetCoverageArea, "/peer/set_coverage_area")
    ros.spin_until(client.service_is_ready, timeout=20, what="peer service")
    for sensor_range, accepted in ((50.0, True), (0.0, False)):
        req = populated(SetCoverageArea.Request, seed=2)
        req.sensor_range = sensor_range
        future = client.call_async(req)
        ros.spin_until(future.done, timeout=10, what="response")
        assert future.result().accepted is accepted
        assert future.result().revision == len(req.obstacles)


def _hz_until_sigint(processes, argv, ros) -> None:
    """Start a node executable, see it join the graph, SIGINT it, expect exit code 0."""
    proc = processes.start(Path(argv[0]).name, [*argv, "hz", "/nothing", "--timeout", "60"])
    probe = ros.helper_node(f"probe_{len(processes.procs)}")
    ros.spin_until(lambda: "uas_topic" in probe.get_node_names(), timeout=20, what="executable's node in graph")
    processes.signal(proc, signal.SIGINT)
    assert proc.popen.wait(timeout=10) == 0, proc.log_tail()


def test_console_script_exits_cleanly_on_sigint(ros, processes):
    _hz_until_sigint(processes, [str(BIN / "uas-topic")], ros)


@pytest.mark.long   # a real colcon build (CMake + rosidl for uas_msgs): minutes; CI checks the ament index instead
def test_colcon_build_and_lib_executable(ros, processes, tmp_path):
    """`colcon build` builds all six packages; the executable in install/<pkg>/lib/<pkg>/ runs (ros2 run path)."""
    colcon = BIN / "colcon"
    ws = tmp_path / "ws"
    shutil.copytree(REPO / "src", ws / "src", ignore=shutil.ignore_patterns("*.egg-info", "__pycache__"))
    listed = subprocess.run([str(colcon), "list"], cwd=ws, capture_output=True, text=True, check=True).stdout
    for pkg, kind in (("uas_msgs", "ros.ament_cmake"), ("uas_sim", "ros.ament_python"),
                      ("uas_controller", "ros.ament_python"), ("uas_planner", "ros.ament_python"),
                      ("uas_reach", "ros.ament_python"), ("uas_bringup", "ros.ament_python")):
        assert any(line.split()[0] == pkg and line.split()[-1] == f"({kind})" for line in listed.splitlines()), listed
    build = subprocess.run([str(colcon), "build", "--merge-install", "--cmake-args", "-DBUILD_TESTING=OFF",
                            f"-DPython3_EXECUTABLE={sys.executable}"],
                           cwd=ws, capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    for pkg in ("uas_sim", "uas_controller", "uas_planner", "uas_reach", "uas_bringup", "uas_msgs"):
        assert (ws / "install" / "share" / "ament_index" / "resource_index" / "packages" / pkg).exists()
    exe = ws / "install" / "lib" / "uas_sim" / "topic_tool"
    assert exe.exists()
    _hz_until_sigint(processes, [str(exe)], ros)
