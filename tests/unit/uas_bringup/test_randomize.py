"""Randomized campaign scenarios: valid (through parse_scenario), reproducible, mixed, and the encounters happen."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from shapely.geometry import Point, Polygon

from uas_bringup.randomize import AIRCRAFT_KINDS, RandomizeConfig, random_scenario, random_scenario_data
from uas_bringup.scenario import parse_scenario
from uas_sim.traffic.flights import Runway
from uas_sim.traffic.flights import flight_spec_from_mapping as flight_spec
from uas_sim.traffic.scenario import build_aircraft

CFG = RandomizeConfig()
N = 8


@pytest.fixture(scope="module")
def scenarios():
    return [random_scenario(7, i) for i in range(N)]


def aircraft_of(s):
    runways = {r["name"]: Runway(r["name"], tuple(r["threshold"]), r["course_deg"], r["length"])
               for r in s.traffic.runways}
    return build_aircraft([flight_spec(f) for f in s.traffic.flights], runways)


def test_counts_and_geometry_within_the_declared_ranges(scenarios):
    for s in scenarios:
        area = Polygon(s.area.polygon)
        assert CFG.agents[0] <= len(s.agents) <= CFG.agents[1]
        assert CFG.aircraft[0] <= len(s.traffic.flights) <= CFG.aircraft[1]
        assert CFG.obstacles[0] <= len(s.area.obstacles) <= CFG.obstacles[1]
        assert CFG.patrol_altitude[0] <= s.area.patrol_altitude <= CFG.patrol_altitude[1]
        obstacles = [Polygon(o.footprint) for o in s.area.obstacles]
        starts = np.array([a.start for a in s.agents])
        assert np.all(starts[:, 2] == 0.0)   # on the ground
        for p in starts:
            assert area.contains(Point(p[:2])) and all(o.distance(Point(p[:2])) > 10.0 for o in obstacles)
        d = np.linalg.norm(starts[:, None, :] - starts[None, :, :], axis=2) + np.eye(len(starts)) * 1e9
        assert d.min() >= CFG.agent_spacing
        assert area.centroid.distance(Point(0, 0)) > 250.0   # the radar's minimum range stays off the area
        wind = yaml.safe_load(s.nodes["agent"]["wind_yaml"])["wind"]
        assert np.hypot(*wind["steady"][:2]) <= CFG.wind_steady_max + 1e-3
        assert wind["gust_bound"] <= CFG.wind_gust_bound_max


def test_reproducible_from_seed_and_index_and_different_otherwise(scenarios):
    data = random_scenario_data(7, 1)
    assert parse_scenario(data, source="random:7:1") == scenarios[1]
    assert scenarios[1] != scenarios[2]
    assert random_scenario_data(8, 1) != data


def test_the_data_is_a_valid_user_file_and_invalid_edits_are_refused():
    data = random_scenario_data(7, 0)
    assert parse_scenario(data).name == "random-7-0"
    data["area"]["patrol_altitude"] = -1.0
    with pytest.raises(ValueError, match=r"scenario\.area\.patrol_altitude"):
        parse_scenario(data)


def test_mixed_traffic_including_radar_only_helicopters(scenarios):
    flights = [f for s in scenarios for f in s.traffic.flights]
    assert {f["kind"] for f in flights} == set(AIRCRAFT_KINDS)
    helis = [f for f in flights if f["kind"] == "helicopter"]
    assert any(not f["cooperative"] and "icao" not in f for f in helis)
    assert len({f["category"] for f in flights}) >= 3


def test_every_aircraft_passes_over_the_area_near_patrol_altitude_inside_the_run(scenarios):
    """The encounters happen: each aircraft's truth passes over the area within the well-clear vertical band of
    the patrol altitude while the agents are airborne, and no ground roll touches the area."""
    total = passed = 0
    for s in scenarios:
        area = Polygon(s.area.polygon)
        for ac in aircraft_of(s):
            total += 1
            t = np.arange(0.0, s.duration, 0.5)
            states = [(tt, ac.state(tt)) for tt in t]
            over = [(tt, st) for tt, st in states if st is not None and not st.on_ground
                    and area.contains(Point(st.pos[:2])) and abs(st.pos[2] - s.area.patrol_altitude) < 76.0]
            passed += bool(over) and min(tt for tt, _ in over) >= 20.0
            ground = [st.pos for _, st in states if st is not None and st.on_ground]
            assert all(area.distance(Point(p[:2])) >= CFG.ground_clearance - 1.0 for p in ground)
    assert passed == total


def test_config_is_validated_with_the_field_name():
    with pytest.raises(ValueError, match=r"randomize\.agents"):
        RandomizeConfig(agents=(5, 3))
    with pytest.raises(ValueError, match=r"randomize\.encounter_window"):
        RandomizeConfig(duration=60.0)
    with pytest.raises(ValueError, match=r"randomize\.kind_weights"):
        RandomizeConfig(kind_weights=(0.0, 0.0, 0.0, 0.0))
