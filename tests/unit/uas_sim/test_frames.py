"""frames.py: ENU <-> NED, the seed's z-down model converted to ENU, attitude conventions, angle wrapping."""

import math

import numpy as np
import pytest

from uas_sim import frames
from uas_sim.quadrotor import dynamics
from uas_sim.vehicle_params import load_vehicle

RNG = np.random.default_rng(3)


def random_attitudes(n=50, max_roll=1.4):
    return [
        (RNG.uniform(-max_roll, max_roll), RNG.uniform(-math.pi, math.pi), RNG.uniform(-math.pi, math.pi))
        for _ in range(n)
    ]


def test_enu_ned_round_trip_and_axes():
    v = RNG.normal(size=(20, 3))
    np.testing.assert_allclose(frames.ned_to_enu(frames.enu_to_ned(v)), v, atol=1e-15)
    np.testing.assert_allclose(frames.enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])  # N = y, E = x, D = -z
    assert np.linalg.det(frames.NED_FROM_ENU) == pytest.approx(1.0)  # a proper rotation, not a reflection


def test_seed_z_down_equation_equals_enu_dynamics():
    """Oracle: apply T to the seed's v' = g e3 - (F/m) R_ned e3 (NED/FRD) and compare with quadrotor.dynamics (ENU)."""
    params = load_vehicle()
    e3 = np.array([0.0, 0.0, 1.0])
    for phi, theta, psi in random_attitudes():
        F = RNG.uniform(0.0, params.thrust_max)
        R_ned = frames.rotation_ned_from_enu(frames.rotation_zxy(phi, theta, psi))
        seed_acc_ned = params.gravity * e3 - F / params.mass * R_ned @ e3
        x = np.zeros(12)
        x[6:9] = phi, theta, psi
        ours = dynamics(x, [F, 0.0, 0.0, 0.0], params)[3:6]
        np.testing.assert_allclose(ours, frames.ned_to_enu(seed_acc_ned), atol=1e-12)


def test_hover_needs_mg_with_thrust_up():
    params = load_vehicle()
    x = np.zeros(12)
    np.testing.assert_allclose(dynamics(x, [params.hover_thrust, 0, 0, 0], params), np.zeros(12), atol=1e-12)
    assert dynamics(x, [2 * params.hover_thrust, 0, 0, 0], params)[5] == pytest.approx(params.gravity)  # up
    assert dynamics(x, [0, 0, 0, 0], params)[5] == pytest.approx(-params.gravity)  # falls down


def test_rotation_zxy_is_the_seed_product_and_inverts():
    def rx(a):
        return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])

    def ry(a):
        return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])

    def rz(a):
        return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])

    for phi, theta, psi in random_attitudes():
        R = frames.rotation_zxy(phi, theta, psi)
        np.testing.assert_allclose(R, rz(psi) @ rx(phi) @ ry(theta), atol=1e-14)
        np.testing.assert_allclose(frames.euler_zxy(R), (phi, theta, psi), atol=1e-9)
        np.testing.assert_allclose(frames.rotation_zyx(phi, theta, psi), rz(psi) @ ry(theta) @ rx(phi), atol=1e-14)


def test_mavlink_attitude_round_trip_and_level_heading():
    for phi, theta, psi in random_attitudes():
        back = frames.attitude_from_mavlink(*frames.attitude_to_mavlink(phi, theta, psi))
        np.testing.assert_allclose(back, (phi, theta, psi), atol=1e-9)
    # level, nose east: ENU yaw 0 <-> NED yaw +90 deg; nose north: ENU yaw 90 deg <-> NED yaw 0
    np.testing.assert_allclose(frames.attitude_to_mavlink(0.0, 0.0, 0.0), (0.0, 0.0, math.pi / 2), atol=1e-12)
    np.testing.assert_allclose(frames.attitude_to_mavlink(0.0, 0.0, math.pi / 2), (0.0, 0.0, 0.0), atol=1e-12)
    for psi in np.linspace(-3, 3, 13):
        assert frames.yaw_ned_to_enu(frames.yaw_enu_to_ned(psi)) == pytest.approx(psi)
        assert frames.attitude_to_mavlink(0.0, 0.0, psi)[2] == pytest.approx(frames.yaw_enu_to_ned(psi))


def test_nose_up_pitch_is_the_same_physical_motion_in_both_frames():
    """FLU pitch theta > 0 tips the nose down (thrust leans forward); MAVLink FRD reports it as pitch < 0."""
    roll, pitch, _ = frames.attitude_to_mavlink(0.0, 0.2, 0.0)
    assert pitch == pytest.approx(-0.2) and roll == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(frames.body_rates_frd_to_flu([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])


@pytest.mark.parametrize("a", [0.0, 1.0, -1.0, math.pi, -math.pi, 3 * math.pi, 7.5, -7.5, 100.0])
def test_wrap_angle_range_and_equivalence(a):
    w = frames.wrap_angle(a)
    assert -math.pi < w <= math.pi
    assert math.cos(w) == pytest.approx(math.cos(a)) and math.sin(w) == pytest.approx(math.sin(a), abs=1e-12)
    assert frames.wrap_angles(np.array([a]))[0] == pytest.approx(w)
