"""Every node exits cleanly on SIGINT at any moment, start-up included (what Ctrl-C and `ros2 launch` send).

Each node's `lib/<package>/` executable (what `ros2 run`, `ros2 launch` and `uas-launch` start) is interrupted
while it imports its modules, while it builds the node, and once it is in the graph: it must exit within the
stop timeout with 0 or 130 and print no traceback.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from uas_sim.recording import McapRecorder

pytestmark = pytest.mark.system
PREFIX = Path(sys.prefix)
STOP_TIMEOUT_S = 10.0   # uas-launch's and the test harness's wait before SIGKILL
NODES = {   # executable -> (package, node name in the graph)
    "agent_node": ("uas_controller", "agent"), "planner_node": ("uas_planner", "planner"),
    "reach_node": ("uas_reach", "reach"), "traffic_node": ("uas_sim", "traffic"),
    "clock_node": ("uas_sim", "clock"), "recorder_node": ("uas_sim", "recorder"),
    "replay_node": ("uas_sim", "replay"),
}
EARLY_S = (0.2, 1.0)   # [s, wall] after exec: inside the imports / the node's construction on this machine


def _argv(exe: str, tmp_path: Path) -> list[str]:
    package, _ = NODES[exe]
    argv = [str(PREFIX / "lib" / package / exe)]
    if exe == "recorder_node":
        argv += ["-o", str(tmp_path / "rec" / "run.mcap")]
    if exe == "replay_node":
        recording = tmp_path / "in.mcap"
        McapRecorder(recording).close()
        argv += [str(recording), "--ros-args", "-p", "exit_when_done:=false"]
    if exe == "reach_node":   # the Hummingbird has no valid tracking-error certificate: say so, or it refuses to start
        argv += ["--ros-args", "-p", "uncertified:=true"]
    return argv


def _interrupt(processes, proc) -> int:
    processes.signal(proc, signal.SIGINT)
    try:
        return proc.popen.wait(timeout=STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired as exc:
        raise AssertionError(f"{proc.name} did not stop within {STOP_TIMEOUT_S} s of SIGINT:\n{proc.log_tail()}") \
            from exc


@pytest.mark.parametrize("exe", sorted(NODES))
def test_node_exits_cleanly_on_sigint_during_start_up_and_when_running(exe, ros, processes, tmp_path):
    argv = _argv(exe, tmp_path)
    probe = ros.helper_node("sigint_probe")
    for k, delay in enumerate([*EARLY_S, None]):
        proc = processes.start(f"{exe}-{k}", argv)
        if delay is None:   # running: wait until the node is in the graph
            ros.spin_until(lambda: NODES[exe][1] in probe.get_node_names(), timeout=90.0, what=f"{exe} up")
        else:
            time.sleep(delay)   # choosing the moment, not waiting for a condition
        code = _interrupt(processes, proc)
        log = proc.log_path.read_text(errors="replace")
        moment = "running" if delay is None else f"{delay} s after start"
        assert code in (0, 130), f"{exe} SIGINT {moment}: exit {code}\n{log[-3000:]}"
        assert "Traceback" not in log and "KeyboardInterrupt" not in log, f"{exe} SIGINT {moment}:\n{log[-3000:]}"
        assert "configuration error" not in log, f"{exe} SIGINT {moment}:\n{log[-3000:]}"
