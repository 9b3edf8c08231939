"""Aircraft tubes (aircraft.py): sound against the traffic simulator's aircraft flown anywhere in their envelopes and
seen through tracks with errors at their declared bounds; tighter than the per-axis acceleration boxes."""

import math

import numpy as np
import pytest

from uas_reach.aircraft import aircraft_tube, load_aircraft_model
from uas_reach.models import kinematic_position_sets, step_times
from uas_sim.traffic.flights import FLIGHT_KINDS, FlightSpec, Runway
from uas_sim.traffic.performance import G0, PERFORMANCE
from uas_sim.traffic.prediction import (
    BANK_MARGIN_DEG,
    MAX_AIRBORNE_DECEL,
    MAX_LONGITUDINAL_ACCEL,
    MAX_VERTICAL_ACCEL,
    TrackState,
    envelope_for,
)
from uas_sim.traffic.track import EmitterCategory as C
from uas_sim.traffic.trajectory import FlightBuilder

N_STEPS, DT = 40, 0.2   # 8 s: the shipped scenarios' reach horizon


def contained(tube, t, pts):
    """Every point at time t lies in every tube set whose interval covers t (exact 3-D H-representation)."""
    return all(tube.sets[k].contains_points(pts).all() for k in tube.indices_covering(t))


def test_envelopes_dominate_the_simulated_traffic_performance():
    cfg = load_aircraft_model()
    for cat, perf in PERFORMANCE.items():
        env = cfg.envelope(int(cat))
        assert env.max_speed >= perf.max_speed and env.max_climb >= perf.max_climb
        assert env.max_descent >= perf.max_descent
        assert env.max_accel >= G0 * np.tan(np.radians(perf.bank_deg))


def envelope_flight(rng, category, duration=10.0):
    """FlightBuilder (the simulator's integrator) flown with random phases at the envelope's limits."""
    perf, env = PERFORMANCE[category], envelope_for(category)
    lo = max(env.min_airborne_speed, 1.0) * 1.05
    b = FlightBuilder(0.0, (0.0, 0.0, 400.0), float(rng.uniform(0, 360)), speed=float(rng.uniform(lo, perf.max_speed)),
                      climb_rate=float(rng.uniform(-perf.max_descent, perf.max_climb)), on_ground=False,
                      vertical_accel=MAX_VERTICAL_ACCEL)
    lateral = G0 * math.tan(math.radians(perf.bank_deg + BANK_MARGIN_DEG))
    while b.t < duration:
        d = float(rng.uniform(0.3, 2.5))
        acc = float(np.clip(rng.choice([-MAX_AIRBORNE_DECEL, 0.0, MAX_LONGITUDINAL_ACCEL]), (lo - b.v) / d,
                            (perf.max_speed - b.v) / d))
        rate = float(rng.choice([-1.0, 1.0])) * lateral / max(b.v, b.v + acc * d)
        vz = float(np.clip(b.vz + rng.choice([-1.0, 1.0]) * MAX_VERTICAL_ACCEL * d, -perf.max_descent,
                           perf.max_climb))
        b.phase(d, accel=acc, turn_rate=rate, vz_end=vz)
    return b.build()


@pytest.mark.parametrize("radar", [False, True])
@pytest.mark.parametrize("category", [C.LIGHT, C.LARGE, C.ROTORCRAFT], ids=lambda c: c.name)
def test_aircraft_tube_contains_envelope_flights_after_track_age(category, radar):
    cfg = load_aircraft_model()
    rng = np.random.default_rng(int(category) + 10 * radar)
    pb, vb = np.array([15.0, 15.0, 10.0]), np.array([3.0, 3.0, 1.0])
    for _ in range(6):
        traj = envelope_flight(rng, category)
        truth = traj.state(1.0)
        err_p, err_v = rng.choice([-1, 1], 3) * pb, rng.choice([-1, 1], 3) * vb
        track = TrackState(truth.pos + err_p, truth.vel + err_v, pb, vb, category=int(category), radar_only=radar,
                           stamp=1.0)
        now = 1.5   # the track is 0.5 s old
        tube = aircraft_tube(track, now, N_STEPS, DT, cfg)
        assert tube.t_start == pytest.approx(now)
        for t in np.arange(now, now + N_STEPS * DT, 0.05):
            assert contained(tube, t, traj.state(t).pos[None, :]), f"escape at t={t}"


RUNWAYS = {"27": Runway("27", (1000.0, 200.0, 50.0), 270.0, 3000.0)}


@pytest.mark.parametrize("spec", [FlightSpec("departure", runway="27", category=C.SMALL),
                                  FlightSpec("approach", runway="27", category=C.LARGE),
                                  FlightSpec("helicopter", category=C.ROTORCRAFT, start=(0, -500, 50),
                                             waypoints=((2000, 2000), (0, -3000)))], ids=lambda s: s.kind)
def test_aircraft_tube_contains_the_flight_library(spec):
    cfg = load_aircraft_model()
    traj = FLIGHT_KINDS[spec.kind](spec, RUNWAYS)
    rng = np.random.default_rng(3)
    for stamp in rng.uniform(traj.start, traj.end - 9.0, 8):
        truth = traj.state(stamp)
        track = TrackState(truth.pos, truth.vel, [10.0, 10.0, 8.0], [2.0, 2.0, 1.0], int(spec.category),
                           on_ground=truth.on_ground, stamp=stamp)
        tube = aircraft_tube(track, stamp, N_STEPS, DT, cfg)
        for t in np.arange(stamp, stamp + N_STEPS * DT, 0.1):
            assert contained(tube, t, traj.state(t).pos[None, :]), f"{spec.kind}: escape at t={t - stamp}"


def _area(z):
    """Area of the zonotope's horizontal projection: 4 Σ_{i<j} |det(g_i, g_j)|."""
    g = z.G[:2]
    return 4.0 * sum(abs(np.linalg.det(g[:, [i, j]])) for i in range(g.shape[1]) for j in range(i + 1, g.shape[1]))


def test_tubes_are_tighter_than_the_acceleration_boxes():
    """A jet on a diagonal course and a radar-only helicopter: at 8 s, well under the previous per-axis boxes."""
    cfg = load_aircraft_model()
    for cat, radar, v in ((3, False, [50.0, 50.0, -3.0]), (0, True, [40.0, 0.0, 0.0])):
        track = TrackState([0.0, 0.0, 200.0], v, [20.0, 20.0, 10.0], [2.0, 2.0, 1.0], cat, radar_only=radar)
        tube = aircraft_tube(track, 0.0, N_STEPS, DT, cfg)
        ph = np.maximum(track.position_bound, cfg.radar_min_position_bound) if radar else track.position_bound
        vh = np.maximum(track.velocity_bound, cfg.radar_min_velocity_bound) if radar else track.velocity_bound
        box = kinematic_position_sets(track.position, ph, track.velocity, vh, cfg.envelopes.get(cat, cfg.default),
                                      step_times(N_STEPS, DT))[-1]
        assert _area(tube.sets[-1]) < 0.8 * _area(box)


def test_radar_tracks_are_wider_and_unknown_categories_use_default():
    cfg = load_aircraft_model()
    args = ([0.0, 0.0, 100.0], [50.0, 0.0, 0.0], [5.0, 5.0, 5.0], [1.0, 1.0, 1.0])
    coop = aircraft_tube(TrackState(*args, category=3), 0.0, 5, DT, cfg)
    radar = aircraft_tube(TrackState(*args, category=3, radar_only=True), 0.0, 5, DT, cfg)
    assert (radar.sets[-1].interval_hull().rad > coop.sets[-1].interval_hull().rad).all()
    assert cfg.envelope(99) == cfg.default
    with pytest.raises(ValueError, match=r"track\.position_bound"):
        TrackState(*args[:2], [-1.0, 0.0, 0.0], [1.0, 1.0, 1.0])
