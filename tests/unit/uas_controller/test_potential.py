"""J_a of the seed paper: f/g shape against a literal P D Pᵀ construction, analytic gradient vs finite
differences, b_i, the ‖v_r‖ → 0 blend, obstacle repulsion and aircraft dominance."""

import numpy as np
import pytest

from uas_controller.config import ControllerConfig, PotentialConfig
from uas_controller.obstacles import Prism
from uas_controller.potential import Movers, Potential, gradient_bound_ratio, well_matrix

RNG = np.random.default_rng(4)


def paper_pdp(v_r: np.ndarray) -> np.ndarray:
    """Literal seed construction: P = [v_r/‖v_r‖, o1, o2] orthonormal (o1, o2 from a QR completion),
    D = diag(‖v_r‖, 1, 1)."""
    u = v_r / np.linalg.norm(v_r)
    q, _ = np.linalg.qr(np.column_stack([u, RNG.normal(size=(3, 2))]))
    P = q * np.sign(q[:, 0] @ u)  # first column exactly u (QR may flip its sign)
    P[:, 0] = u
    return P @ np.diag([np.linalg.norm(v_r), 1.0, 1.0]) @ P.T


def literal_config(**kw) -> PotentialConfig:
    """Unit weights and 1 m/s speed units: J_a exactly as printed in the paper (for ‖v_r‖ >= blend_speed);
    with separation 1 m, k_a = agent_push = 1."""
    base = dict(agent_push=1.0, aircraft_weight=1.0, attract_weight=1.0, agent_speed_unit=1.0,
                aircraft_speed_unit=1.0, min_axis=1e-3, blend_speed=1e-3, comm_radius=1e6)
    base.update(kw)
    return PotentialConfig(**base)


@pytest.mark.parametrize("trial", range(20))
def test_well_matrix_is_the_papers_p_d_pt(trial):
    v = RNG.normal(size=3) * RNG.uniform(0.2, 30.0)
    M = well_matrix(v, speed_unit=1.0, min_axis=1e-3, blend_speed=1e-3)
    np.testing.assert_allclose(M, paper_pdp(v), atol=1e-10)


def test_literal_j_a_matches_the_paper_formula():
    pot = Potential(literal_config(), separation=1.0)
    x, va = RNG.normal(size=3) * 10, RNG.normal(size=3) * 3
    agents = Movers.of(RNG.normal(size=(4, 3)) * 10, RNG.normal(size=(4, 3)) * 3)
    aircraft = Movers.of(RNG.normal(size=(1, 3)) * 50, [[40.0, 5.0, 0.0]])
    carrot = RNG.normal(size=3) * 10
    expected = 0.0
    for p, v in zip(agents.pos, agents.vel, strict=True):
        d = x - p
        expected += 1.0 / (d @ paper_pdp(va - v) @ d)
    d = x - aircraft.pos[0]
    expected += 1.0 / (d @ paper_pdp(va - aircraft.vel[0]) @ d)
    expected += float((x - carrot) @ (x - carrot))
    assert pot.evaluate(x, va, carrot, agents, aircraft).value == pytest.approx(expected, rel=1e-10)


def test_f_is_even_in_relative_velocity_and_positive_definite_at_zero_speed():
    for speed in (0.0, 1e-6, 0.2, 0.49, 0.5, 3.0, 100.0):
        v = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5]) * speed
        M = well_matrix(v, 20.0, 0.1, 0.5)
        np.testing.assert_allclose(M, well_matrix(-v, 20.0, 0.1, 0.5))
        eig = np.linalg.eigvalsh(M)
        assert eig.min() >= 0.1 - 1e-12 and eig.max() <= 5.0 + 1e-12
    np.testing.assert_allclose(well_matrix(np.zeros(3), 20.0, 0.1, 0.5), np.eye(3))


def test_well_matrix_is_continuous_through_zero_relative_speed():
    direction = np.array([0.3, 0.4, -0.2]) / np.linalg.norm([0.3, 0.4, -0.2])
    speeds = np.linspace(0.0, 1.0, 2001)
    mats = np.array([well_matrix(s * direction, 20.0, 0.1, 0.5) for s in speeds])
    assert np.abs(np.diff(mats, axis=0)).max() < 5e-3


def fd_gradient(pot, x, *args, h=1e-5):
    g = np.zeros(3)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        g[k] = (pot.evaluate(x + e, *args).value - pot.evaluate(x - e, *args).value) / (2 * h)
    return g


TOWER = Prism(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 6.0], [3.0, 9.0], [0.0, 6.0]]), 0.0, 40.0, name="tower")


@pytest.mark.parametrize("trial", range(40))
def test_gradient_matches_finite_differences(trial):
    cfg = PotentialConfig()
    pot = Potential(cfg, 5.0, [TOWER])
    agents = Movers.of(RNG.uniform(-30, 30, size=(5, 3)), RNG.normal(size=(5, 3)) * 4)
    aircraft = Movers.of(RNG.uniform(-300, 300, size=(2, 3)), RNG.normal(size=(2, 3)) * 40)
    va = RNG.normal(size=3) * 4
    carrot = RNG.uniform(-20, 20, size=3)
    while True:  # a point outside O ⊕ margin, away from the b_i switching sphere and the wells' centres
        x = RNG.uniform(-40, 40, size=3)
        d_agents = np.linalg.norm(agents.pos - x, axis=1)
        if not pot.in_obstacle(x) and d_agents.min() > 1.0 and np.all(np.abs(d_agents - cfg.comm_radius) > 1):
            break
    args = (va, carrot, agents, aircraft)
    ev = pot.evaluate(x, *args)
    np.testing.assert_allclose(ev.gradient, fd_gradient(pot, x, *args), rtol=1e-5, atol=1e-6 * (1 + abs(ev.value)))
    np.testing.assert_allclose(ev.gradient, ev.grad_attract + ev.grad_repulsive)


def test_b_i_switches_neighbours_off_beyond_the_communication_radius():
    cfg = PotentialConfig(comm_radius=50.0)
    pot = Potential(cfg, 5.0)
    near = Movers.of([[40.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]])
    far = Movers.of([[60.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]])
    x = np.zeros(3)
    k_a = cfg.agent_push * 5.0**3
    assert pot.evaluate(x, np.zeros(3), None, near, Movers.empty()).value == pytest.approx(k_a / 40.0**2)
    assert pot.evaluate(x, np.zeros(3), None, far, Movers.empty()).value == 0.0


def test_repulsion_points_away_from_neighbour_and_aircraft():
    pot = Potential(PotentialConfig(), 5.0)
    x = np.array([1.0, 2.0, 30.0])
    for other in ([10.0, 2.0, 30.0], [-5.0, -3.0, 28.0]):
        movers = Movers.of([other], [[3.0, -1.0, 0.0]])
        for kind in ("agents", "aircraft"):
            kw = {"agents": movers, "aircraft": Movers.empty()}
            if kind == "aircraft":
                kw = {"agents": Movers.empty(), "aircraft": movers}
            grad = pot.evaluate(x, np.zeros(3), None, **kw).gradient
            assert -grad @ (x - np.asarray(other)) > 0.0  # descent direction increases the distance


def test_obstacle_potential_is_infinite_inside_and_zero_beyond_influence():
    cfg = PotentialConfig()
    pot = Potential(cfg, 5.0, [TOWER])
    assert np.isinf(pot.evaluate(np.array([5.0, 3.0, 10.0]), np.zeros(3), None, Movers.empty(),
                                 Movers.empty()).value)
    ev = pot.evaluate(np.array([5.0, -0.5, 10.0]), np.zeros(3), None, Movers.empty(), Movers.empty())
    assert np.isinf(ev.value) and ev.gradient[1] > 0  # inside the margin: −∇ points to −y, out of O
    far = np.array([5.0, -cfg.obstacle_margin - cfg.obstacle_influence - 0.1, 10.0])
    assert pot.evaluate(far, np.zeros(3), None, Movers.empty(), Movers.empty()).value == 0.0
    above = np.array([5.0, 3.0, 40.0 + cfg.obstacle_margin + 2.0])
    ev = pot.evaluate(above, np.zeros(3), None, Movers.empty(), Movers.empty())
    assert ev.gradient[2] < 0 and np.allclose(ev.gradient[:2], 0.0)  # above the roof: pushed straight up


def test_obstacle_repulsion_grows_monotonically_towards_the_surface():
    pot = Potential(PotentialConfig(), 5.0, [TOWER])
    values = [pot.evaluate(np.array([5.0, -y, 10.0]), np.zeros(3), None, Movers.empty(), Movers.empty()).value
              for y in np.linspace(15.9, 1.05, 50)]
    assert np.all(np.diff(values) > 0)


def test_gradient_bound_ratio_bounds_sampled_wells():
    lo, hi = gradient_bound_ratio(0.1, 1.0)
    pot = Potential(PotentialConfig(aircraft_weight=1.0, aircraft_speed_unit=150.0, min_axis=0.1), 5.0)
    r = 300.0
    for _ in range(200):
        d = RNG.normal(size=3)
        d *= r / np.linalg.norm(d)
        v = RNG.normal(size=3)
        v *= RNG.uniform(0, 150.0) / np.linalg.norm(v)
        g = pot.evaluate(d, v, None, Movers.empty(), Movers.of([[0, 0, 0]], [[0, 0, 0]])).gradient
        ratio = np.linalg.norm(g) * r**3 / 2.0
        assert lo * (1 - 1e-3) <= ratio <= hi * (1 + 1e-3)


def test_aircraft_term_is_steepest_within_dominance_radius():
    """Oracle for the validated defaults: sampled points near an aircraft with the carrot at 2·range and
    neighbours at the same distance as the aircraft: the aircraft gradient is always the largest."""
    cfg = ControllerConfig()
    p = cfg.potential
    pot = Potential(p, cfg.separation)
    for _ in range(300):
        r = RNG.uniform(10.0, p.dominance_radius)
        d = RNG.normal(size=3)
        d *= r / np.linalg.norm(d)
        v = RNG.normal(size=3)
        v *= RNG.uniform(0, p.aircraft_speed_unit) / np.linalg.norm(v)
        va = RNG.normal(size=3) * 3
        x = np.array([0.0, 0.0, 50.0]) + d
        aircraft = Movers.of([[0.0, 0.0, 50.0]], [v])
        carrot = x + np.array([2 * cfg.carrot.range, 0, 0])
        neighbour = Movers.of([x - d], [va - RNG.normal(size=3) * 5])  # as close as the aircraft
        ev = pot.evaluate(x, va, carrot, neighbour, aircraft)
        g = np.linalg.norm(ev.grad_aircraft)
        assert g >= p.dominance_margin * np.linalg.norm(ev.grad_attract)
        assert g >= p.dominance_margin * np.linalg.norm(ev.grad_agents)


def test_validation_rejects_a_weak_aircraft_term_naming_the_field():
    with pytest.raises(ValueError, match=r"potential\.aircraft_weight"):
        ControllerConfig(potential=PotentialConfig(aircraft_weight=1e6))
    with pytest.raises(ValueError, match=r"potential\.aircraft_weight.*agent terms"):
        ControllerConfig(separation=150.0)  # k_a grows with separation³ beyond what k_m dominates
    with pytest.raises(ValueError, match=r"potential\.agent_push"):
        ControllerConfig(potential=PotentialConfig(agent_push=10.0))


@pytest.mark.parametrize("separation", [3.0, 5.0, 12.0])
def test_agent_gradient_at_the_separation_distance_does_not_depend_on_the_separation(separation):
    cfg = ControllerConfig(separation=separation)
    pot = Potential(cfg.potential, cfg.separation)
    movers = Movers.of([[separation, 0.0, 0.0]], [[0.0, 0.0, 0.0]])
    g = pot.evaluate(np.zeros(3), np.zeros(3), None, movers, Movers.empty()).grad_agents
    assert np.linalg.norm(g) == pytest.approx(2.0 * cfg.potential.agent_push)
    assert cfg.agent_weight == pytest.approx(cfg.potential.agent_push * separation**3)
