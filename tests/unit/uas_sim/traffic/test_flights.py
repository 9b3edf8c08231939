"""Scripted flights: every phase is physically plausible for its category (limits from performance.py)."""

import math

import numpy as np
import pytest
from unit.uas_sim.traffic.flight_library import RUNWAYS, SPECS

from uas_sim.traffic.flights import (
    FLIGHT_KINDS,
    LINEUP_S,
    ROTATION_S,
    TAXI_SPEED,
    FlightSpec,
    flight_spec_from_mapping,
    load_runways,
)
from uas_sim.traffic.performance import G0, performance_for
from uas_sim.traffic.track import EmitterCategory as C


def _build(spec):
    return FLIGHT_KINDS[spec.kind](spec, RUNWAYS)


def _ground_contact(tr):
    """Sample-interval indices touching a ground-contact change (touchdown impacts are real velocity
    steps)."""
    change = np.flatnonzero(np.diff(tr.on_ground.astype(int)) != 0)
    return set(change) | set(change + 1) | set(change - 1)


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: f"{s.kind}-{s.category.name}")
def test_flight_is_physically_plausible(spec):
    tr = _build(spec)
    perf = performance_for(spec.category)
    speed = np.hypot(tr.vel[:, 0], tr.vel[:, 1])
    assert speed.max() <= perf.max_speed
    assert tr.vel[:, 2].max() <= perf.max_climb + 1e-9
    assert tr.vel[:, 2].min() >= -perf.max_descent - 1e-9
    ground_z = 50.0
    assert tr.pos[:, 2].min() >= ground_z - 1e-6
    np.testing.assert_allclose(tr.pos[tr.on_ground, 2], ground_z, atol=1e-9)
    # position is the integral of velocity (the oracle for the builder), and accelerations are bounded
    dt = np.diff(tr.t)[:, None]
    skip = _ground_contact(tr)
    keep = np.array([k not in skip for k in range(len(dt))])
    np.testing.assert_allclose(
        (np.diff(tr.pos, axis=0) / dt)[keep], (0.5 * (tr.vel[1:] + tr.vel[:-1]))[keep], atol=1e-6
    )
    accel = np.linalg.norm(np.diff(tr.vel, axis=0) / dt, axis=1)[keep]
    assert accel.max() <= 0.5 * G0  # bank 25 deg -> 0.47 g lateral; longitudinal < 0.25 g


def test_departure_phases():
    spec = SPECS[0]
    tr, perf, rwy = _build(spec), performance_for(C.LARGE), RUNWAYS["27"]
    speed = np.hypot(tr.vel[:, 0], tr.vel[:, 1])
    liftoff = int(np.argmin(tr.on_ground))  # first airborne sample
    assert tr.t[liftoff] - tr.t[0] > LINEUP_S
    assert perf.rotate_speed <= speed[liftoff - 1] <= perf.rotate_speed + perf.takeoff_accel * ROTATION_S + 1e-6
    along = (tr.pos[liftoff] - np.asarray(rwy.threshold)) @ rwy.direction
    assert 0 < along < rwy.length  # lifts off on the runway (takeoff roll ~1.4 km for an A320 class)
    assert not tr.on_ground[liftoff:].any()
    assert tr.pos[-1, 2] == pytest.approx(rwy.elevation + spec.climb_height, abs=0.5)
    climb = tr.vel[:, 2] > perf.climb_rate - 1e-9  # steady initial climb
    np.testing.assert_allclose(speed[climb], perf.climb_speed, rtol=1e-6)


@pytest.mark.parametrize("spec", [SPECS[3], SPECS[4]], ids=["large-3deg", "small-3.5deg"])
def test_approach_glide_slope_flare_and_roll(spec):
    tr, perf, rwy = _build(spec), performance_for(spec.category), RUNWAYS[spec.runway]
    height = tr.pos[:, 2] - rwy.elevation
    speed = np.hypot(tr.vel[:, 0], tr.vel[:, 1])
    glide = height > perf.flare_height + 0.5
    angle = np.degrees(np.arctan2(-tr.vel[glide, 2], speed[glide]))
    np.testing.assert_allclose(angle, spec.glide_deg, atol=1e-6)
    # on the slope that passes through the aim point
    to_aim = spec.aim_distance - (tr.pos[glide] - np.asarray(rwy.threshold)) @ rwy.direction
    np.testing.assert_allclose(height[glide], to_aim * math.tan(math.radians(spec.glide_deg)), atol=0.5)
    touchdown = int(np.argmax(tr.on_ground))
    along = (tr.pos[touchdown] - np.asarray(rwy.threshold)) @ rwy.direction
    assert 0 < along < rwy.length / 3  # touchdown zone
    assert -tr.vel[touchdown - 1, 2] == pytest.approx(perf.touchdown_sink, abs=1e-6)  # flare reduced the sink
    assert speed[-1] == pytest.approx(TAXI_SPEED)
    end = (tr.pos[-1] - np.asarray(rwy.threshold)) @ rwy.direction
    assert end < rwy.length  # stops on the runway


@pytest.mark.parametrize("spec", [SPECS[5], SPECS[6]], ids=["left-2", "right-1"])
def test_pattern_circuits(spec):
    tr, rwy = _build(spec), RUNWAYS[spec.runway]
    liftoffs = np.flatnonzero(np.diff(tr.on_ground.astype(int)) == -1)
    assert len(liftoffs) == spec.circuits
    assert tr.pos[:, 2].max() == pytest.approx(rwy.elevation + spec.pattern_height, abs=1.0)
    rel = tr.pos - np.asarray(rwy.threshold)
    lateral = rel @ rwy.right
    # the circuit is on the declared side, and the final turn rolls out on the centreline
    assert (np.median(lateral[lateral != 0]) < 0) == spec.left_hand
    final = (tr.pos[:, 2] - rwy.elevation < 20.0) & ~tr.on_ground & (tr.vel[:, 2] < 0)
    assert np.abs(lateral[final]).max() < 5.0
    touchdowns = np.flatnonzero(np.diff(tr.on_ground.astype(int)) == 1) + 1
    assert len(touchdowns) == spec.circuits
    assert np.all((rel[touchdowns] @ rwy.direction > 0) & (rel[touchdowns] @ rwy.direction < rwy.length / 3))


def test_crossing_is_level_and_straight():
    spec = SPECS[7]
    tr = _build(spec)
    np.testing.assert_allclose(tr.pos[:, 2], spec.start[2])
    np.testing.assert_allclose(np.hypot(tr.vel[:, 0], tr.vel[:, 1]), performance_for(C.LIGHT).cruise_speed)
    assert tr.end - tr.start == pytest.approx(spec.duration)


def test_helicopter_visits_waypoints_low_level_and_lands():
    spec = SPECS[8]
    tr = _build(spec)
    for wp in spec.waypoints:
        assert np.hypot(*(tr.pos[:, :2] - wp).T).min() < 30.0
    assert tr.pos[:, 2].max() == pytest.approx(spec.start[2] + spec.height, abs=0.5)
    assert tr.on_ground[0] and tr.on_ground[-1]
    np.testing.assert_allclose(tr.pos[-1, :2], spec.waypoints[-1], atol=30.0)


def test_interpolated_state_and_window():
    tr = _build(SPECS[0])
    assert tr.state(tr.start - 0.1) is None and tr.state(tr.end + 0.1) is None
    mid = 0.5 * (tr.t[100] + tr.t[101])
    s = tr.state(mid)
    np.testing.assert_allclose(s.pos, 0.5 * (tr.pos[100] + tr.pos[101]))
    assert tr.state(tr.end) is not None


@pytest.mark.parametrize(
    "kwargs,field",
    [
        ({"kind": "loop"}, "flight.kind"),
        ({"kind": "approach", "glide_deg": 9.0}, "flight.glide_deg"),
        ({"kind": "approach", "icao": 2**24}, "flight.icao"),
        ({"kind": "pattern", "circuits": 0}, "flight.circuits"),
        ({"kind": "helicopter"}, "flight.waypoints"),
    ],
)
def test_invalid_spec_names_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        FlightSpec(**kwargs)


def test_unknown_runway_and_category_name_field():
    with pytest.raises(ValueError, match=r"flight\.runway"):
        _build(FlightSpec("approach", runway="36"))
    with pytest.raises(ValueError, match=r"flight\.category"):
        _build(FlightSpec("approach", runway="27", category=C.GLIDER))


def test_flight_spec_from_yaml_mapping():
    spec = flight_spec_from_mapping(
        {
            "kind": "helicopter",
            "category": "rotorcraft",
            "start": [1, 2, 3],
            "waypoints": [[4, 5]],
            "cooperative": False,
        }
    )
    assert spec.category is C.ROTORCRAFT and spec.start == (1.0, 2.0, 3.0) and spec.waypoints == ((4.0, 5.0),)
    for bad, field in [
        ({"kind": "crossing", "colour": 1}, "flight.colour"),
        ({"kind": "crossing", "category": "jet"}, "flight.category"),
        ({"kind": "helicopter", "waypoints": [[1, "x"]]}, "flight.start"),
    ]:
        with pytest.raises(ValueError, match=field.replace(".", r"\.")):
            flight_spec_from_mapping(bad)


def test_load_runways_names_the_bad_field():
    assert load_runways([{"name": "R1", "threshold": [0, 0, 0], "course_deg": 90, "length": 1000}])[0].name == "R1"
    with pytest.raises(ValueError, match=r"runways\[0\]\.length: missing"):
        load_runways([{"name": "R1", "threshold": [0, 0, 0], "course_deg": 90}])
    with pytest.raises(ValueError, match=r"runways\[1\]: must be a mapping"):
        load_runways([{"name": "R1", "threshold": [0, 0, 0], "course_deg": 90, "length": 1}, "R2"])
    with pytest.raises(ValueError, match=r"runways\[0\].*length"):
        load_runways([{"name": "R1", "threshold": [0, 0, 0], "course_deg": 90, "length": -5}])
    with pytest.raises(ValueError, match=r"runways\[0\].*threshold"):
        load_runways([{"name": "R1", "threshold": [0, 0], "course_deg": 90, "length": 5}])
