"""Clock node: publishes /clock for accelerated, reproducible runs (every other node runs with use_sim_time).

Sim time starts at `start_time` (0 = scenario time 0) and advances by `real_time_factor` x the wall time elapsed, in
ticks of 1/`tick_rate` wall seconds. The node itself runs on the wall clock. Two parameters make a launch system
that starts every process at once (`ros2 launch`) behave like `uas-launch`, which starts the clock last:
`wait_for_nodes` (fully qualified node names, space separated) holds time until each of them is in the graph, and
`stop_time` (sim s, 0 = never) ends the node when sim time reaches it (a launch file shuts the run down on its exit).
`real_time_factor` can be changed at run time (time goes on from where it is, at the new rate).
"""

from __future__ import annotations

import sys
import time

from builtin_interfaces.msg import Time as TimeMsg
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from uas_sim.node_main import run_node
from uas_sim.parameters import declare_fixed, declare_runtime


def _positive_rtf(value: float) -> float:
    if not value > 0:
        raise ValueError(f"clock.real_time_factor: must be > 0, got {value}")
    return value


class ClockNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("clock", **kwargs)
        self.rtf = declare_runtime(self, "real_time_factor", 1.0, _positive_rtf, self._set_rtf,
                                   "sim seconds per wall second")
        p = declare_fixed(self, {"tick_rate": 100.0, "start_time": 0.0, "wait_for_nodes": "", "stop_time": 0.0},
                          {"tick_rate": "[Hz, wall] /clock messages per second",
                           "start_time": "[s] sim time of the first tick",
                           "wait_for_nodes": "node names (space separated) that must be in the graph before time runs",
                           "stop_time": "[s, sim] exit when sim time reaches it (0 = never)"})
        self.start, self.stop_time = p["start_time"], p["stop_time"]
        if not p["tick_rate"] > 0:
            raise ValueError(f"clock.tick_rate: must be > 0, got {p['tick_rate']}")
        if not (self.stop_time == 0.0 or self.stop_time > self.start):
            raise ValueError(f"clock.stop_time: must be 0 (never) or > start_time, got {self.stop_time}")
        self.waiting = set(p["wait_for_nodes"].replace(",", " ").split())
        self._pub = self.create_publisher(Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self._wall0 = time.monotonic()
        self.create_timer(1.0 / p["tick_rate"], self._tick)
        if self.waiting:
            self.get_logger().info(f"holding time until {sorted(self.waiting)} are up")

    def sim_now_ns(self) -> int:
        return round((self.start + (time.monotonic() - self._wall0) * self.rtf) * 1e9)

    def _set_rtf(self, rtf: float) -> None:
        if not self.waiting:
            self.start, self._wall0 = self.sim_now_ns() * 1e-9, time.monotonic()
        self.rtf = rtf

    def _tick(self) -> None:
        if self.waiting:
            up = {f"{ns.rstrip('/')}/{name}" for name, ns in self.get_node_names_and_namespaces()}
            self.waiting -= up
            if self.waiting:
                return
            self.get_logger().info("all nodes up: time runs")
            self._wall0 = time.monotonic()
        now = self.sim_now_ns()
        sec, nanosec = divmod(now, 1_000_000_000)
        self._pub.publish(Clock(clock=TimeMsg(sec=sec, nanosec=nanosec)))
        if self.stop_time and now >= self.stop_time * 1e9:
            self.get_logger().info(f"stop_time {self.stop_time} s reached")
            self.context.try_shutdown()


def main() -> None:
    sys.exit(run_node(ClockNode))


if __name__ == "__main__":
    main()
