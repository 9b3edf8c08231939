"""The one `main()` of every node executable: init, spin, clean exit on SIGINT/SIGTERM, exit code.

Why here: rclpy 7.1 (Jazzy) `rclpy.init()` is not a context manager, and every node needs the same handling of
KeyboardInterrupt / ExternalShutdownException and of a configuration error at start (exit code 2 with a message
naming the field, instead of a traceback).
"""

from __future__ import annotations

import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node


def run_node(make_node: Callable[[], Node], argv: list[str] | None = None) -> int:
    """Create the node with `make_node()` after rclpy.init, spin it until shutdown; return the exit code."""
    rclpy.init(args=sys.argv if argv is None else argv)
    node: Node | None = None
    code = 0
    try:
        node = make_node()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:  # invalid configuration: the message names the field
        print(f"configuration error: {exc}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
