"""A launch file run the way `ros2 launch` runs it: every process at once, the end when the clock exits."""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

import pytest
import yaml
from launch_standins import Node, command_line, launch
from rosbags.highlevel import AnyReader

from uas_bringup.scenario import load_scenario

pytestmark = pytest.mark.system


def test_the_launch_runs_as_ros2_launch_runs_it(monkeypatch, tmp_path, ros_env):
    """Every Node started at once (as ros2 launch does), the clock's exit shuts the rest down with SIGINT (the
    Shutdown action): the clock waited for the nodes, ended at `duration`, every process exited 0 and the run folder
    is a bag holding the agents' states. A two-agent copy of the airport keeps it cheap."""
    scenario = yaml.safe_load((Path(load_scenario("airport").source)).read_text())
    scenario["agents"]["count"] = 2
    (tmp_path / "two.yaml").write_text(yaml.safe_dump(scenario))
    actions, run_dir = launch(monkeypatch, tmp_path, "airport.launch.py", scenario=str(tmp_path / "two.yaml"),
                              duration="6")
    procs = {}
    for node in (a for a in actions if isinstance(a, Node)):
        label = f"{node.kwargs['namespace'].strip('/')}_{node.kwargs['name']}"
        with (run_dir / "logs" / f"{label}.log").open("wb") as log:
            procs[label] = subprocess.Popen(command_line(node), env={**ros_env, **node.kwargs["additional_env"]},
                                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    codes = {}
    try:
        assert procs["_clock"].wait(timeout=240) == 0
        for proc in procs.values():   # the Shutdown action: SIGINT to every process still running
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        for label, proc in procs.items():
            codes[label] = proc.wait(timeout=20)
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
    assert codes == dict.fromkeys(procs, 0), codes
    clock_log = (run_dir / "logs" / "_clock.log").read_text()
    assert "all nodes up: time runs" in clock_log and "stop_time 6.0 s reached" in clock_log
    with AnyReader([run_dir]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts["/uav0/state"] > 0 and counts["/uav1/state"] > 0 and counts["/traffic/tracks"] > 0
        assert reader.duration <= 6.5e9
