"""Spec of the Lyapunov sublevel-set proof (uas_reach/lyapunov_certificate.py; docs/reachability.md, "Proof attempt").

What is proven today is small: the proof closes only for an envelope about 1e-4 of the vehicle's (reference
acceleration 3e-4 m/s^2); for the real envelope it refuses. These tests pin both facts, test the proof's claim by
simulation from the set's boundary, and check that the rigorous pieces (PD test, limits-inactive test) can fail.
"""

from __future__ import annotations

import numpy as np
import pytest

from uas_reach import lyapunov_certificate as lc
from uas_reach.interval import Interval
from uas_sim.tracking import load_gains
from uas_sim.vehicle_params import load_vehicle

#: the certificate envelope of certificate.py (reference accel = the vehicle's max_accel per axis, wind, noise)
FULL = lc.InputEnvelope((3.0, 3.0, 3.0), (0.7, 0.7, 0.3), (0.05,) * 6 + (0.01,) * 3 + (0.02,) * 3)
CLOSING_SCALE = 1e-4  # a round scale of FULL at which the proof closes (docs: "Proof attempt")


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle("hummingbird"), load_gains()


@pytest.fixture(scope="module")
def small_proof(vehicle):
    params, gains = vehicle
    return lc.prove(params, gains, FULL.scaled(CLOSING_SCALE))


def test_positive_definite_check_is_rigorous_and_can_fail():
    assert lc.certainly_positive_definite(Interval(np.diag([1.0, 2.0, 3.0])))
    assert not lc.certainly_positive_definite(Interval(np.diag([1.0, -1e-12, 3.0])))
    near_singular = np.array([[1.0, 1.0], [1.0, 1.0 + 1e-9]])
    assert lc.certainly_positive_definite(Interval(near_singular))
    assert not lc.certainly_positive_definite(Interval(near_singular - 1e-8, near_singular + 1e-8))


def test_proof_closes_for_the_small_envelope_and_refuses_three_times_larger(vehicle, small_proof):
    params, gains = vehicle
    cert, attempts = small_proof
    assert cert is not None, [a.failure for a in attempts]
    assert attempts[-1].failure == "" or cert.level < attempts[-1].level
    assert cert.alpha > 0 and 4 * cert.beta**2 / cert.alpha**2 < cert.level  # V' < 0 on V = level
    assert params.rotor_thrust_min < cert.rotor_thrust_range[0] < cert.rotor_thrust_range[1] < params.rotor_thrust_max
    assert cert.tilt_tan_max < np.tan(params.max_tilt)
    bigger, evidence = lc.prove(params, gains, FULL.scaled(3 * CLOSING_SCALE))
    assert bigger is None and all(a.failure for a in evidence)


def test_proof_refuses_the_vehicles_envelope(vehicle):
    params, gains = vehicle
    levels = np.logspace(-10, 0, 6)
    cert, attempts = lc.prove(params, gains, FULL, levels=levels)
    assert cert is None
    assert len(attempts) == len(levels) and all(a.failure for a in attempts)


def test_saturation_inactive_check_can_fail(vehicle, small_proof):
    params, gains = vehicle
    cert, _ = small_proof
    ok, _, _ = lc.limits_over(params, gains, cert.box_half_widths, FULL.scaled(CLOSING_SCALE).half_widths)
    assert ok
    # 0.3 rad of attitude error with full reference acceleration: the attitude loop demands more moment than
    # the rotors have, and the desired force can tilt past max_tilt
    big = np.array([0.5, 0.5, 0.5, 1.0, 1.0, 1.0, 0.3, 0.3, 0.3, 2.0, 2.0, 2.0])
    ok, rotors, tilt = lc.limits_over(params, gains, big, FULL.half_widths)
    assert not ok
    assert rotors[0] < params.rotor_thrust_min or rotors[1] > params.rotor_thrust_max or tilt > np.tan(params.max_tilt)
    # and a box that fits the attitude but not the rotors: rate errors of 2 rad/s alone saturate a rotor
    rates_only = np.array([1e-3] * 9 + [2.0, 2.0, 2.0])
    ok, rotors, tilt = lc.limits_over(params, gains, rates_only, FULL.scaled(1e-3).half_widths)
    assert not ok and tilt < np.tan(params.max_tilt)


def test_error_stays_in_the_proven_set_from_its_boundary(vehicle, small_proof):
    """Monte Carlo of the proof's assumptions: 300 starts on {eᵀPe = level}, inputs bang-bang at the bounds of the
    envelope (switching every 0.05-0.6 s), the sympy error loop integrated by RK4 (dt 4 ms) for 8 s."""
    params, gains = vehicle
    cert, _ = small_proof
    ode = lc._error_loop(params, gains)
    rng = np.random.default_rng(7)
    n, dt, steps = 300, 0.004, 2000  # RK4 at 4 ms: A's fastest mode is -12.4 /s, λ dt = 0.05
    y = rng.normal(size=(n, 12))
    chol = np.linalg.cholesky(cert.P)  # P = L Lᵀ; e = L⁻ᵀ y sqrt(level)/|y| lies on the boundary
    e = np.linalg.solve(chol.T, (y / np.linalg.norm(y, axis=1, keepdims=True)).T).T * np.sqrt(cert.level)
    u_bar = cert.envelope.half_widths
    u = u_bar * rng.choice([-1.0, 1.0], (n, len(u_bar)))
    next_switch = rng.uniform(0.05, 0.6, n)
    worst = 0.0
    for k in range(steps):
        t = k * dt
        flip = t >= next_switch
        if flip.any():
            u[flip] = u_bar * rng.choice([-1.0, 1.0], (int(flip.sum()), len(u_bar)))
            next_switch[flip] = t + rng.uniform(0.05, 0.6, int(flip.sum()))
        k1 = ode.f(e, u)
        k2 = ode.f(e + 0.5 * dt * k1, u)
        k3 = ode.f(e + 0.5 * dt * k2, u)
        k4 = ode.f(e + dt * k3, u)
        e = e + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        worst = max(worst, float(np.einsum("ni,ij,nj->n", e, cert.P, e).max()))
    assert worst <= cert.level * (1 + 1e-6)
    b = cert.bound
    assert np.hypot(e[:, 0], e[:, 1]).max() <= b.horizontal and np.abs(e[:, 2]).max() <= b.vertical
