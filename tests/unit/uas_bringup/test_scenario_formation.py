"""The scenario's formation section (uas_bringup/scenario.py `_formation`): parsed into a FormationSpec with its gate
resolved, and every mistake refused naming the field."""

from __future__ import annotations

import copy

import pytest
import yaml

from uas_bringup.scenario import load_scenario, packaged_scenarios, parse_scenario


@pytest.fixture(scope="module")
def data() -> dict:
    return yaml.safe_load(packaged_scenarios()["formation_transit"].read_text())


def test_the_shipped_formation_scenario_is_eight_agents_two_km_out_with_a_kill_half_way():
    s = load_scenario("formation_transit")
    f = s.formation
    assert f is not None and f.shape == "wedge" and f.reference == "virtual" and len(s.agents) == 8
    launch = sum(a.start[1] for a in s.agents) / 8
    assert f.gate[1] - launch == pytest.approx(2000.0)
    assert [(x.kill, x.target_id) for x in s.faults] == [("agent", 3)]


def test_without_a_gate_the_formation_flies_to_the_nearest_point_of_the_area(data):
    d = copy.deepcopy(data)
    del d["formation"]["gate"]
    d["agents"] = {"count": 8, "start_line": [[-50, 0], [370, 0]]}   # launch (160, 0): nearest point (160, 2000)
    assert parse_scenario(d).formation.gate == pytest.approx((160.0, 2000.0))


def test_scenarios_without_a_formation_have_none():
    assert load_scenario("airport").formation is None


@pytest.mark.parametrize("change, field", [
    ({"shape": "star"}, "scenario.formation.shape"),
    ({"spacing": "wide"}, "scenario.formation.spacing"),
    ({"spacing": 6.0}, "scenario.formation.spacing"),          # moving slots 4.2 m apart < 5 m separation
    ({"spacing": 30.0}, "scenario.formation.spacing"),         # the weights' ordering fails for 8 agents
    ({"gate": [0, 1000]}, "scenario.formation.gate"),          # not in the area
    ({"gate": [0]}, "scenario.formation.gate"),
    ({"colour": "red"}, "scenario.formation"),
    ({"shape": "custom", "offsets": [[0, 0, 0], [-30, 30, 0]]}, "scenario.formation.offsets"),  # 2 slots, 8 agents
    ({"offsets": [[0, 0]]}, "scenario.formation.offsets[0]"),
    ({"heading_deg": 400}, "scenario.formation.heading_deg"),
    ({"reconfigure_speed": 5.0}, "scenario.formation.reconfigure_speed"),
    ({"return_leg": "yes"}, "scenario.formation.return_leg"),
])
def test_bad_formations_are_refused_naming_the_field(data, change, field):
    d = copy.deepcopy(data)
    d["formation"].update(change)
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        parse_scenario(d)
