"""tracking.py: the equation-(1) flatness tracker: equilibrium, step/circle tracking, limits, symmetry, sympy.

Stated bounds (Hummingbird, packaged gains, 200 Hz control + RK4 physics):
    1 m step (x, y or z): overshoot < 5 %, 5 cm settling time < 2.5 s
    circle r = 2 m at 1 rad/s (2 m/s, 2 m/s^2 centripetal) with feed-forward: |e_p| < 2 cm after 4 s
    RK4 (5 ms) vs scipy DOP853 (rtol 1e-11) over a 10 s aggressive figure-eight: |dp| < 1e-5 m, |d angles| < 1e-7 rad
    (measured: 3.9e-6 m, 1.2e-8 rad)
"""

import math

import numpy as np
import pytest
import sympy
from scipy.integrate import solve_ivp

from uas_sim.actuators import rotor_thrusts, saturate
from uas_sim.frames import wrap_angles
from uas_sim.math_namespace import sympy_namespace
from uas_sim.quadrotor import EULER, dynamics, rk4_step
from uas_sim.reference_trajectories import circle, figure_eight
from uas_sim.tracking import REF_SIZE, FlatnessTracker, Reference, TrackingGains, load_gains
from uas_sim.vehicle_params import load_vehicle

PARAMS = load_vehicle()
GAINS = load_gains()
TRACKER = FlatnessTracker(PARAMS, GAINS)
DT = 0.005
RNG = np.random.default_rng(5)


def simulate(ref_of_t, T, x0=None):
    x = np.zeros(12) if x0 is None else np.array(x0, dtype=float)
    n = round(T / DT)
    xs, us = np.empty((n + 1, 12)), np.empty((n, 4))
    xs[0] = x
    for k in range(n):
        us[k] = TRACKER.control(x, ref_of_t(k * DT))
        x = rk4_step(x, us[k], PARAMS, DT)
        xs[k + 1] = x
    return np.arange(n + 1) * DT, xs, us


def random_state(max_tilt=0.5):
    x = RNG.normal(size=12)
    x[6:8] = RNG.uniform(-max_tilt, max_tilt, 2)
    x[8] = RNG.uniform(-math.pi, math.pi)
    return x


def random_ref():
    return Reference(
        pos=RNG.normal(size=3),
        vel=RNG.normal(size=3),
        acc=RNG.normal(size=3),
        yaw=RNG.uniform(-3, 3),
        yaw_rate=RNG.normal(),
    )


def test_hover_at_the_reference_is_an_equilibrium():
    x0 = np.array([1.0, 2.0, 3.0, 0, 0, 0, 0, 0, 0.4, 0, 0, 0])
    ref = Reference.hold(x0)
    np.testing.assert_allclose(TRACKER.control(x0, ref), [PARAMS.hover_thrust, 0, 0, 0], atol=1e-12)
    _, xs, _ = simulate(lambda t: ref, 10.0, x0)
    np.testing.assert_allclose(xs[-1], x0, atol=1e-10)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_one_metre_step_settles_with_small_overshoot(axis):
    target = np.zeros(3)
    target[axis] = 1.0
    t, xs, _ = simulate(lambda t: Reference(pos=target), 6.0)
    p = xs[:, axis]
    outside = np.flatnonzero(np.linalg.norm(xs[:, :3] - target, axis=1) > 0.05)
    settling = t[outside[-1] + 1]
    assert p.max() < 1.05, f"overshoot {p.max() - 1:.3f} m"
    assert settling < 2.5, f"5 cm settling time {settling:.2f} s"
    assert np.linalg.norm(xs[-1, :3] - target) < 1e-3


def test_yaw_step_takes_the_short_way_round():
    x0 = np.zeros(12)
    x0[8] = -math.pi + 0.1
    _, xs, _ = simulate(lambda t: Reference(pos=[0, 0, 0], yaw=math.pi - 0.1), 4.0, x0)
    err = wrap_angles(xs[:, 8] - (math.pi - 0.1))
    assert np.abs(err).max() <= 0.2 + 1e-9  # never turned the long way (5.9 rad)
    assert abs(err[-1]) < 1e-3


def test_circle_is_tracked_with_feed_forward():
    t, xs, _ = simulate(circle, 12.0)
    ref = np.array([circle(tk).pos for tk in t])
    err = np.linalg.norm(xs[:, :3] - ref, axis=1)
    assert err[t >= 4.0].max() < 0.02, f"max circle error after 4 s: {err[t >= 4.0].max():.4f} m"


def test_limits_never_exceeded_in_an_aggressive_manoeuvre():
    """10 m diagonal step with a 3 rad yaw turn, then the figure-eight: rotors in range, tilt near max_tilt."""
    _, xs1, us1 = simulate(lambda t: Reference(pos=[10.0, -10.0, 5.0], yaw=3.0), 8.0)
    _, xs2, us2 = simulate(figure_eight, 10.0, xs1[-1])
    us, xs = np.vstack([us1, us2]), np.vstack([xs1, xs2])
    f = rotor_thrusts(us, PARAMS)
    assert f.min() >= PARAMS.rotor_thrust_min - 1e-9 and f.max() <= PARAMS.rotor_thrust_max + 1e-9
    assert f.max() > 0.99 * PARAMS.rotor_thrust_max  # the manoeuvre really hit the limits
    tilt = np.arccos(np.cos(xs[:, 6]) * np.cos(xs[:, 7]))  # angle of R e3 from up
    assert tilt.max() < PARAMS.max_tilt + math.radians(2.0), f"max tilt {math.degrees(tilt.max()):.1f} deg"


def test_rk4_agrees_with_solve_ivp_on_10s_aggressive_trajectory():
    """Replay the closed-loop inputs (zero-order hold) through scipy's DOP853; compare the state histories."""
    _, xs, us = simulate(figure_eight, 10.0)
    x = xs[0].copy()
    worst_p, worst_a = 0.0, 0.0
    for k, u in enumerate(us):
        sol = solve_ivp(lambda t, s, u=u: dynamics(s, u, PARAMS), (0, DT), x, method="DOP853", rtol=1e-11, atol=1e-11)
        x = sol.y[:, -1]
        worst_p = max(worst_p, np.abs(x[:3] - xs[k + 1, :3]).max())
        worst_a = max(worst_a, np.abs(wrap_angles(x[EULER] - xs[k + 1, EULER])).max())
    assert worst_p < 1e-5 and worst_a < 1e-7, (worst_p, worst_a)


def test_control_is_the_saturated_tilt_limited_law():
    for _ in range(50):
        x, ref = random_state(), random_ref()
        u = TRACKER.control(x, ref)
        np.testing.assert_allclose(u, saturate(TRACKER.control_law(x, ref, limit_tilt=True), PARAMS), atol=1e-12)
    x = np.array([0.05, -0.05, 0.02, 0.1, 0, 0, 0.01, -0.02, 0.3, 0.1, 0, 0])  # near hover: no limit active
    ref = Reference(pos=[0, 0, 0], yaw=0.3)
    np.testing.assert_allclose(TRACKER.control(x, ref), TRACKER.control_law(x, ref), atol=1e-12)


def test_batched_control_matches_scalar():
    X = np.array([random_state() for _ in range(20)])
    refs = [random_ref() for _ in range(20)]
    U = TRACKER.control_batch(X, Reference.stack(refs))
    for x, ref, u in zip(X, refs, U, strict=True):
        np.testing.assert_allclose(u, TRACKER.control(x, ref), rtol=1e-10, atol=1e-12)


def test_yaw_rotation_symmetry():
    """Rotating the whole problem about the vertical by alpha must not change u (body-frame quantities)."""
    for _ in range(20):
        x, ref, alpha = random_state(), random_ref(), RNG.uniform(-3, 3)
        c, s = math.cos(alpha), math.sin(alpha)
        Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        xr = x.copy()
        xr[0:3], xr[3:6], xr[8] = Rz @ x[0:3], Rz @ x[3:6], x[8] + alpha
        refr = Reference(
            pos=Rz @ ref.pos, vel=Rz @ ref.vel, acc=Rz @ ref.acc, yaw=ref.yaw + alpha, yaw_rate=ref.yaw_rate
        )
        np.testing.assert_allclose(TRACKER.control(xr, refr), TRACKER.control(x, ref), rtol=1e-9, atol=1e-12)


def test_sympy_control_law_and_closed_loop_equal_numpy():
    xs, rs, ws = sympy.symbols("x0:12"), sympy.symbols(f"r0:{REF_SIZE}"), sympy.symbols("w0:3")
    ns = sympy_namespace()
    law = sympy.lambdify([xs, rs], TRACKER.control_law(list(xs), list(rs), ns), "numpy", cse=True)
    law_lim = sympy.lambdify([xs, rs], TRACKER.control_law(list(xs), list(rs), ns, limit_tilt=True), "numpy", cse=True)
    loop_expr = TRACKER.closed_loop(list(xs), list(rs), list(ws), ns)
    loop = sympy.lambdify([xs, rs, ws], loop_expr, "numpy", cse=True)
    for _ in range(10):
        x, r, w = random_state(), random_ref().as_array(), RNG.normal(size=3)
        np.testing.assert_allclose(np.ravel(law(x, r)), TRACKER.control_law(x, r), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(
            np.ravel(law_lim(x, r)), TRACKER.control_law(x, r, limit_tilt=True), rtol=1e-10, atol=1e-12
        )
        np.testing.assert_allclose(np.ravel(loop(x, r, w)), TRACKER.closed_loop(x, r, w), rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"pos": [0, 0]}, r"reference\.pos: must be 3 finite numbers"),
        ({"pos": [0, 0, math.nan]}, r"reference\.pos: must be 3 finite numbers"),
        ({"pos": [0, 0, 0], "vel": "fast"}, r"reference\.vel"),
        ({"pos": [0, 0, 0], "yaw": math.inf}, r"reference\.yaw: must be a finite number"),
    ],
)
def test_bad_reference_names_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Reference(**kwargs)


def test_gains_validation_names_the_key():
    good = {f: getattr(GAINS, f) for f in ("kp_xy", "kd_xy", "kp_z", "kd_z", "k_att", "k_rate")}
    with pytest.raises(ValueError, match=r"^tracking\.kp_z: must be"):
        TrackingGains.from_yaml({**good, "kp_z": -1.0})
    with pytest.raises(ValueError, match=r"^tracking\.k_att: must be 3"):
        TrackingGains.from_yaml({**good, "k_att": [1.0, 2.0]})
    with pytest.raises(ValueError, match=r"^tracking\.kd_xy: missing"):
        TrackingGains.from_yaml({k: v for k, v in good.items() if k != "kd_xy"})
    with pytest.raises(ValueError, match=r"^tracking\.kpz: unknown key"):
        TrackingGains.from_yaml({**good, "kpz": 1.0})
