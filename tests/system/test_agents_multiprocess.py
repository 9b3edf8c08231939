"""Agents as separate OS processes (`uas-agent`, wall clock) exchanging states: an agent sent onto a hovering
neighbour keeps its separation from it, flies on once that neighbour's process is killed (its state goes stale and is
dropped), and every agent exits cleanly on SIGINT."""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import Point

from uas_controller.config import ControllerConfig, to_dict
from uas_msgs.msg import AgentState, Assignment, ReachTube, Waypoint
from uas_sim import qos

pytestmark = pytest.mark.system
BIN = Path(sys.executable).parent
ALT = 5.0


def agent_argv(i: int, x: float, controller: str) -> list[str]:
    return [str(BIN / "uas-agent"), "--ros-args", "-r", f"__ns:=/uav{i}", "-p", f"agent_id:={i}",
            "-p", f"start:=[{x}, 0.0, 0.0]", "-p", f"controller_config:={controller}"]


def test_agents_exchange_states_across_processes(ros, processes, tmp_path):
    data = to_dict(ControllerConfig())
    data["modes"]["takeoff_altitude"] = ALT
    data["descent"]["min_altitude"] = 1.0
    controller = tmp_path / "controller.yaml"
    controller.write_text(yaml.safe_dump(data))
    sep = ControllerConfig().separation
    procs = [processes.start(f"uav{i}", agent_argv(i, x, str(controller))) for i, x in enumerate((0.0, 25.0))]
    node = ros.helper_node("probe")
    states: dict[int, list[AgentState]] = {0: [], 1: []}
    pubs = []
    for i in (0, 1):
        node.create_subscription(AgentState, f"/uav{i}/state", states[i].append, qos.periodic())
        pubs.append(node.create_publisher(Assignment, f"/uav{i}/assignment", qos.latched()))
    tubes = node.create_publisher(ReachTube, "/reach/tubes", qos.newest())
    owner = [0]

    def heartbeat() -> None:  # stands in for the reach node: both agents fly at full speed
        owner[0] ^= 1
        tubes.publish(ReachTube(owner_id=owner[0], owner_kind=ReachTube.OWNER_AGENT))
    node.create_timer(0.1, heartbeat)
    ros.spin_until(lambda: all(states.values()), timeout=30, what="both agents publishing")

    def assign(i: int, x: float) -> None:
        msg = Assignment(agent_id=i, revision=1)
        msg.waypoints = [Waypoint(position=Point(x=x, y=0.0, z=ALT), speed=4.0, corridor_id=-1)]
        pubs[i].publish(msg)
    assign(0, 0.0)   # agent 0 hovers at its start
    assign(1, 0.0)   # agent 1 is sent onto agent 0

    def pos(i: int) -> np.ndarray:
        p = states[i][-1].position
        return np.array([p.x, p.y, p.z])

    def airborne() -> bool:
        return all(s[-1].mode == AgentState.MODE_PATROL for s in states.values())
    ros.spin_until(airborne, timeout=30, what="both agents in PATROL")
    gaps: list[float] = []
    until: list[float] = []

    def watched() -> bool:
        gaps.append(float(np.linalg.norm(pos(0) - pos(1))))
        if not until and gaps[-1] < 25.0 - 5.0:   # agent 1 did move towards agent 0: watch 10 s more
            until.append(time.monotonic() + 10.0)
        return bool(until) and time.monotonic() > until[0]
    # Both want the same point, so agent 1 may settle short of agent 0 or circle it (its local-minimum escape,
    # timing-dependent): either way the separation must hold throughout.
    ros.spin_until(watched, timeout=60, what="agent 1 to approach agent 0")
    assert min(gaps) >= sep               # the repulsion came from agent 0's states, across processes
    assert processes.stop(procs[0]) == 0  # SIGINT: clean exit; agent 0's state stream stops
    goal = np.array([0.0, 0.0, ALT])
    ros.spin_until(lambda: np.linalg.norm(pos(1) - goal) < 1.5, timeout=60,
                   what="agent 1 to reach the goal once agent 0 is dropped")
    processes.signal(procs[1], signal.SIGINT)
    ros.spin_until(lambda: procs[1].popen.poll() is not None, timeout=20, what="agent 1 to exit")
    assert procs[1].popen.returncode == 0
