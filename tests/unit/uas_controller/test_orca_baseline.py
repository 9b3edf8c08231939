"""ORCA-3D baseline: separation kept head-on and against a fast aircraft (flown by the real quadrotor + tracker),
references inside the envelope, the per-class time-horizon scaling, and config validation."""

import numpy as np
import pytest

from uas_controller.orca_baseline import OrcaAvoidance, OrcaConfig, OrcaController
from uas_controller.potential import Movers
from uas_sim.vehicle import SimVehicle
from uas_sim.vehicle_params import load_vehicle

ENV = load_vehicle()
DT = 0.1  # control period [s]


def vehicle_at(pos, vel=(0.0, 0.0, 0.0)) -> SimVehicle:
    x0 = np.zeros(12)
    x0[0:3], x0[3:6] = pos, vel
    return SimVehicle.from_config(vehicle=ENV, x0=x0)


def fly(starts, goals, aircraft=None, periods=400, cfg=None):
    """Each agent: OrcaController -> Reference -> SimVehicle (flatness tracker + 12-state model at 200 Hz).

    aircraft: (pos0, vel) of one straight-flying piloted aircraft (not reciprocating), or None.
    Returns (min agent-agent distance, min agent-aircraft distance, final positions)."""
    cfg = cfg or OrcaConfig()
    vehicles = [vehicle_at(p) for p in starts]
    controllers = [OrcaController(cfg, ENV) for _ in starts]
    for c, s in zip(controllers, starts, strict=True):
        c.reset(np.asarray(s, float), np.zeros(3), 0.0)
    d_agents, d_aircraft = np.inf, np.inf
    for k in range(periods):
        states = [v.state() for v in vehicles]
        pos = np.array([s.pos for s in states])
        vel = np.array([s.vel for s in states])
        traffic = Movers.empty()
        if aircraft is not None:
            a_pos = np.asarray(aircraft[0], float) + k * DT * np.asarray(aircraft[1], float)
            traffic = Movers.of([a_pos], [aircraft[1]])
            d_aircraft = min(d_aircraft, float(np.min(np.linalg.norm(pos - a_pos, axis=1))))
        for i, (veh, ctl) in enumerate(zip(vehicles, controllers, strict=True)):
            others = [j for j in range(len(vehicles)) if j != i]
            agents = Movers.of(pos[others], vel[others]) if others else Movers.empty()
            veh.send_reference(ctl.step(DT, pos[i], vel[i], np.asarray(goals[i], float), agents, traffic))
            veh.step(DT)
            assert veh.healthy(), veh.fault()
        if len(vehicles) > 1:
            d_agents = min(d_agents, float(np.linalg.norm(pos[0] - pos[1])))
    return d_agents, d_aircraft, np.array([v.state().pos for v in vehicles])


def test_two_agents_head_on_keep_separation_and_both_arrive():
    cfg = OrcaConfig()
    starts = [(0.0, 0.0, 30.0), (40.0, 0.0, 30.0)]
    goals = [(40.0, 0.0, 30.0), (0.0, 0.0, 30.0)]
    d_min, _, final = fly(starts, goals, periods=350, cfg=cfg)
    # ORCA keeps the combined radius in velocity space; the tracker follows the shaped reference within a few cm
    assert d_min >= 0.95 * cfg.separation, d_min
    # no head-on deadlock: both got to their goals
    np.testing.assert_allclose(final, np.array(goals), atol=1.0)


def test_head_on_without_avoidance_would_collide():
    """The oracle for the test above: the same encounter flown with ORCA blind to the other agent collides."""
    cfg = OrcaConfig()
    vehicles = [vehicle_at((0.0, 0.0, 30.0)), vehicle_at((40.0, 0.0, 30.0))]
    goals = [np.array([40.0, 0.0, 30.0]), np.array([0.0, 0.0, 30.0])]
    ctls = [OrcaController(cfg, ENV) for _ in vehicles]
    for c, v in zip(ctls, vehicles, strict=True):
        c.reset(v.state().pos, np.zeros(3), 0.0)
    d_min = np.inf
    for _ in range(200):
        s = [v.state() for v in vehicles]
        d_min = min(d_min, float(np.linalg.norm(s[0].pos - s[1].pos)))
        for v, c, st, g in zip(vehicles, ctls, s, goals, strict=True):
            v.send_reference(c.step(DT, st.pos, st.vel, g, Movers.empty(), Movers.empty()))
            v.step(DT)
    assert d_min < 0.5 * cfg.separation


def test_agent_yields_to_a_fast_aircraft():
    """A 60 m/s aircraft crosses the agent's path so that, unavoided, they would meet at the origin at t = 40 s."""
    cfg = OrcaConfig()
    start, goal = (-200.0, 0.0, 30.0), (400.0, 0.0, 30.0)
    aircraft = ((0.0, -2400.0, 30.0), (0.0, 60.0, 0.0))
    _, d_yield, _ = fly([start], [goal], aircraft=aircraft, periods=600, cfg=cfg)
    assert d_yield >= 0.95 * cfg.aircraft_radius, d_yield
    # the same flight with the aircraft hidden from ORCA passes close (the conflict is real)
    ctl, veh = OrcaController(cfg, ENV), vehicle_at(start)
    ctl.reset(np.asarray(start), np.zeros(3), 0.0)
    d_blind = np.inf
    for k in range(600):
        s = veh.state()
        d_blind = min(d_blind, float(np.linalg.norm(s.pos - (np.array(aircraft[0]) + k * DT * np.array(aircraft[1])))))
        veh.send_reference(ctl.step(DT, s.pos, s.vel, np.asarray(goal), Movers.empty(), Movers.empty()))
        veh.step(DT)
    assert d_blind < 0.25 * cfg.aircraft_radius, d_blind


def test_references_stay_in_the_flight_envelope():
    rng = np.random.default_rng(4)
    ctl = OrcaController(OrcaConfig(), ENV)
    x, v = np.array([0.0, 0.0, 30.0]), np.zeros(3)
    ctl.reset(x, v, 0.0)
    for _ in range(300):
        agents = Movers.of(x + rng.normal(scale=8.0, size=(4, 3)), rng.normal(scale=4.0, size=(4, 3)))
        aircraft = Movers.of(x + rng.normal(scale=500.0, size=(2, 3)), rng.normal(scale=60.0, size=(2, 3)))
        scale = float(rng.choice([0.5, 1.0]))
        ref = ctl.step(DT, x, v, x + rng.normal(scale=50.0, size=3), agents, aircraft, speed_scale=scale,
                       urgent=bool(rng.integers(2)))
        assert np.linalg.norm(ref.vel) <= ENV.max_speed * scale + 1e-9
        assert -ENV.max_descent_rate * scale - 1e-9 <= ref.vel[2] <= ENV.max_climb_rate * scale + 1e-9
        assert np.linalg.norm(ref.acc) <= ENV.max_accel + 1e-9
        x, v = ref.pos, ref.vel


def test_free_space_velocity_is_the_preferred_velocity():
    av = OrcaAvoidance(OrcaConfig(keep_right=0.0), ENV)
    x, target = np.array([1.0, 2.0, 30.0]), np.array([3.0, 1.0, 31.0])
    v = av.velocity(x, np.zeros(3), target, Movers.empty(), Movers.empty())
    np.testing.assert_allclose(v, 0.5 * (target - x))
    far = av.velocity(x, np.zeros(3), x + np.array([500.0, 0.0, 0.0]), Movers.empty(), Movers.empty())
    np.testing.assert_allclose(far, [ENV.max_speed, 0.0, 0.0])
    # a neighbour beyond neighbour_range changes nothing
    beyond = Movers.of([x + np.array([250.0, 0.0, 0.0])], [[-5.0, 0.0, 0.0]])
    np.testing.assert_allclose(av.velocity(x, np.zeros(3), target, beyond, Movers.empty()), v)


def test_keep_right_breaks_head_on_symmetry_to_the_right():
    av = OrcaAvoidance(OrcaConfig(), ENV)
    v = av.preferred_velocity(np.zeros(3), np.array([100.0, 0.0, 0.0]))
    assert v[1] < 0.0  # travelling east, right is south


def test_aircraft_time_horizon_scaling_equals_the_unscaled_velocity_obstacle():
    """Docstring claim: scaling position and combined radius by k = τ/τ_a gives the velocity obstacle of τ_a.
    Oracle: the same encounter with τ = τ_a (k = 1, no scaling)."""
    rng = np.random.default_rng(2)
    scaled = OrcaAvoidance(OrcaConfig(time_horizon=10.0, aircraft_time_horizon=40.0, keep_right=0.0), ENV)
    direct = OrcaAvoidance(OrcaConfig(time_horizon=40.0, aircraft_time_horizon=40.0, keep_right=0.0), ENV)
    changed = 0
    for _ in range(200):
        x = np.array([0.0, 0.0, 30.0])
        v = rng.normal(scale=2.0, size=3)
        a_pos = x + rng.uniform(300.0, 2500.0) * (d := rng.normal(size=3)) / np.linalg.norm(d)
        a_vel = -60.0 * (a_pos - x) / np.linalg.norm(a_pos - x) + rng.normal(scale=20.0, size=3)
        aircraft = Movers.of([a_pos], [a_vel])
        target = x + rng.normal(scale=100.0, size=3)
        vs = scaled.velocity(x, v, target, Movers.empty(), aircraft)
        vd = direct.velocity(x, v, target, Movers.empty(), aircraft)
        np.testing.assert_allclose(vs, vd, atol=2e-3)  # RVO2 computes in float32
        changed += not np.allclose(vd, direct.velocity(x, v, target, Movers.empty(), Movers.empty()), atol=1e-2)
    assert changed > 20  # the encounters did constrain the velocity (the comparison is not vacuous)


@pytest.mark.parametrize(
    ("field", "value"),
    [("separation", 0.0), ("time_horizon", -1.0), ("keep_right", -0.1), ("attract_gain", float("nan")),
     ("max_neighbours", 2.5), ("aircraft_radius", 1.0)],
)
def test_bad_config_values_name_the_field(field, value):
    with pytest.raises(ValueError, match=rf"orca\.{field}"):
        OrcaConfig(**{field: value})


def test_unknown_config_key_is_named():
    with pytest.raises(ValueError, match=r"orca\.radius: unknown key"):
        OrcaConfig.from_dict({"radius": 3.0})
    assert OrcaConfig.from_dict({"separation": 8.0}).separation == 8.0
