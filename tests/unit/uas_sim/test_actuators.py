"""actuators.py: saturation through the mixer keeps every rotor within limits; motor lag."""

import math

import numpy as np
import pytest

from uas_sim.actuators import MotorLag, rotor_thrusts, saturate, saturate_batch
from uas_sim.vehicle_params import load_vehicle

PARAMS = load_vehicle()
RNG = np.random.default_rng(11)
FMIN, FMAX = PARAMS.rotor_thrust_min, PARAMS.rotor_thrust_max


def wild_inputs(n=500):
    return np.column_stack(
        [RNG.uniform(-5, 3 * PARAMS.thrust_max, n), RNG.normal(scale=1.0, size=(n, 2)), RNG.normal(scale=0.3, size=n)]
    )


def test_realisable_inputs_pass_unchanged():
    for _ in range(200):
        u = PARAMS.allocation @ RNG.uniform(FMIN, FMAX, 4)
        np.testing.assert_allclose(saturate(u, PARAMS), u, rtol=1e-12, atol=1e-12)


def test_every_rotor_stays_within_limits():
    U = wild_inputs()
    f = rotor_thrusts(saturate_batch(U, PARAMS), PARAMS)
    assert f.min() >= FMIN - 1e-12 and f.max() <= FMAX + 1e-12


def test_scalar_and_batched_saturation_agree():
    U = wild_inputs(100)
    batch = saturate_batch(U, PARAMS)
    for u, b in zip(U, batch, strict=True):
        np.testing.assert_allclose(saturate(u, PARAMS), b, rtol=1e-12, atol=1e-12)


def test_priorities_roll_pitch_direction_then_thrust_then_yaw():
    # huge roll/pitch demand: direction kept, magnitude reduced
    s = saturate([PARAMS.hover_thrust, 3.0, -1.5, 0.0], PARAMS)
    assert s[2] / s[1] == pytest.approx(-0.5) and abs(s[1]) < 3.0
    # thrust beyond the range: clipped, no moments invented
    np.testing.assert_allclose(saturate([100.0, 0, 0, 0], PARAMS), [PARAMS.thrust_max, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(saturate([-1.0, 0, 0, 0], PARAMS), [PARAMS.thrust_min, 0, 0, 0], atol=1e-12)
    # yaw gives way to roll at hover thrust: roll kept in full, yaw reduced
    m1 = 0.9 * PARAMS.moment_max[0]
    s = saturate([PARAMS.hover_thrust, m1, 0.0, 0.5], PARAMS)
    assert s[1] == pytest.approx(m1) and s[0] == pytest.approx(PARAMS.hover_thrust) and 0.0 <= s[3] < 0.5


def test_motor_lag_is_first_order():
    lag = MotorLag(0.05, np.zeros(4))
    target = np.array([4.0, 0.1, -0.1, 0.02])
    for _ in range(10):
        u = lag.update(target, 0.005)  # 10 x 5 ms = one time constant
    np.testing.assert_allclose(u, target * (1 - math.exp(-1.0)), rtol=1e-12)
    with pytest.raises(ValueError, match=r"vehicle\.motor_time_constant"):
        MotorLag(0.0, np.zeros(4))
