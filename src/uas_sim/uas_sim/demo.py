"""Two-process smoke demo of the workspace (also the talker of the network-namespace tests): a talker publishes
AgentState on /uav0/state, `uas-topic echo` in a second process prints five of them. LOCALHOST discovery."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from rclpy.node import Node

from uas_sim import qos
from uas_sim.node_main import run_node
from uas_sim.ros_env import ros_environment


class DemoTalker(Node):
    def __init__(self) -> None:
        super().__init__("demo_talker", namespace="uav0")
        from uas_msgs.msg import AgentState

        self._msg = AgentState(agent_id=0, mode=AgentState.MODE_PATROL, mode_cause="demo")
        self._pub = self.create_publisher(AgentState, "state", qos.periodic())
        self.create_timer(0.2, self._tick)

    def _tick(self) -> None:
        self._msg.header.stamp = self.get_clock().now().to_msg()
        self._msg.position.x += 1.0
        self._pub.publish(self._msg)


def main() -> int:
    if sys.argv[1:] == ["talker"]:
        return run_node(DemoTalker)
    env = ros_environment(domain_id=42)
    talker = subprocess.Popen([sys.executable, "-m", "uas_sim.demo", "talker"], env=env, start_new_session=True)
    try:
        echo = Path(sys.executable).parent / "uas-topic"
        return subprocess.call([str(echo), "echo", "/uav0/state", "-n", "5", "--timeout", "30"], env=env)
    finally:
        talker.terminate()
        talker.wait(timeout=10)


if __name__ == "__main__":
    sys.exit(main())
