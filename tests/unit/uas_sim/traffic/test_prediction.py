"""The shared aircraft prediction (prediction.py): sound against the traffic simulator's own aircraft — the flight
library and random flights anywhere in the envelope — seen through tracks with errors inside their declared bounds;
never raising on inconsistent tracks; the forecast follows the intent."""

import math
import zlib

import numpy as np
import pytest
import shapely
from unit.uas_sim.traffic.flight_library import RUNWAYS, SPECS

from uas_sim.traffic.flights import FLIGHT_KINDS
from uas_sim.traffic.performance import G0, PERFORMANCE
from uas_sim.traffic.prediction import (
    BANK_MARGIN_DEG,
    MAX_LONGITUDINAL_ACCEL,
    MAX_VERTICAL_ACCEL,
    TrackState,
    clip_halfplane,
    directions,
    envelope_for,
    intended,
    polygon_from_supports,
    reachable,
)
from uas_sim.traffic.track import EmitterCategory as C
from uas_sim.traffic.trajectory import FlightBuilder

HORIZON, DT = 8.0, 0.2
INTERVALS = np.stack([np.arange(0, HORIZON, DT), np.arange(DT, HORIZON + 1e-9, DT)], axis=1)


DIRS = directions(16)


def inside(st, p, tol=1e-6):
    """Points p (..., 3) in the set: the polygon is {x : d_i · x ≤ h_i} over the 16 directions it was built from
    (h_i its vertices' support), z within."""
    p = np.atleast_2d(p)
    h = (st.polygon @ DIRS.T).max(axis=0)
    ok = ((p[:, :2] @ DIRS.T) <= h + tol).all(axis=1) & (p[:, 2] >= st.z_lo - tol) & (p[:, 2] <= st.z_hi + tol)
    return ok


def escapes(sets, truth_at, stamp, n=9):
    """Truth samples (n per interval, ends included) outside their interval's set."""
    bad = 0
    for st in sets:
        pts = [s for t in np.linspace(st.t0, st.t1, n) if (s := truth_at(t)) is not None]
        if pts:
            bad += int((~inside(st, np.array(pts))).sum())
    return bad


def observed(rng, truth, stamp, category, pos_bound, vel_bound):
    """A track of `truth` with errors uniform inside its declared bounds (at the bounds on a quarter of axes)."""
    ep = rng.uniform(-1, 1, 3)
    ev = rng.uniform(-1, 1, 3)
    ep[rng.random(3) < 0.25] = np.sign(ep[rng.random(3) < 0.25].sum() or 1.0)
    return TrackState(truth.pos + ep * pos_bound, truth.vel + ev * vel_bound, pos_bound, vel_bound,
                      int(category), bool(truth.on_ground), stamp)


BOUNDS = [  # (position, velocity) bounds: truth, ADS-B-like, radar-like
    (np.zeros(3), np.zeros(3)),
    (np.array([50.0, 50.0, 30.0]), np.array([9.0, 9.0, 2.0])),
    (np.array([120.0, 120.0, 40.0]), np.array([30.0, 30.0, 8.0])),
]


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: f"{s.kind}-{s.category.name}")
def test_flight_library_stays_inside_the_sound_sets(spec):
    traj = FLIGHT_KINDS[spec.kind](spec, RUNWAYS)
    rng = np.random.default_rng(zlib.crc32(f"{spec.kind}-{spec.category.name}".encode()))   # stable across processes
    bad = checked = 0
    for stamp in rng.uniform(traj.start, traj.end - 1.0, 25):
        truth = traj.state(stamp)
        pb, vb = BOUNDS[int(rng.integers(len(BOUNDS)))]
        tr = observed(rng, truth, stamp, spec.category, pb, vb)
        sets = reachable(tr, stamp + INTERVALS, ground_z=50.0)
        bad += escapes(sets, lambda t: None if (s := traj.state(t)) is None else s.pos, stamp)
        checked += 1
    assert checked == 25 and bad == 0


def _random_flight(rng, category, t0=0.0, duration=12.0):
    """The simulator's own integrator (FlightBuilder) flown with random phases anywhere in the envelope: bank up
    to the limit, along-track acceleration and vertical rate changes at their limits, speeds within the band."""
    perf, env = PERFORMANCE[category], envelope_for(category)
    lo = max(env.min_airborne_speed, 1.0) * 1.05
    v = float(rng.uniform(lo, perf.max_speed))
    vz = float(rng.uniform(-perf.max_descent, perf.max_climb))
    b = FlightBuilder(t0, (0.0, 0.0, 500.0), float(rng.uniform(0, 360)), speed=v, climb_rate=vz, on_ground=False,
                      vertical_accel=MAX_VERTICAL_ACCEL)
    bank = math.radians(perf.bank_deg + BANK_MARGIN_DEG)
    while b.t < t0 + duration:
        d = float(rng.uniform(0.3, 3.0))
        acc = float(rng.choice([-1.0, 0.0, 1.0])) * MAX_LONGITUDINAL_ACCEL
        acc = float(np.clip(acc, (lo - b.v) / d, (perf.max_speed - b.v) / d))
        v_fast = max(b.v, b.v + acc * d)
        rate = float(rng.choice([-1.0, 1.0])) * G0 * math.tan(bank) / v_fast   # lateral ≤ g tan(bank) at any speed
        vz_end = float(np.clip(b.vz + rng.choice([-1.0, 1.0]) * MAX_VERTICAL_ACCEL * d, -perf.max_descent,
                               perf.max_climb))
        b.phase(d, accel=acc, turn_rate=rate, vz_end=vz_end)
    return b.build()


@pytest.mark.parametrize("category", [C.LIGHT, C.SMALL, C.LARGE, C.HEAVY, C.ROTORCRAFT], ids=lambda c: c.name)
def test_random_flights_anywhere_in_the_envelope_stay_inside(category):
    rng = np.random.default_rng(int(category))
    bad = 0
    for _ in range(15):
        traj = _random_flight(rng, category)
        stamp = float(rng.uniform(0.0, 3.0))
        pb, vb = BOUNDS[int(rng.integers(len(BOUNDS)))]
        tr = observed(rng, traj.state(stamp), stamp, category, pb, vb)
        sets = reachable(tr, stamp + INTERVALS[: int(8.0 / DT)])
        bad += escapes(sets, lambda t, traj=traj: None if (s := traj.state(t)) is None else s.pos, stamp)
    assert bad == 0


def test_turn_limit_makes_the_sets_much_smaller_than_the_acceleration_box():
    """A jet at 70 m/s: after 8 s the set is smaller than the box of ±½ a t² in every axis (the gain over 8 s is
    modest, 0.71 here; it grows with the horizon, bench/bench_aircraft_prediction.py)."""
    tr = TrackState([0, 0, 300], [70, 0, -3.7], [10, 10, 10], [1, 1, 0.5], int(C.LARGE), False, 0.0)
    st = reachable(tr, [[7.8, 8.0]])[0]
    a = 7.0   # the previous per-axis box envelope of category 3 (aircraft_envelopes.yaml)
    box = (2 * (10 + 1 * 8 + 0.5 * a * 64)) * (2 * (10 + 1 * 8 + 0.5 * a * 64) + 70 * 0.2)
    assert st.area < 0.75 * box


def test_take_off_roll_stays_on_its_runway_until_rotation():
    rwy = RUNWAYS["27"]
    tr = TrackState([900, 200, 50], [-60, 0, 0], [10, 10, 5], [2, 2, 0.5], int(C.LARGE), True, 0.0)
    sets = reachable(tr, [[0, 5], [5, 10]], runway=rwy, runway_half_width=30.0)
    lateral = np.abs(sets[0].polygon[:, 1] - 200.0)
    assert lateral.max() <= 30.0 + math.hypot(10, 10) + 1e-6
    assert sets[0].z_hi <= 55.0 + 1e-9        # still on the ground (Vr 74.6 m/s + 2 s rotation not within 5 s)
    assert np.abs(sets[1].polygon[:, 1] - 200.0).max() > 60.0   # it may have slowed to exit speed: no strip


@pytest.mark.parametrize("velocity, vz_bound", [((240.0, 0.0, -72.0), 1.0), ((math.nan, 0.0, 0.0), 1.0),
                                                 ((10.0, 0.0, 0.0), math.nan)])
def test_inconsistent_tracks_give_conservative_sets_never_errors(velocity, vz_bound):
    """A parked aircraft with a stale 240 m/s velocity and −72 m/s vertical rate on the ground: the velocity is not
    believed; every motion of the category in the envelope is inside (here: standing still, or taxiing)."""
    tr = TrackState([0, 0, 10], velocity, [5, 5, 5], [1, 1, vz_bound], int(C.LARGE), True, 0.0)
    sets = reachable(tr, [[0, 2], [2, 4], [4, 8]])
    for st in sets:
        assert inside(st, np.array([0.0, 0.0, 10.0])).all()
    taxi = np.array([-0.5 * 2.94 * 16.0 * 0.99, 0.0, 10.0])   # accelerating west from rest, 4 s
    assert inside(sets[1], taxi).all()


def test_forecast_follows_the_departure_intent_and_is_inside_the_sound_set():
    tr = TrackState([990, 200, 50], [0, 0, 0], [10, 10, 5], [1, 1, 0.5], int(C.SMALL), True, 0.0)
    times = np.array([[60.0, 70.0], [110.0, 120.0]])
    sets, name = intended(tr, times, tuple(RUNWAYS.values()))
    sound = reachable(tr, times, ds=1.0)
    assert name == "departure 27"
    for st, so in zip(sets, sound, strict=True):
        assert st.area < 0.2 * so.area
        cx = st.polygon[:, 0].mean()
        assert cx < 990.0 - 2000.0             # well along the climb-out to the west
        assert abs(st.polygon[:, 1].mean() - 200.0) < 50.0


def test_forecast_of_an_approach_keeps_it_above_the_glide_path_bound():
    rwy = RUNWAYS["09"]
    # 3 km before the threshold, on the 3° slope, 65 m/s
    z = 50.0 + (3000 + 300) * math.tan(math.radians(3.0))
    tr = TrackState([-5000, 200, z], [65, 0, -3.4], [10, 10, 8], [1, 1, 0.5], int(C.LARGE), False, 0.0)
    sets, name = intended(tr, np.array([[20.0, 25.0]]), tuple(RUNWAYS.values()))
    assert name == "approach 09"
    assert sets[0].z_lo > 50.0 + 1000 * math.tan(math.radians(3.0)) - 80.0
    assert rwy.name == "09"


def test_polygon_from_supports_equals_clipping_by_every_half_plane():
    """The fast path (consistent supports, consecutive intersections) against the slow reference (clip a large
    square by each half-plane), on random supports including redundant and nearly redundant constraints."""
    rng = np.random.default_rng(5)
    dirs = directions(16)
    for _ in range(200):
        h = rng.uniform(1.0, 100.0, 16) + dirs @ rng.uniform(-1e4, 1e4, 2)
        ref = np.array([[-1e6, -1e6], [1e6, -1e6], [1e6, 1e6], [-1e6, 1e6]])
        for d, hi in zip(dirs, h, strict=True):
            ref = clip_halfplane(ref, d, float(hi))
        fast = shapely.convex_hull(shapely.MultiPoint(polygon_from_supports(dirs, h)))
        slow = shapely.Polygon(ref)
        assert slow.difference(fast).area <= 1e-9 * slow.area
        assert fast.area <= slow.buffer(1e-6 * 2e4).area   # no larger than the outward rounding
