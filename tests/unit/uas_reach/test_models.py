"""Kinematic tubes (aircraft, agent envelope ⊕ tracking error) against Monte Carlo of bang-bang motions."""

import numpy as np
import pytest

from uas_reach.models import (
    DEFAULT_TRACKING_ERROR,
    AgentSnapshot,
    AircraftTrack,
    KinematicEnvelope,
    agent_tube,
    aircraft_tube,
    load_aircraft_model,
)
from uas_reach.montecarlo import ClosedLoopScenario, simulate

N_STEPS, DT = 30, 0.1  # 3 s horizon, the node's default


def contained(tube, t, pts):
    """Every point at time t lies in every tube set whose interval covers t (exact 3-D H-representation)."""
    return all(tube.sets[k].contains_points(pts).all() for k in tube.indices_covering(t))


def test_envelopes_dominate_the_simulated_traffic_performance():
    from uas_sim.traffic.performance import G0, PERFORMANCE

    cfg = load_aircraft_model()
    for cat, perf in PERFORMANCE.items():
        env = cfg.envelope(int(cat))
        assert env.max_speed >= perf.max_speed and env.max_climb >= perf.max_climb
        assert env.max_descent >= perf.max_descent
        assert env.max_accel >= G0 * np.tan(np.radians(perf.bank_deg))


def simulate_point_masses(rng, n, p0, p_half, v0, v_half, env, t_end, dt=0.01):
    """Bang-bang accelerations within the envelope (per-axis box ⊆ ball not assumed: |a_h| <= max_accel)."""
    p = p0 + rng.choice([-1, 1], (n, 3)) * p_half
    v = v0 + rng.choice([-1, 1], (n, 3)) * v_half
    amax = np.array([env.max_accel, env.max_accel, env.max_vertical_accel])
    a = rng.choice([-1, 1], (n, 3)) * amax / np.array([np.sqrt(2), np.sqrt(2), 1])
    t = 0.0
    while t < t_end - 1e-12:
        if rng.uniform() < 0.1:
            a = rng.choice([-1, 1], (n, 3)) * amax / np.array([np.sqrt(2), np.sqrt(2), 1])
        p = p + v * dt + 0.5 * a * dt * dt
        v = v + a * dt
        h = np.linalg.norm(v[:, :2], axis=1, keepdims=True)
        v[:, :2] *= np.minimum(1, env.max_speed / h)
        v[:, 2] = np.clip(v[:, 2], -env.max_descent, env.max_climb)
        t += dt
        yield t, p


@pytest.mark.parametrize("radar", [False, True])
def test_aircraft_tube_contains_bang_bang_flights_after_track_age(radar):
    cfg = load_aircraft_model()
    env = cfg.envelope(1)
    track = AircraftTrack(
        7,
        [1000.0, -200.0, 300.0],
        [-60.0, 5.0, 2.0],
        [15.0, 15.0, 10.0],
        [3.0, 3.0, 2.0],
        category=1,
        radar_only=radar,
        stamp=10.0,
    )
    now = 10.5  # the track is 0.5 s old
    tube = aircraft_tube(track, now, N_STEPS, DT, cfg)
    assert tube.t_start == pytest.approx(now)
    rng = np.random.default_rng(2)
    p_half = np.maximum(track.position_bound, cfg.radar_min_position_bound) if radar else track.position_bound
    v_half = np.maximum(track.velocity_bound, cfg.radar_min_velocity_bound) if radar else track.velocity_bound
    for t, p in simulate_point_masses(rng, 2000, track.position, p_half, track.velocity, v_half, env, 3.5):
        if t >= 0.5 + 1e-9:
            assert contained(tube, track.stamp + t, p), f"escape at t={t}"
    assert (tube.sets[0].interval_hull().rad >= p_half).all()


def test_aircraft_radar_tracks_are_wider_and_unknown_categories_use_default():
    cfg = load_aircraft_model()
    args = (3, [0.0, 0.0, 100.0], [50.0, 0.0, 0.0], [5.0, 5.0, 5.0], [1.0, 1.0, 1.0])
    coop = aircraft_tube(AircraftTrack(*args, category=3), 0.0, 5, DT, cfg)
    radar = aircraft_tube(AircraftTrack(*args, category=3, radar_only=True), 0.0, 5, DT, cfg)
    assert (radar.sets[-1].interval_hull().rad > coop.sets[-1].interval_hull().rad).all()
    assert cfg.envelope(99) == cfg.default
    with pytest.raises(ValueError, match=r"track\.position_bound"):
        AircraftTrack(*args[:3], [-1.0, 0.0, 0.0], [1.0, 1.0, 1.0])


ERROR = DEFAULT_TRACKING_ERROR  # the bound the node uses by default, checked by the closed-loop Monte Carlo below


def agent_campaign(n, seed, x_meas=None):
    """One measured agent state, n possible truths/futures of the simulator's closed loop."""
    from uas_sim.tracking import FlatnessTracker, load_gains
    from uas_sim.vehicle_params import load_vehicle

    params = load_vehicle()
    tracker = FlatnessTracker(params, load_gains())
    scn = ClosedLoopScenario(
        params.max_speed,
        params.max_accel,
        params.max_climb_rate,
        params.max_descent_rate,
        wind_bound=np.full(3, 1.0),
        noise_bound=np.repeat([0.05, 0.05, 0.01, 0.02], 3),
        initial_error=np.array([0.3] * 3 + [0.3] * 3 + [0.05] * 3 + [0.2] * 3),
    )
    env = KinematicEnvelope(
        params.max_speed, params.max_accel, params.max_accel, params.max_climb_rate, params.max_descent_rate
    )
    if x_meas is None:
        x_meas = np.zeros(12)
        x_meas[:6] = [10.0, -5.0, 30.0, 3.0, -1.5, 0.5]
    snap = AgentSnapshot(1, x_meas[:3], x_meas[3:6], scn.noise_bound[:3], scn.noise_bound[3:6], 0.0)
    tube = agent_tube(snap, env, ERROR, 0.0, N_STEPS, DT)
    escapes, samples = 0, []
    for t, x, _ in simulate(scn, params, tracker, x_meas, n, N_STEPS * DT, 0.002, np.random.default_rng(seed)):
        for k in tube.indices_covering(t):
            escapes += int((~tube.sets[k].contains_points(x[:, :3])).sum())
        samples.append(x[:, :3].copy())
    return escapes, tube, np.array(samples)


def test_agent_tube_contains_closed_loop_simulation_1k():
    escapes, tube, pts = agent_campaign(1000, seed=3)
    assert escapes == 0
    # tightness (reported in docs/reachability.md): final xy-projection area vs the samples' bounding box
    last = pts[-1]
    ratio = tube.sets[-1].project([0, 1]).area_2d() / np.prod(np.ptp(last[:, :2], axis=0))
    assert 1.0 <= ratio < 10.0


@pytest.mark.slow
def test_agent_tube_contains_closed_loop_simulation_10k():
    escapes, _, _ = agent_campaign(10_000, seed=4)
    assert escapes == 0
