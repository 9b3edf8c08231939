"""Configuration and coverage-area validation: invalid input is refused with a reason naming the field."""

import math

import pytest
import yaml

from uas_planner.config import CoverageArea, Mission, ObstacleLabel, PlannerConfig, load_mission

SQUARE = ((0, 0), (100, 0), (100, 100), (0, 100))


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"boundary": ((0, 0), (100, 100), (100, 0), (0, 100))}, "area.boundary"),               # bow-tie
    ({"boundary": ((0, 0), (math.nan, 0), (100, 100))}, "area.boundary"),
    ({"boundary": ((0, 0), (1, 1))}, "area.boundary"),
    ({"boundary": SQUARE, "obstacles": [((200, 200), (210, 200), (210, 210))]}, "area.obstacles[0]"),
    ({"boundary": SQUARE, "obstacles": [((10, 10), (20, 10), (20, 20)), ((90, 90), (110, 90), (110, 110))]},
     "area.obstacles[1]"),
    ({"boundary": SQUARE, "obstacles": [((10, 10), (20, 10), (math.inf, 20))]}, "area.obstacles[0]"),
    ({"boundary": "not a ring"}, "area.boundary"),
])
def test_invalid_area_refused_naming_field(kwargs, field):
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        CoverageArea(**kwargs)


@pytest.mark.parametrize(("sensor", "why"), [(0.0, "> 0"), (-1.0, "> 0"), (math.nan, "> 0"), (150.0, "larger")])
def test_invalid_sensor_range_refused(sensor, why):
    with pytest.raises(ValueError, match=f"mission.sensor_range: .*{why}"):
        Mission(CoverageArea(SQUARE), sensor, 0.0, 60.0, 30.0)


@pytest.mark.parametrize(("ring", "sensor"), [(SQUARE, 0.3), (((-1e12, -1e12), (1e12, -1e12), (1e12, 1e12),
                                                                 (-1e12, 1e12)), 25.0)])
def test_an_area_too_large_for_its_sensor_range_is_refused_before_decomposition(ring, sensor):
    with pytest.raises(ValueError, match=r"mission.sensor_range: .*too small for the area"):
        Mission(CoverageArea(ring), sensor, 0.0, 60.0, 30.0)
    Mission(CoverageArea(SQUARE), 0.5, 0.0, 60.0, 30.0)  # 40,000 footprints: still fine


@pytest.mark.parametrize(("name", "value"), [("refresh_time", 0.0), ("altitude", -5.0), ("orientation_deg", math.nan)])
def test_invalid_mission_values(name, value):
    args = {"area": CoverageArea(SQUARE), "sensor_range": 10.0, "orientation_deg": 0.0, "refresh_time": 60.0,
            "altitude": 30.0, name: value}
    with pytest.raises(ValueError, match=f"mission.{name}"):
        Mission(**args)


@pytest.mark.parametrize(("name", "value"), [("speed", 0.0), ("period", -1.0), ("tasks_per_agent", 0),
                                             ("tasks_per_agent", 1.5), ("covered_fraction", 1.5),
                                             ("agent_timeout", math.inf), ("grid_resolution", 50.0)])
def test_invalid_planner_config(name, value):
    with pytest.raises(ValueError, match=f"planner.{name}"):
        PlannerConfig(**{name: value})


def test_unknown_keys_refused():
    with pytest.raises(ValueError, match="unknown keys"):
        PlannerConfig.from_dict({"sensor_rnage": 10.0})
    with pytest.raises(ValueError, match="unknown keys"):
        Mission.from_dict({"polygon": SQUARE, "holes": []})
    with pytest.raises(ValueError, match=r"area.obstacles\[0\]"):
        Mission.from_dict({"polygon": SQUARE, "obstacles": [{"polygon": SQUARE}]})
    with pytest.raises(ValueError, match="area_yaml"):
        load_mission("polygon: [[0, 0], [1")


def test_defaults_and_roundtrip():
    cfg = PlannerConfig()
    assert cfg.cell == cfg.sensor_range / 4
    m = load_mission()
    assert len(m.area.obstacles) == 4 and m.area.labels[0] == ObstacleLabel("tower", "tower", 40.0)
    assert Mission.from_dict(m.to_dict()) == m
    assert load_mission(yaml.safe_dump(m.to_dict())) == m


AIRPORT_AREA = """
polygon: [[-400, -700], [400, -700], [400, -300], [-400, -300]]
obstacles:
  - {name: tower, kind: tower, footprint: [[142, -408], [158, -408], [158, -392], [142, -392]], height: 40.0}
  - {name: hangar_west, kind: hangar, footprint: [[-290, -400], [-210, -400], [-210, -360], [-290, -360]], height: 18.0}
sensor_range: 50.0
orientation_deg: 0.0
decay_time: 240.0
patrol_altitude: 30.0
"""


def test_launcher_area_yaml_is_accepted():
    """The launcher passes a scenario's `area:` (uas_sim scenario schema, as in scenarios/airport.yaml) verbatim."""
    m = load_mission(AIRPORT_AREA)
    assert (m.sensor_range, m.orientation_deg, m.refresh_time, m.altitude) == (50.0, 0.0, 240.0, 30.0)
    assert [lab.kind for lab in m.area.labels] == ["tower", "hangar"]
    assert m.area.free().area == pytest.approx(800 * 400 - 16 * 16 - 80 * 40)
