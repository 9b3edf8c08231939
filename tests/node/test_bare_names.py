"""Names resolve to the system's without remaps: a node started bare (`ros2 run uas_sim traffic_node`, no
`-r __ns:=`) takes its default namespace, so it publishes /traffic/tracks and not /tracks beside it."""

from __future__ import annotations

import sys
from pathlib import Path

from rclpy.parameter import Parameter

from uas_planner.planner_node import PlannerNode
from uas_reach.reach_node import ReachNode
from uas_sim.traffic.traffic_node import TrafficNode

PREFIX = Path(sys.prefix)


def test_nodes_built_without_a_namespace_use_the_system_names(ros):
    expected = {TrafficNode: ("/traffic/traffic", {"/traffic/tracks"}),
                PlannerNode: ("/planner/planner", {"/planner/corridors"}),
                ReachNode: ("/reach/reach", {"/reach/tubes", "/reach/alerts"})}
    for cls, (fqn, topics) in expected.items():
        # what `ros2 run` builds: no namespace argument, no remap (the reach node told that the shipped vehicle
        # has no valid tracking-error certificate, or it refuses to start)
        overrides = [Parameter("uncertified", value=True)] if cls is ReachNode else []
        node = cls(context=ros.context, parameter_overrides=overrides)
        try:
            assert node.get_fully_qualified_name() == fqn
            published = {name for name, _ in node.get_publisher_names_and_types_by_node(node.get_name(),
                                                                                         node.get_namespace())}
            assert topics <= published and not {"/tracks", "/corridors", "/tubes", "/alerts"} & published
        finally:
            node.destroy_node()


def test_a_remap_still_wins_over_the_default_namespace(ros):
    node = TrafficNode(context=ros.context, cli_args=["--ros-args", "-r", "__ns:=/elsewhere"])
    try:
        assert node.get_fully_qualified_name() == "/elsewhere/traffic"
    finally:
        node.destroy_node()


def test_traffic_node_started_bare_as_a_process_publishes_the_system_topic(ros, processes):
    proc = processes.start("traffic", [str(PREFIX / "lib" / "uas_sim" / "traffic_node")])
    probe = ros.helper_node("bare_probe")
    ros.spin_until(lambda: ("traffic", "/traffic") in probe.get_node_names_and_namespaces(), timeout=60.0,
                   what="bare traffic node in the graph")
    ros.spin_until(lambda: "/traffic/tracks" in dict(probe.get_topic_names_and_types()), timeout=10.0,
                   what="/traffic/tracks")
    assert "/tracks" not in dict(probe.get_topic_names_and_types())
    assert processes.stop(proc) == 0, proc.log_tail()
