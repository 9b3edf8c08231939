"""The one `main()` of every node executable: init, spin, clean exit on SIGINT/SIGTERM, exit code.

Why here: rclpy 7.1 (Jazzy) `rclpy.init()` is not a context manager, and every node needs the same handling of
KeyboardInterrupt / ExternalShutdownException and of a configuration error at start (exit code 2 with a message
naming the field, instead of a traceback). Only a ValueError raised while the node is built is a configuration
error; one raised later, in a callback, is a bug and exits 1 with its traceback (issue 18: a reach-cycle failure
was reported as "configuration error").
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node


def run_node(make_node: Callable[[], Node], argv: list[str] | None = None) -> int:
    """Create the node with `make_node()` after rclpy.init, spin it until shutdown; return the exit code.

    DDS discovery defaults to LOCALHOST when the environment does not choose (a node started by hand must not
    multicast on the machine's network); `-h`/`--help` before `--ros-args` prints the node's description and exits.
    """
    argv = sys.argv if argv is None else argv
    own_args = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if "-h" in own_args or "--help" in own_args:
        doc = sys.modules[getattr(make_node, "__module__", "__main__")].__doc__ or ""
        print(f"usage: {Path(argv[0]).name} [--ros-args -r __ns:=/NS -p name:=value --params-file FILE]\n\n{doc}")
        return 0
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rclpy.init(args=argv)
    node: Node | None = None
    code = 0
    try:
        try:
            node = make_node()
        except ValueError as exc:  # invalid configuration, at start only: the message names the field
            print(f"configuration error: {exc}", file=sys.stderr)
            return 2
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()  # a ValueError from a callback is a runtime error: traceback, exit 1 (not "configuration")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # a SIGINT that shuts the context down while the executor takes a message makes rclpy 7.1 raise from
        # take_message ("Unable to convert call argument '0' to Python object": CI, an agent stopped by SIGINT);
        # that is the requested shutdown, anything else is a real error
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
