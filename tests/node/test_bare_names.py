"""Names resolve to the system's without remaps: a node started bare (`ros2 run uas_sim traffic_node`, no
`-r __ns:=`) takes its default namespace, so it publishes /traffic/tracks and not /tracks beside it; an agent
started bare takes /uav<agent_id> from its agent_id parameter."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from rclpy.parameter import Parameter

from uas_controller.agent_node import AgentNode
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


def names(node) -> tuple[set[str], set[str], set[str]]:
    """(published topics, subscribed topics, services) of a node, as the graph shows them."""
    n, ns = node.get_name(), node.get_namespace()
    return ({t for t, _ in node.get_publisher_names_and_types_by_node(n, ns)},
            {t for t, _ in node.get_subscriber_names_and_types_by_node(n, ns)},
            {s for s, _ in node.get_service_names_and_types_by_node(n, ns)})


def test_planner_service_and_subscriptions_resolve_to_the_system_names(ros):
    node = PlannerNode(context=ros.context)
    try:
        _pub, subs, services = names(node)
        assert "/traffic/tracks" in subs and "/planner/set_coverage_area" in services
    finally:
        node.destroy_node()


@pytest.mark.parametrize("how", ["override", "command_line", "params_file"])
def test_agent_built_without_a_namespace_takes_it_from_its_agent_id(ros, how, tmp_path):
    params = tmp_path / "params.yaml"   # a section any agent matches (docs/development.md, "Node names")
    params.write_text("/**/agent:\n  ros__parameters:\n    agent_id: 3\n")
    args = {"override": {"parameter_overrides": [Parameter("agent_id", value=3)]},
            "command_line": {"cli_args": ["--ros-args", "-p", "agent_id:=3"]},   # what `ros2 run ... -p` gives
            "params_file": {"cli_args": ["--ros-args", "--params-file", str(params)]}}[how]
    node = AgentNode(context=ros.context, **args)
    try:
        assert node.get_fully_qualified_name() == "/uav3/agent"
        pubs, subs, services = names(node)
        assert {"/uav3/state", "/uav3/pose", "/uav3/path", "/diagnostics"} <= pubs
        assert {"/uav3/assignment", "/uav3/alert", "/uav3/mode_cmd", "/traffic/tracks", "/reach/tubes",
                "/planner/corridors"} <= subs
        assert "/uav3/set_mode" in services
        assert not {"/state", "/assignment", "/alert"} & (pubs | subs)
    finally:
        node.destroy_node()
    assert ("agent", "/") not in ros.helper_node("probe_left").get_node_names_and_namespaces()


def test_agent_remap_wins_and_a_namespace_of_another_id_is_refused(ros):
    node = AgentNode(context=ros.context, cli_args=["--ros-args", "-r", "__ns:=/uav5", "-p", "agent_id:=5"])
    try:
        assert node.get_fully_qualified_name() == "/uav5/agent"
    finally:
        node.destroy_node()
    with pytest.raises(ValueError, match=r"agent\.agent_id: 2 does not match the namespace /uav5"):
        AgentNode(context=ros.context, cli_args=["--ros-args", "-r", "__ns:=/uav5", "-p", "agent_id:=2"])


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
