"""Composition: every node kind of the launch plan maps to the node class its executable runs."""

import importlib

import pytest

from uas_bringup.compose import NODE_CLASSES, main, node_class
from uas_bringup.launch_plan import EXECUTABLES


def test_every_launched_kind_has_its_node_class_and_the_same_entry_module():
    assert set(NODE_CLASSES) == set(EXECUTABLES) - {"compose"}
    for kind in NODE_CLASSES:
        cls = node_class(kind)
        module = importlib.import_module(cls.__module__)
        assert callable(module.main), f"{kind}: the executable's module defines the class"


def test_unknown_kind_and_bad_node_lists_are_refused(capsys):
    with pytest.raises(ValueError, match="unknown node kind 'autopilot'"):
        node_class("autopilot")
    assert main(["uas-compose", "--nodes", '[["autopilot", "/"]]']) == 2
    assert main(["uas-compose", "--nodes", "not json"]) == 2
    assert "--nodes" in capsys.readouterr().err
