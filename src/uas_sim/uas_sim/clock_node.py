"""Clock node: publishes /clock for accelerated, reproducible runs (every other node runs with use_sim_time).

Sim time starts at 0 (= scenario time 0) and advances by `real_time_factor` x the wall time elapsed, in ticks of
1/`tick_rate` wall seconds. The node itself runs on the wall clock.
"""

from __future__ import annotations

import sys
import time

from builtin_interfaces.msg import Time as TimeMsg
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from uas_sim.node_main import run_node


class ClockNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("clock", **kwargs)
        self.rtf = float(self.declare_parameter("real_time_factor", 1.0).value)
        tick_rate = float(self.declare_parameter("tick_rate", 100.0).value)
        self.start = float(self.declare_parameter("start_time", 0.0).value)
        if not self.rtf > 0:
            raise ValueError(f"clock.real_time_factor: must be > 0, got {self.rtf}")
        if not tick_rate > 0:
            raise ValueError(f"clock.tick_rate: must be > 0, got {tick_rate}")
        self._pub = self.create_publisher(Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self._wall0 = time.monotonic()
        self.create_timer(1.0 / tick_rate, self._tick)

    def sim_now_ns(self) -> int:
        return round((self.start + (time.monotonic() - self._wall0) * self.rtf) * 1e9)

    def _tick(self) -> None:
        sec, nanosec = divmod(self.sim_now_ns(), 1_000_000_000)
        self._pub.publish(Clock(clock=TimeMsg(sec=sec, nanosec=nanosec)))


def main() -> None:
    sys.exit(run_node(ClockNode))


if __name__ == "__main__":
    main()
