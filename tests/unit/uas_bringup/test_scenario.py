"""Scenario files: every packaged scenario loads; every kind of mistake is refused with the field's name."""

from __future__ import annotations

import copy

import pytest
import yaml

from uas_bringup.scenario import load_scenario, packaged_scenarios, parse_scenario


@pytest.fixture(scope="module")
def airport_data() -> dict:
    return yaml.safe_load(packaged_scenarios()["airport"].read_text())


def test_packaged_scenarios_load():
    names = set(packaged_scenarios())
    assert {"airport", "agent_failure", "busy_airport", "large_area"} <= names
    for name in names:
        scenario = load_scenario(name)
        assert scenario.name == name
        assert scenario.duration > 0 and scenario.agents


def test_default_scenario_is_the_airport():
    s = load_scenario()
    assert s.name == "airport"
    assert 4 <= len(s.agents) <= 6
    kinds = [f["kind"] for f in s.traffic.flights]
    assert {"departure", "approach", "helicopter"} <= set(kinds)
    heli = next(f for f in s.traffic.flights if f["kind"] == "helicopter")
    assert heli["cooperative"] is False
    assert {o.kind for o in s.area.obstacles} == {"tower", "hangar"}


def test_agents_from_count_are_spread_on_the_start_line():
    s = load_scenario("airport")
    xs = [a.start[0] for a in s.agents]
    assert xs == sorted(xs) and xs[0] == -300 and xs[-1] == 300
    assert [a.agent_id for a in s.agents] == list(range(len(s.agents)))


def _mutate(data: dict, path: str, value) -> dict:
    out = copy.deepcopy(data)
    node = out
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if isinstance(node, list) else node[k]
    last = keys[-1]
    if value is KeyError:
        del node[last]
    elif isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return out


@pytest.mark.parametrize(("path", "value", "message"), [
    ("duration", KeyError, "scenario.duration: missing"),
    ("duration", -5, "scenario.duration: must be > 0"),
    ("duration", "long", "scenario.duration: must be a finite number"),
    ("seed", 1.5, "scenario.seed: must be an integer"),
    ("schema_version", 2, "scenario.schema_version"),
    ("origin.lat", 95.0, "scenario.origin.lat"),
    ("area.polygon", [[0, 0], [10, 10], [10, 0], [0, 10]], "scenario.area.polygon: must be a simple"),
    ("area.polygon", [[0, 0], [1, 1]], "scenario.area.polygon: must be a list of at least 3"),
    ("area.polygon.1", [400, float("nan")], "scenario.area.polygon[1]"),
    ("area.sensor_range", 0, "scenario.area.sensor_range: must be > 0"),
    ("area.sensor_range", 5000.0, "scenario.area.sensor_range: 5000.0 m is larger than the area"),
    ("area.obstacles.0.footprint", [[1000, 0], [1010, 0], [1010, 10]],
     "scenario.area.obstacles[0].footprint: must lie"),
    ("area.obstacles.0.kind", "volcano", "scenario.area.obstacles[0].kind"),
    ("area.obstacles.1.height", 0, "scenario.area.obstacles[1].height"),
    ("agents.count", 0, "scenario.agents.count"),
    ("agents.backend", "carrier-pigeon", "scenario.agents.backend"),
    ("agents.start_line", [[0, 0]], "scenario.agents.start_line"),
    ("traffic.flights.0.runway", "36", "scenario.traffic.flights[0].runway: unknown runway"),
    ("traffic.flights.0.kind", "teleport", "scenario.traffic.flights[0]: flight.kind"),
    ("traffic.flights.0.category", "dragon", "scenario.traffic.flights[0]: flight.category"),
    ("traffic.flights.0.wings", 2, "scenario.traffic.flights[0]: unknown key(s) ['wings']"),
    ("traffic.runways.0.length", -1, "scenario.traffic.runways[0]"),
    ("safety.nmac", {"horizontal": 700, "vertical": 30}, "scenario.safety.nmac: the NMAC volume"),
    ("safety.agent_separation", -1, "scenario.safety.agent_separation"),
    ("nodes", {"autopilot": {}}, "scenario.nodes"),
    ("colour", "red", "scenario: unknown key(s) ['colour']"),
])
def test_bad_fields_are_refused_by_name(airport_data, path, value, message):
    bad = _mutate(airport_data, path, value) if path != "colour" else {**airport_data, "colour": value}
    with pytest.raises(ValueError) as err:
        parse_scenario(bad)
    assert message in str(err.value)


def test_explicit_agent_list_and_faults(airport_data):
    data = copy.deepcopy(airport_data)
    data["agents"] = {"list": [{"id": 3, "start": [0, -650, 0]}, {"id": 7, "start": [50, -650, 0]}]}
    data["faults"] = [{"at": 10.0, "kill": "agent", "id": 7}]
    s = parse_scenario(data)
    assert [a.agent_id for a in s.agents] == [3, 7]
    assert s.faults[0].target_id == 7
    data["agents"]["list"][1]["id"] = 3
    with pytest.raises(ValueError, match=r"agent ids must be unique"):
        parse_scenario(data)
    data["agents"]["list"][1]["id"] = 8
    with pytest.raises(ValueError, match=r"scenario\.faults: no agent with id 7"):
        parse_scenario(data)


def test_unknown_scenario_name_lists_the_packaged_ones():
    with pytest.raises(ValueError, match=r"packaged: .*airport"):
        load_scenario("no_such_scenario")


def test_invalid_yaml_file(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("name: [unclosed\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        load_scenario(path)
