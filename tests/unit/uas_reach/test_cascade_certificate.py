"""Spec of the cascade (small-gain) proof attempt (uas_reach/cascade_certificate.py; docs/reachability.md,
"Proof attempt: cascade").

What these tests pin: the second-order lemma every block uses is sound (simulated from the boundary of its level set
under bang-bang inputs, V never exceeds the level when the face condition holds), and the cascade of the three
blocks has no fixed point for the packaged Hummingbird gains — neither for the vehicle's envelope nor for one scaled
down by 1e-3 (the loop gain of the block bounds is ~10 per iteration, independent of the envelope's size).
"""

from __future__ import annotations

import numpy as np
import pytest

from uas_reach import cascade_certificate as cc
from uas_reach.interval import Interval
from uas_sim.tracking import load_gains
from uas_sim.vehicle_params import load_vehicle

ENVELOPE = cc.CascadeEnvelope(max_accel=3.0, max_jerk=10.0, max_speed=5.0, max_vertical_speed=2.0,
                              reference_period=0.1)


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle("hummingbird"), load_gains()


def test_second_order_lemma_holds_from_the_boundary_of_its_level_set():
    """Attitude block (k_att 400, k_rate 32) in R^3 with |u1| <= 0.5, |u2| <= 3: at the level where the face condition
    first holds, 300 trajectories started on V = L under bang-bang inputs (switching every 5 ms) stay in V <= L."""
    k, c = 400.0, 32.0
    blk = cc.block(k, c, cc.best_cross_weight(k, c, True))
    u1, u2 = 0.5, 3.0
    lin = 2 * ((blk.a * blk.kx + blk.b * blk.ky) * u1 + (blk.b * blk.kx + blk.ky) * u2)
    level = float(((lin / blk.alpha) ** 2).hi) * 1.001
    assert cc.face_margin(blk, Interval(level), Interval(u1), Interval(u2)).hi < 0
    rng = np.random.default_rng(3)
    n, a, b = 300, float(blk.a.mid), blk.b
    x, y = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    v = a * (x * x).sum(1) + 2 * b * (x * y).sum(1) + (y * y).sum(1)
    x, y = x * np.sqrt(level / v)[:, None], y * np.sqrt(level / v)[:, None]

    def unit(m):
        d = rng.normal(size=(n, 3))
        return m * d / np.linalg.norm(d, axis=1, keepdims=True)

    dt, worst = 1e-4, 0.0
    for step in range(4000):  # 0.4 s, > 10 time constants of the block
        if step % 50 == 0:
            w1, w2 = unit(u1), unit(u2)
        y = y + dt * (-k * x - c * y + w2)  # semi-implicit Euler at 0.1 ms (the block's modes: ~20 rad/s)
        x = x + dt * (y - w1)
        worst = max(worst, float((a * (x * x).sum(1) + 2 * b * (x * y).sum(1) + (y * y).sum(1)).max() / level))
    assert worst <= 1.0 + 1e-3


def test_block_rejects_a_cross_weight_outside_its_range():
    with pytest.raises(ValueError, match="cross weight"):
        cc.block(400.0, 32.0, 40.0)


def test_envelope_errors_name_the_field():
    with pytest.raises(ValueError, match=r"cascade\.hold"):
        cc.CascadeEnvelope(3.0, 10.0, 5.0, 2.0, 0.1, hold="linear")
    with pytest.raises(ValueError, match=r"cascade\.max_jerk"):
        cc.CascadeEnvelope(3.0, -1.0, 5.0, 2.0, 0.1)


@pytest.mark.parametrize(("hold", "scale"), [("zero_order", 1.0), ("extrapolated", 1.0), ("extrapolated", 1e-3)])
def test_the_cascade_has_no_fixed_point_for_the_packaged_gains(vehicle, hold, scale):
    """Not a proof of instability — the refusal of this proof method (docs: its loop gain is ~10)."""
    params, gains = vehicle
    env = cc.CascadeEnvelope(**{**ENVELOPE.__dict__, "hold": hold})
    env = env.scaled(max_accel=scale, max_jerk=scale, wind_bound=scale, noise_bound=scale, max_speed=scale,
                     max_vertical_speed=scale)
    result = cc.prove(params, gains, env)
    assert not result.proven and result.bound is None
    # at the full zero-order-hold envelope the held reference alone (|η| up to 6.6 m/s^2 at 5 m/s) nearly
    # cancels the desired force, before any iteration
    assert result.reason.startswith(("no fixed point", "the desired force may vanish"))


def test_coupled_linear_model_is_the_hover_cascade_in_desired_direction_coordinates(vehicle):
    """coupled_certificate.linear_model: a change of coordinates of the hover-linearised cascade (tilt b, its rate),
    so its poles are that cascade's: per horizontal axis the four of (e, ė, b, ḃ), vertically the position PD and
    the attitude PD (the vertical ξ is driven by remainders only)."""
    from uas_reach import coupled_certificate as coupled

    params, gains = vehicle
    g, kp, kd, k, c = params.gravity, gains.kp_xy, gains.kd_xy, gains.k_att[0], gains.k_rate[0]
    tilt = np.array([[0, 1, 0, 0], [0, 0, g, 0], [0, 0, 0, 1], [-k * kp / g, -k * kd / g, -k, -c]])
    a, _ = coupled.linear_model(gains, g)
    expected = np.concatenate([np.linalg.eigvals(tilt)] * 2 + [np.roots([1, gains.kd_z, gains.kp_z]),
                                                                np.roots([1, c, k])])
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(a)), np.sort_complex(expected), atol=1e-9)


def test_coupled_proof_refuses_the_full_envelope(vehicle):
    """With the 10 Hz zero-order hold at 5 m/s and bang-bang noise the linear part alone gives attitude errors of
    ~1.7 rad: the remainder cannot be bounded (docs: "Proof attempt: cascade")."""
    from uas_reach import coupled_certificate as coupled

    params, gains = vehicle
    result = coupled.prove(params, gains, ENVELOPE)
    assert not result.proven and result.bound is None
    assert result.reason.startswith("no fixed point")
