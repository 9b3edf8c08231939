"""Recorder node (`uas-record`, `recorder_node`): every topic of the graph into one MCAP file (see recording.py).

Discovery runs on a wall-clock timer (a paused or not-yet-started /clock must not stop it). Each topic is
subscribed raw (CDR bytes, no deserialisation) with a QoS that matches all its publishers: reliable and
transient_local only when every publisher offers them, so best-effort and volatile publishers are matched too and
latched maps are received by this late joiner; when the publisher set changes policy the subscription is remade.
Log time is the node clock (sim time under `use_sim_time`); messages that arrive before the first /clock are held
and written at the first valid time. The file is closed (summary + index written) in destroy_node, which run_node
calls on SIGINT/SIGTERM; a chunk is flushed every `flush_period` so a SIGKILL loses at most that much.
With `foxglove_port` >= 0 every recorded message also goes to a live Foxglove WebSocket view (foxglove_live.py).

This module is also the ROS edge of recordings: `decode` turns recorded CDR back into the generated classes.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable, Sequence
from functools import cache
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.utilities import remove_ros_args

from .bag_metadata import write_metadata
from .foxglove_live import DEFAULT_PORT, FoxgloveLive
from .node_main import run_node
from .parameters import declare_config, declare_fixed
from .recording import McapRecorder, OfferedQos, RecordedMessage, RecorderConfig, read_messages, topic_list
from .topic_tool import message_class

LIVE_TIME_PERIOD = 0.1     # [s, wall] how often the live view is told the node clock
MAX_PENDING = 100_000      # messages held before the first /clock (then the oldest are dropped, counted)
INFINITE_NS = 1 << 62      # DDS reports "infinite" durations as huge values; store them as unspecified (0)


@cache
def message_type(type_name: str) -> type:
    """'pkg/msg/Name' -> generated class (cached)."""
    return message_class(type_name)


def decode(rec: RecordedMessage) -> Any:
    """The recorded message as an instance of its generated class (resolved from 'pkg/msg/Name')."""
    return deserialize_message(rec.data, message_type(rec.type_name))


def decoded(path: str, topics: Sequence[str] | None = None) -> Iterable[tuple[RecordedMessage, Any]]:
    """(record, message) pairs of a recording; records of types this Python cannot import are skipped."""
    for rec in read_messages(path, topics):
        try:
            yield rec, decode(rec)
        except (ModuleNotFoundError, AttributeError, ValueError):
            continue


def _ns(duration) -> int:
    ns = int(duration.nanoseconds)
    return 0 if ns <= 0 or ns >= INFINITE_NS else ns


def offered(info) -> OfferedQos:
    """rclpy TopicEndpointInfo -> plain OfferedQos (for the file's offered_qos_profiles)."""
    q = info.qos_profile
    return OfferedQos(
        reliability="reliable" if q.reliability == ReliabilityPolicy.RELIABLE else "best_effort",
        durability="transient_local" if q.durability == DurabilityPolicy.TRANSIENT_LOCAL else "volatile",
        depth=int(q.depth) or 10, deadline_ns=_ns(q.deadline), lifespan_ns=_ns(q.lifespan),
        liveliness_lease_ns=_ns(q.liveliness_lease_duration))


def type_hash(infos) -> str:
    """The publishers' RIHS01 type hash ('' when rclpy reports none, e.g. version 0)."""
    for info in infos:
        text = str(getattr(info, "topic_type_hash", "") or "")
        if text.startswith("RIHS01_"):
            return text
    return ""


def matching_qos(offers: Sequence[OfferedQos]) -> QoSProfile:
    """The subscription QoS compatible with every offer: reliable / transient_local only if all offer it."""
    reliable = bool(offers) and all(o.reliability == "reliable" for o in offers)
    latched = bool(offers) and all(o.durability == "transient_local" for o in offers)
    return QoSProfile(depth=max([50, *(o.depth for o in offers)]),
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class RecorderNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("recorder", **kwargs)
        p = declare_config(self, RecorderConfig, exclude={"topics"})  # all fixed: file, timers and server are made once
        self.config = RecorderConfig(**{**vars(p), "topics": topic_list(declare_fixed(self, {"topics": ""}, {
            "topics": "absolute topic names to record, space separated ('' = every topic)"})["topics"])})
        self.recorder = McapRecorder(self.config.mcap_path, chunk_size=self.config.chunk_size)
        self.live: FoxgloveLive | None = None
        if self.config.foxglove_port >= 0:
            self.live = FoxgloveLive(self.config.foxglove_host, self.config.foxglove_port)
            self.get_logger().info(f"Foxglove live view on {self.live.url}")
        self._subs: dict[str, tuple[Any, tuple[int, int]]] = {}   # topic -> (subscription, (reliability, durability))
        self._skipped: set[str] = set()
        self._pending: list[tuple[str, bytes]] = []
        self._sequence: dict[str, int] = {}
        self.dropped_pending = 0
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.config.poll_period, self.discover, clock=steady)
        self.create_timer(self.config.flush_period, self.recorder.flush, clock=steady)
        if self.live is not None:
            self.create_timer(LIVE_TIME_PERIOD, lambda: self.live.broadcast_time(self.get_clock().now().nanoseconds),
                              clock=steady)
        self.get_logger().info(f"recording to {self.config.mcap_path}")
        self.discover()

    @property
    def topics(self) -> list[str]:
        return sorted(self._subs)

    def discover(self) -> None:
        """Subscribe to new topics; re-subscribe where the publishers' reliability/durability changed."""
        for topic, types in self.get_topic_names_and_types():
            if not self.config.wants(topic) or topic in self._skipped or not types:
                continue
            infos = [i for i in self.get_publishers_info_by_topic(topic)
                     if i.node_name != self.get_name() or i.node_namespace != self.get_namespace()]
            offers = [offered(i) for i in infos]
            if not offers:
                continue
            qos = matching_qos(offers)
            key = (int(qos.reliability), int(qos.durability))
            if topic in self._subs and self._subs[topic][1] == key:
                continue
            try:
                cls = message_type(types[0])
            except (ModuleNotFoundError, AttributeError, ValueError) as exc:
                self._skipped.add(topic)
                self.get_logger().warning(f"not recording {topic} [{types[0]}]: {exc}")
                continue
            if topic in self._subs:
                self.destroy_subscription(self._subs[topic][0])
            self.recorder.add_channel(topic, types[0], offers, type_hash=type_hash(infos))
            if self.live is not None:
                self.live.add_channel(topic, types[0], self.recorder.definitions[types[0]])
            sub = self.create_subscription(cls, topic, lambda data, t=topic: self._on_message(t, data), qos,
                                           raw=True)
            self._subs[topic] = (sub, key)

    def _on_message(self, topic: str, data: bytes) -> None:
        now = self.get_clock().now().nanoseconds
        if now <= 0:  # sim time before the first /clock
            if len(self._pending) >= MAX_PENDING:
                self._pending.pop(0)
                self.dropped_pending += 1
            self._pending.append((topic, data))
            return
        for t, d in self._pending:
            self._write(t, d, now)
        self._pending.clear()
        self._write(topic, data, now)

    def _write(self, topic: str, data: bytes, now: int) -> None:
        seq = self._sequence.get(topic, 0) + 1
        self._sequence[topic] = seq
        self.recorder.write(topic, data, now, sequence=seq)
        if self.live is not None:
            self.live.write(topic, data, now)

    def destroy_node(self) -> None:
        self.recorder.close()
        write_metadata(self.config.bag_dir, [self.config.mcap_path])  # the folder is now a rosbag2 bag
        if self.live is not None:
            self.live.close()
        missing = sorted(self.recorder.missing_definitions)
        # after SIGINT the context is already shut down: /rosout is gone, so say it on stderr
        say = self.get_logger().info if self.context.ok() else (lambda text: print(text, file=sys.stderr))
        if missing:
            say(f"no .msg definition found for {missing}: Foxglove cannot decode those")
        say(f"closed {self.config.mcap_path}: {self.recorder.message_count} messages (bag {self.config.bag_dir})")
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    """`uas-record [-o FILE] [TOPIC ...]` (plus any --ros-args)."""
    argv = sys.argv if argv is None else argv
    parser = argparse.ArgumentParser(prog="uas-record", description="Record topics of the graph into MCAP.")
    parser.add_argument("-o", "--output", help="MCAP file (its folder becomes the bag) or bag folder "
                        "(default: parameter 'output', run.mcap)")
    parser.add_argument("topics", nargs="*", help="topics to record (default: all)")
    parser.add_argument("--foxglove", type=int, nargs="?", const=DEFAULT_PORT, metavar="PORT",
                        help=f"also serve a live Foxglove WebSocket view on 127.0.0.1:PORT (default {DEFAULT_PORT})")
    args = parser.parse_args(remove_ros_args(argv)[1:])
    overrides = ([Parameter("output", value=args.output)] if args.output else []) + (
        [Parameter("topics", value=" ".join(args.topics))] if args.topics else []) + (
        [Parameter("foxglove_port", value=args.foxglove)] if args.foxglove is not None else [])
    return run_node(lambda: RecorderNode(parameter_overrides=overrides), argv)


if __name__ == "__main__":
    sys.exit(main())
