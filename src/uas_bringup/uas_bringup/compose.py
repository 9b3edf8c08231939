"""`uas-compose`: every node of a run in ONE process (composition), for large scales on small machines.

The launcher (`uas-launch --single-process`) starts this with the run's params file and the list of nodes; the nodes
are the same classes the per-process executables run, created in one rclpy context with their namespaces, on one
executor. Parameters reach each node by its fully qualified name from the params file, exactly as in separate
processes. Faults that kill a process cannot be injected here (the launcher refuses them).
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

# kind -> (module, class): the node classes behind the executables of launch_plan.EXECUTABLES
NODE_CLASSES = {
    "traffic": ("uas_sim.traffic.traffic_node", "TrafficNode"),
    "planner": ("uas_planner.planner_node", "PlannerNode"),
    "reach": ("uas_reach.reach_node", "ReachNode"),
    "agent": ("uas_controller.agent_node", "AgentNode"),
    "clock": ("uas_sim.clock_node", "ClockNode"),
    "recorder": ("uas_sim.recorder_node", "RecorderNode"),
}


def node_class(kind: str) -> type:
    if kind not in NODE_CLASSES:
        raise ValueError(f"nodes: unknown node kind {kind!r} (known: {sorted(NODE_CLASSES)})")
    module, name = NODE_CLASSES[kind]
    return getattr(importlib.import_module(module), name)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    ros_at = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    parser = argparse.ArgumentParser(prog="uas-compose", description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", required=True,
                        help='JSON list of [kind, namespace], e.g. [["agent", "/uav0"], ["clock", "/"]]')
    args = parser.parse_args(argv[1:ros_at])
    try:
        specs = [(str(kind), str(ns)) for kind, ns in json.loads(args.nodes)]
        classes = [node_class(kind) for kind, _ in specs]
    except (ValueError, TypeError) as exc:
        print(f"uas-compose: --nodes: {exc}", file=sys.stderr)
        return 2
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rclpy.init(args=argv)
    nodes = []
    executor = SingleThreadedExecutor()
    code = 0
    try:
        for cls, (_, namespace) in zip(classes, specs, strict=True):
            nodes.append(cls(namespace=namespace))
            executor.add_node(nodes[-1])
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:  # a node's configuration: the message names the field
        print(f"configuration error: {exc}", file=sys.stderr)
        code = 2
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
