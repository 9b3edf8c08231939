"""Parameters do what they say (uas_sim.parameters): a set is refused with a reason unless the node applies it.

Each node is built in-process and asked through its own parameter API (what `ros2 param set/describe` calls):
fixed parameters are read-only, run-time ones are validated by the node's config and take effect.
"""

from __future__ import annotations

import pytest
from rclpy.parameter import Parameter

from uas_controller.agent_node import AgentNode
from uas_planner.planner_node import PlannerNode
from uas_reach.reach_node import ReachNode
from uas_sim.clock_node import ClockNode
from uas_sim.recorder_node import RecorderNode
from uas_sim.recording import McapRecorder
from uas_sim.replay_node import ReplayNode
from uas_sim.traffic.traffic_node import TrafficNode

RCLPY_OWN = {"use_sim_time", "start_type_description_service"}   # declared (and applied) by rclpy itself


@pytest.fixture
def make(ros):
    made = []

    def build(cls, **params):
        node = cls(**ros.node_kwargs(**params))   # not spun: only the parameter API is exercised
        made.append(node)
        return node

    yield build
    for node in made:
        node.destroy_node()


def _set(node, name, value):
    return node.set_parameters([Parameter(name, value=value)])[0]


def test_agent_fixed_parameters_are_refused_and_battery_endurance_applies(make):
    agent = make(AgentNode, agent_id=9)
    for name, value in (("state_rate", 2.0), ("agent_id", 3), ("start", [1.0, 2.0, 0.0])):
        result = _set(agent, name, value)
        assert not result.successful and "read-only" in result.reason, name
    assert agent.cfg.state_rate == 10.0 and agent.cfg.agent_id == 9
    assert agent.get_parameter("state_rate").value == 10.0
    desc = agent.describe_parameters(["state_rate"])[0]
    assert desc.read_only and "[Hz]" in desc.description and "fixed at start" in desc.description

    assert _set(agent, "battery_endurance", 600).successful          # an integer for a float parameter
    assert agent.cfg.battery_endurance == 600.0
    bad = _set(agent, "battery_endurance", -1.0)
    assert not bad.successful and "agent.battery_endurance" in bad.reason
    wrong_type = _set(agent, "battery_endurance", "long")
    assert not wrong_type.successful and "battery_endurance: must be of type float" in wrong_type.reason
    assert agent.cfg.battery_endurance == 600.0                       # the last good value stays
    both = agent.set_parameters_atomically([Parameter("battery_endurance", value=100.0),
                                            Parameter("state_rate", value=2.0)])
    assert not both.successful and agent.cfg.battery_endurance == 600.0   # all or nothing


def test_reach_safety_model_is_fixed_and_the_budget_is_validated(make):
    reach = make(ReachNode, uncertified=True)   # the shipped vehicle has no valid tracking-error certificate
    assert not _set(reach, "sigma_to_bound", 1.0).successful
    assert not _set(reach, "horizon", 10.0).successful
    too_big = _set(reach, "budget_fraction", 1.5)
    assert not too_big.successful and "reach.budget_fraction: must be <= 1" in too_big.reason
    assert _set(reach, "budget_fraction", 0.5).successful and reach.cfg.budget_fraction == 0.5
    assert reach.cfg.sigma_to_bound == 3.0


def test_planner_save_period_is_validated(make):
    planner = make(PlannerNode)
    zero = _set(planner, "state_save_period", 0.0)
    assert not zero.successful and "planner.state_save_period: must be > 0" in zero.reason
    assert _set(planner, "state_save_period", 2).successful and planner.save_period == 2.0
    assert not _set(planner, "period", 0.5).successful


@pytest.mark.parametrize(("cls", "params", "runtime"), [
    (AgentNode, {}, {"battery_endurance"}),
    (ReachNode, {"uncertified": True}, {"budget_fraction", "zonotope_order"}),
    (PlannerNode, {}, {"state_save_period"}),
    (TrafficNode, {}, set()),
    (ClockNode, {}, {"real_time_factor"}),
    (RecorderNode, {"output": "run.mcap"}, set()),
    (ReplayNode, {"input": "in.mcap"}, set()),
])
def test_every_declared_parameter_is_read_only_or_changeable_at_run_time(make, tmp_path, cls, params, runtime):
    McapRecorder(tmp_path / "in.mcap").close()
    node = make(cls, **{k: str(tmp_path / v) if k in ("output", "input") else v for k, v in params.items()})
    names = [n for n in node._parameters if n not in RCLPY_OWN]
    descriptors = dict(zip(names, node.describe_parameters(names), strict=True))
    assert {n for n, d in descriptors.items() if not d.read_only} == runtime
    assert all(("fixed at start" in d.description) == d.read_only for d in descriptors.values())
