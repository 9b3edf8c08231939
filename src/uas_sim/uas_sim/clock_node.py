"""Clock node: publishes /clock for accelerated, reproducible runs (every other node runs with use_sim_time).

Sim time starts at `start_time` (0 = scenario time 0) and advances by `real_time_factor` x the wall time elapsed, in
ticks of 1/`tick_rate` wall seconds. The node itself runs on the wall clock. A tick never advances time by more than
`max_tick_gap` wall seconds' worth: after a stall of the host (or of this process) time goes on from where it was,
so a loaded machine slows the run down instead of making every node skip ahead at once. Why: sim time used to jump
by RTF x the stall; at RTF 2.5 a 0.8 s stall is the planner's whole `agent_timeout` (2 s sim), and in CI the first
planning cycle after one dropped every agent together. Two parameters make a launch system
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
        # max_tick_gap 0.2 s wall: 0.5 s of sim time at the fault tests' RTF 2.5, half the reach node's state_timeout
        # (1 s, the shortest sim-time timeout of the nodes), so no single tick can time a live input out
        p = declare_fixed(self, {"tick_rate": 100.0, "start_time": 0.0, "wait_for_nodes": "", "stop_time": 0.0,
                                 "max_tick_gap": 0.2},
                          {"tick_rate": "[Hz, wall] /clock messages per second",
                           "max_tick_gap": "[s, wall] most wall time one tick turns into sim time (longer gaps are "
                                           "dropped: the run lags instead of jumping)",
                           "start_time": "[s] sim time of the first tick",
                           "wait_for_nodes": "node names (space separated) that must be in the graph before time runs",
                           "stop_time": "[s, sim] exit when sim time reaches it (0 = never)"})
        self.start, self.stop_time = p["start_time"], p["stop_time"]
        if not p["tick_rate"] > 0:
            raise ValueError(f"clock.tick_rate: must be > 0, got {p['tick_rate']}")
        if not (self.stop_time == 0.0 or self.stop_time > self.start):
            raise ValueError(f"clock.stop_time: must be 0 (never) or > start_time, got {self.stop_time}")
        if not p["max_tick_gap"] > 0:
            raise ValueError(f"clock.max_tick_gap: must be > 0, got {p['max_tick_gap']}")
        self.max_tick_gap = p["max_tick_gap"]
        self.dropped_wall_s = 0.0   # wall time of stalls not turned into sim time
        self.waiting = set(p["wait_for_nodes"].replace(",", " ").split())
        self._pub = self.create_publisher(Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self._wall0 = self._last_tick = time.monotonic()
        self.create_timer(1.0 / p["tick_rate"], self._tick)
        if self.waiting:
            self.get_logger().info(f"holding time until {sorted(self.waiting)} are up")

    def sim_now_ns(self) -> int:
        return round((self.start + (time.monotonic() - self._wall0) * self.rtf) * 1e9)

    def _set_rtf(self, rtf: float) -> None:
        if not self.waiting:
            self.start, self._wall0 = self.sim_now_ns() * 1e-9, time.monotonic()
        self.rtf = rtf

    def _hold_back_stall(self) -> None:
        """Drop the part of the wall time since the last tick beyond `max_tick_gap` (logged at the first stall)."""
        wall = time.monotonic()
        excess = wall - self._last_tick - self.max_tick_gap
        self._last_tick = wall
        if excess > 0:
            if self.dropped_wall_s == 0.0:
                self.get_logger().warning(f"tick {excess + self.max_tick_gap:.2f} s after the last one (host stalled):"
                                          f" time lags instead of jumping (max_tick_gap {self.max_tick_gap} s; "
                                          "further stalls are not logged)")
            self._wall0 += excess
            self.dropped_wall_s += excess

    def _tick(self) -> None:
        if self.waiting:
            up = {f"{ns.rstrip('/')}/{name}" for name, ns in self.get_node_names_and_namespaces()}
            self.waiting -= up
            if self.waiting:
                return
            self.get_logger().info("all nodes up: time runs")
            self._wall0 = self._last_tick = time.monotonic()
        self._hold_back_stall()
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
