"""Replay node (`uas-replay <file.mcap | bag folder> [--rate R] [--loop] [--topics ...] [--wait-for ...]`).

Also `replay_node` (lib/uas_sim, for `ros2 run`).

Republishes a recording with the original types and relative timing (recording.Playback) on a wall-clock timer —
also /clock when it was recorded, so sim-time nodes follow the replayed time (leave it out with --topics when
something else owns /clock). Messages are published as the recorded CDR bytes. Each publisher offers the recorded
QoS (reliability, durability, depth, deadline, liveliness lease), so subscribers that require a deadline or
transient_local (e.g. the periodic and latched profiles of uas_sim.qos) match the replay as they matched the run.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args

from .bag_metadata import bag_files
from .node_main import run_node
from .parameters import declare_fixed
from .recorder_node import message_type
from .recording import OfferedQos, Playback, ReplayConfig, channels, read_messages, topic_list

TICK_S = 0.002   # timer period [s, wall clock]: the timing resolution of the replay
REPLAY_PARAMETERS = {
    "input": "MCAP file or rosbag2 bag folder", "rate": "playback speed factor", "loop": "restart at the end",
    "topics": "replay only these (space separated; '' = all)", "exit_when_done": "exit after the last message",
    "delay": "[s, wall] before the first message", "wait_for": "topics that must have a subscriber first"}


def publisher_qos(offers: Sequence[OfferedQos]) -> QoSProfile:
    """Offer what the recorded publishers offered (the strongest when there were several)."""
    reliable = not offers or any(o.reliability == "reliable" for o in offers)
    latched = any(o.durability == "transient_local" for o in offers)
    qos = QoSProfile(depth=max([10, *(o.depth for o in offers)]),
                     reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
    deadlines = [o.deadline_ns for o in offers if o.deadline_ns > 0]
    leases = [o.liveliness_lease_ns for o in offers if o.liveliness_lease_ns > 0]
    if deadlines:
        qos.deadline = Duration(nanoseconds=min(deadlines))
    if leases:
        qos.liveliness = LivelinessPolicy.AUTOMATIC
        qos.liveliness_lease_duration = Duration(nanoseconds=min(leases))
    return qos


class ReplayNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("replay", **kwargs)
        p = declare_fixed(self, {"input": "", "rate": 1.0, "loop": False, "topics": "", "exit_when_done": True,
                                 "delay": 1.0, "wait_for": ""}, REPLAY_PARAMETERS)   # all fixed: read at start
        self.config = ReplayConfig(**{**p, "topics": topic_list(p["topics"]), "wait_for": topic_list(p["wait_for"])})
        wanted = list(self.config.topics) or None
        files = bag_files(self.config.input)  # one MCAP, or every file of a bag folder
        messages = sorted((m for f in files for m in read_messages(f, wanted)), key=lambda m: m.log_time_ns)
        self.playback = Playback(messages, self.config.rate, self.config.loop)
        self._pubs = {}
        self.skipped: dict[str, str] = {}
        recorded = {}
        for f in reversed(files):
            recorded.update(channels(f))
        for topic, info in sorted(recorded.items()):
            if wanted is not None and topic not in wanted:
                continue
            try:
                cls = message_type(info.type_name)
                self._pubs[topic] = self.create_publisher(cls, topic, publisher_qos(info.offers))
            except (ModuleNotFoundError, AttributeError, ValueError) as exc:
                self.skipped[topic] = str(exc)
                self.get_logger().warning(f"not replaying {topic} [{info.type_name}]: {exc}")
        missing = [t for t in self.config.wait_for if t not in self._pubs]
        if missing:
            raise ValueError(f"replay.wait_for: {missing} are not in the recording")
        self.published = 0
        self._start = time.monotonic() + self.config.delay
        self._waiting = bool(self.config.wait_for)
        self.get_logger().info(f"replaying {len(self.playback.messages)} messages on {len(self._pubs)} topics "
                               f"from {self.config.input} at {self.config.rate}x")
        self.create_timer(TICK_S, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _tick(self) -> None:
        elapsed = time.monotonic() - self._start
        if elapsed < 0.0:
            return
        if self._waiting:
            if not all(self._pubs[t].get_subscription_count() > 0 for t in self.config.wait_for):
                return
            self._waiting, self._start, elapsed = False, time.monotonic(), 0.0   # timing starts now
        for rec in self.playback.due(elapsed):
            pub = self._pubs.get(rec.topic)
            if pub is not None:
                pub.publish(rec.data)
                self.published += 1
        if self.playback.finished and self.config.exit_when_done:
            self.get_logger().info(f"replay done: {self.published} messages")
            self.context.try_shutdown()


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    parser = argparse.ArgumentParser(prog="uas-replay", description="Republish an MCAP recording.")
    parser.add_argument("file", nargs="?", help="MCAP recording or rosbag2 bag folder, e.g. a run folder "
                        "(default: parameter 'input')")
    parser.add_argument("--rate", type=float, help="speed factor (default 1)")
    parser.add_argument("--loop", action="store_true", default=None, help="restart at the end")
    parser.add_argument("--topics", nargs="+", help="replay only these topics")
    parser.add_argument("--delay", type=float, help="wait before the first message [s] (default 1)")
    parser.add_argument("--wait-for", nargs="+", metavar="TOPIC",
                        help="then wait until each of these topics has a subscriber")
    args = parser.parse_args(remove_ros_args(argv)[1:])
    given = {"input": args.file, "rate": args.rate, "loop": args.loop,
             "topics": " ".join(args.topics) if args.topics else None, "delay": args.delay,
             "wait_for": " ".join(args.wait_for) if args.wait_for else None}
    overrides = [Parameter(k, value=v) for k, v in given.items() if v is not None]
    return run_node(lambda: ReplayNode(parameter_overrides=overrides), argv)


if __name__ == "__main__":
    sys.exit(main())
