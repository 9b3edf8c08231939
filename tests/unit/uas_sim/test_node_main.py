"""run_node: --help never starts a node; discovery defaults to LOCALHOST when the environment is silent."""

import os

import pytest

from uas_sim import node_main


def _must_not_run():
    raise AssertionError("--help must not create a node")


def test_help_prints_the_module_doc_and_creates_no_node(capsys):
    assert node_main.run_node(_must_not_run, ["uas-x", "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: uas-x") and "run_node" in out  # this test module's doc mentions run_node


def test_discovery_defaults_to_localhost(monkeypatch):
    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE", raising=False)

    def make_node():
        assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
        raise ValueError("node.x: stop here")  # a configuration error: exit code 2, no spin

    assert node_main.run_node(make_node, ["uas-x"]) == 2


@pytest.mark.parametrize("chosen", ["OFF", "LOCALHOST"])  # never SUBNET here: it would multicast
def test_an_explicit_discovery_range_is_kept(monkeypatch, chosen):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", chosen)

    def make_node():
        assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == chosen
        raise ValueError("node.x: stop here")

    assert node_main.run_node(make_node, ["uas-x"]) == 2


def test_a_value_error_in_a_callback_is_not_a_configuration_error(monkeypatch, capsys):
    """Issue 18: the reach node's cycle raised a ValueError and the process reported "configuration error" (2)."""
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")
    from rclpy.node import Node

    def make_node():
        node = Node("node_main_test")

        def tick():
            raise ValueError("interval: lower bound must be <= upper bound")

        node.create_timer(0.01, tick)
        return node

    with pytest.raises(ValueError, match="interval"):
        node_main.run_node(make_node, ["uas-x"])
    assert "configuration error" not in capsys.readouterr().err
