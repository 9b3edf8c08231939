"""`uas-topic`: list, echo and hz for topics — a small stand-in for `ros2 topic` where ros2cli is not installed.

On a real ROS install `ros2 topic echo /uav0/state` works as well (uas_msgs is a normal interface package).
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
import time
from collections import deque
from typing import Any

import rclpy
import yaml
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

DISCOVERY_WAIT_S = 1.5


def message_class(type_name: str) -> type:
    """'pkg/msg/Name' -> the generated Python class."""
    parts = type_name.split("/")
    if len(parts) != 3:
        raise ValueError(f"type: expected 'pkg/msg/Name', got {type_name!r}")
    pkg, kind, name = parts
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def to_plain(msg: Any) -> Any:
    """A message as plain Python data (dicts, lists, numbers, strings) for YAML printing."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: to_plain(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ in ("array", "ndarray"):
        return [to_plain(v) for v in msg]
    if isinstance(msg, float) and not math.isfinite(msg):
        return str(msg)
    if hasattr(msg, "item"):  # numpy scalar
        return msg.item()
    return msg


def _qos_like_publishers(node: Node, topic: str) -> QoSProfile:
    """Reliable + transient_local only when every publisher offers it, so we match them all."""
    infos = node.get_publishers_info_by_topic(topic)
    reliable = bool(infos) and all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = bool(infos) and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QoSProfile(
        depth=10,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def _wait_for_type(node: Node, topic: str, timeout: float) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for name, types in node.get_topic_names_and_types():
            if name == topic and types:
                return types[0]
        rclpy.spin_once(node, timeout_sec=0.05)
    raise TimeoutError(f"no publisher of {topic} seen within {timeout:.1f} s")


def cmd_list(node: Node, args: argparse.Namespace) -> int:
    end = time.monotonic() + args.wait
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    for name, types in sorted(node.get_topic_names_and_types()):
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def cmd_echo(node: Node, args: argparse.Namespace) -> int:
    type_name = args.type or _wait_for_type(node, args.topic, args.timeout)
    cls = message_class(type_name)
    received = 0

    def on_msg(msg: Any) -> None:
        nonlocal received
        received += 1
        print(yaml.safe_dump(to_plain(msg), sort_keys=False, width=120).rstrip())
        print("---", flush=True)

    node.create_subscription(cls, args.topic, on_msg, _qos_like_publishers(node, args.topic))
    deadline = time.monotonic() + args.timeout
    while args.count == 0 or received < args.count:
        rclpy.spin_once(node, timeout_sec=0.1)
        if args.count and time.monotonic() > deadline:
            print(f"uas-topic: only {received} of {args.count} messages on {args.topic} within "
                  f"{args.timeout:.1f} s", file=sys.stderr)
            return 1
    return 0


def cmd_hz(node: Node, args: argparse.Namespace) -> int:
    cls = message_class(args.type or _wait_for_type(node, args.topic, args.timeout))
    stamps: deque[float] = deque(maxlen=args.window)
    node.create_subscription(cls, args.topic, lambda _m: stamps.append(time.monotonic()),
                             _qos_like_publishers(node, args.topic))
    next_report = time.monotonic() + 1.0
    end = time.monotonic() + args.duration if args.duration else math.inf
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.monotonic() >= next_report:
            next_report += 1.0
            if len(stamps) >= 2:
                rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
                print(f"{args.topic}: average rate {rate:.2f} Hz over {len(stamps)} messages", flush=True)
            else:
                print(f"{args.topic}: no messages yet", flush=True)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="uas-topic", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="list topics")
    p.add_argument("-t", "--show-types", action="store_true")
    p.add_argument("--wait", type=float, default=DISCOVERY_WAIT_S, help="discovery wait [s]")
    p.set_defaults(run=cmd_list)
    for name, run in (("echo", cmd_echo), ("hz", cmd_hz)):
        p = sub.add_parser(name)
        p.add_argument("topic")
        p.add_argument("--type", help="pkg/msg/Name (default: from the graph)")
        p.add_argument("--timeout", type=float, default=10.0, help="wait for a publisher / messages [s]")
        p.set_defaults(run=run)
    sub.choices["echo"].add_argument("-n", "--count", type=int, default=0, help="exit after N messages")
    sub.choices["hz"].add_argument("--window", type=int, default=100)
    sub.choices["hz"].add_argument("--duration", type=float, default=0.0, help="stop after [s] (0: never)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    code = 0
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # as run_node: never multicast by default
    rclpy.init()
    node: Node | None = None
    try:
        node = Node("uas_topic", start_parameter_services=False)
        code = args.run(node, args)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (TimeoutError, ValueError, ModuleNotFoundError, AttributeError) as exc:
        print(f"uas-topic: {exc}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            node.destroy_node()  # before the context goes: a node outliving it can crash the interpreter at exit
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
