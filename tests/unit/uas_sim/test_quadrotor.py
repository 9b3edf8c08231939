"""quadrotor.py: the 12-state model, RK4, batched path, sympy evaluation, Euler singularity and angle wrapping."""

import dataclasses
import math

import numpy as np
import pytest
import sympy
from scipy.integrate import solve_ivp

from uas_sim import frames
from uas_sim.math_namespace import EulerSingularityError, sympy_namespace
from uas_sim.quadrotor import EULER, OMEGA, dynamics, rk4_step, rk4_step_batch
from uas_sim.vehicle_params import load_vehicle

PARAMS = load_vehicle()
RNG = np.random.default_rng(7)


def random_state(rng=RNG, max_roll=1.2):
    x = rng.normal(size=12)
    x[6] = rng.uniform(-max_roll, max_roll)
    x[7:9] = rng.uniform(-math.pi, math.pi, size=2)
    return x


def random_input(rng=RNG):
    return np.array([rng.uniform(0, PARAMS.thrust_max), *rng.normal(scale=0.1, size=3)])


def skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def test_euler_rates_consistent_with_rotation():
    """Oracle for the Euler-rate matrix: R^T dR/dt = [Omega]x (finite difference along the model's angle rates)."""
    for _ in range(30):
        x = random_state()
        rates = dynamics(x, random_input(), PARAMS)[EULER]
        h = 1e-6
        Rp = frames.rotation_zxy(*(x[EULER] + h * rates))
        Rm = frames.rotation_zxy(*(x[EULER] - h * rates))
        R = frames.rotation_zxy(*x[EULER])
        np.testing.assert_allclose(R.T @ (Rp - Rm) / (2 * h), skew(x[OMEGA]), atol=1e-6)


def test_rigid_body_rotation_matches_euler_equation():
    J = PARAMS.J
    for _ in range(10):
        x, u = random_state(), random_input()
        w = x[OMEGA]
        np.testing.assert_allclose(
            dynamics(x, u, PARAMS)[OMEGA], np.linalg.solve(J, u[1:] - np.cross(w, J @ w)), rtol=1e-12
        )


def test_hover_is_an_equilibrium_of_rk4_for_10s():
    x0 = np.array([1.0, -2.0, 5.0, 0, 0, 0, 0, 0, 0.7, 0, 0, 0])
    x = x0.copy()
    for _ in range(2000):
        x = rk4_step(x, [PARAMS.hover_thrust, 0, 0, 0], PARAMS, 0.005)
    np.testing.assert_allclose(x, x0, atol=1e-12)


def test_torque_free_motion_conserves_energy_and_world_angular_momentum():
    """No thrust, no moments: 1/2 W^T J W and R J W are invariants; free fall is exact for RK4 (cubic in t)."""
    J = PARAMS.J
    x = np.array([0.0, 0.0, 100.0, 1.0, -1.0, 2.0, 0.1, -0.1, 0.3, 0.3, -0.2, 5.0])
    dt, n = 0.005, 2000

    def invariants(s):
        return 0.5 * s[OMEGA] @ J @ s[OMEGA], frames.rotation_zxy(*s[EULER]) @ J @ s[OMEGA]

    e0, h0 = invariants(x)
    for _ in range(n):
        x = rk4_step(x, [0, 0, 0, 0], PARAMS, dt)
    e1, h1 = invariants(x)
    t = n * dt
    assert e1 == pytest.approx(e0, rel=1e-7)
    np.testing.assert_allclose(h1, h0, rtol=0, atol=1e-7 * np.linalg.norm(h0))
    np.testing.assert_allclose(x[:3], [t, -t, 100.0 + 2.0 * t - 0.5 * PARAMS.gravity * t * t], atol=1e-8)


def test_rk4_is_fourth_order_against_solve_ivp():
    x0, u = random_state(max_roll=0.5), random_input()
    x0[OMEGA] *= 0.5
    T = 0.2
    ref = solve_ivp(lambda t, s: dynamics(s, u, PARAMS), (0, T), x0, method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]

    def error(n):
        x = x0.copy()
        for _ in range(n):
            x = rk4_step(x, u, PARAMS, T / n)
        diff = x - ref
        diff[EULER] = frames.wrap_angles(diff[EULER])
        return np.linalg.norm(diff)

    e1, e2 = error(10), error(20)
    assert e2 < 1e-6
    assert 10.0 < e1 / e2 < 24.0  # ~16 for a fourth-order method


def test_batched_step_matches_scalar_step():
    X = np.array([random_state() for _ in range(16)])
    U = np.array([random_input() for _ in range(16)])
    W = RNG.normal(size=(16, 3))
    batch = rk4_step_batch(X, U, PARAMS, 0.005, W)
    for i in range(16):
        np.testing.assert_allclose(batch[i], rk4_step(X[i], U[i], PARAMS, 0.005, W[i]), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(dynamics(X, U, PARAMS, W)[3], dynamics(X[3], U[3], PARAMS, W[3]), rtol=1e-13)


def test_sympy_evaluation_equals_numpy():
    xs, us, ws = sympy.symbols("x0:12"), sympy.symbols("u0:4"), sympy.symbols("w0:3")
    expr = dynamics(list(xs), list(us), PARAMS, list(ws), ns=sympy_namespace())
    assert expr.shape == (12, 1)
    f = sympy.lambdify([xs, us, ws], expr, "numpy", cse=True)
    jac = expr.jacobian(sympy.Matrix(xs))  # what uas_reach does with it
    assert jac.shape == (12, 12)
    for _ in range(10):
        x, u, w = random_state(), random_input(), RNG.normal(size=3)
        np.testing.assert_allclose(np.ravel(f(x, u, w)), dynamics(x, u, PARAMS, w), rtol=1e-12, atol=1e-12)


def test_wind_adds_acceleration():
    x = random_state()
    u = random_input()
    w = np.array([0.5, -0.25, 1.0])
    np.testing.assert_allclose(dynamics(x, u, PARAMS, w)[3:6] - dynamics(x, u, PARAMS)[3:6], w, atol=1e-14)
    np.testing.assert_array_equal(dynamics(x, u, PARAMS, 0), dynamics(x, u, PARAMS, [0.0, 0.0, 0.0]))


def test_euler_singularity_is_a_clear_error_not_nan():
    x = np.zeros(12)
    x[6] = math.pi / 2
    with pytest.raises(EulerSingularityError, match="phi"):
        rk4_step(x, [PARAMS.hover_thrust, 0, 0, 0], PARAMS, 0.005)
    with pytest.raises(EulerSingularityError, match=r"vehicle\(s\) \[1\]"):
        rk4_step_batch(np.vstack([np.zeros(12), x]), np.zeros((2, 4)), PARAMS, 0.005)
    x[6] = math.nan
    with pytest.raises(ValueError):
        rk4_step(x, [0, 0, 0, 0], PARAMS, 0.005)


def test_yaw_is_wrapped_and_continuous():
    x = np.zeros(12)
    x[11] = 3.0  # yaw rate [rad/s]
    u = [PARAMS.hover_thrust, 0, 0, 0]
    prev = 0.0
    for _ in range(1000):
        x = rk4_step(x, u, PARAMS, 0.005)
        assert -math.pi < x[8] <= math.pi
        assert abs(frames.wrap_angle(x[8] - prev)) < 0.02
        prev = x[8]
    assert x[8] == pytest.approx(frames.wrap_angle(15.0), abs=1e-9)


def test_non_diagonal_inertia_is_used():
    p = dataclasses.replace(PARAMS, inertia=[[4e-3, 1e-4, 0], [1e-4, 4e-3, 2e-4], [0, 2e-4, 7e-3]])
    x, u = random_state(), random_input()
    w = x[OMEGA]
    np.testing.assert_allclose(dynamics(x, u, p)[OMEGA], np.linalg.solve(p.J, u[1:] - np.cross(w, p.J @ w)))
