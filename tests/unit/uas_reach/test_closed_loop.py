"""Full nonlinear tube of the simulator's closed loop (12-state quadrotor + flatness tracker), error coordinates.

The model is generated from uas_sim's own functions on sympy symbols; the tube is checked against Monte Carlo of
the same loop (bang-bang reference acceleration and wind) and against the cheap online tube's error bound.
"""

import numpy as np
import pytest

from uas_reach.models import DEFAULT_TRACKING_ERROR, closed_loop_error_ode
from uas_reach.reach_linear import ReachOptions
from uas_reach.reach_nonlinear import NonlinearOptions, ReachError, reach_nonlinear
from uas_reach.zonotope import Zonotope

E0 = np.array([0.03] * 3 + [0.03] * 3 + [0.005] * 3 + [0.02] * 3)  # initial tracking error half-widths
W_BOUND = np.array([0.2] * 3 + [0.05] * 3)  # reference acceleration [m/s^2], wind [m/s^2]
OPTIONS = NonlinearOptions(
    ReachOptions(time_step=0.01, horizon=0.1, order=20), remainder="affine-zonotope", max_pieces=1
)


@pytest.fixture(scope="module")
def setup():
    from uas_sim.tracking import FlatnessTracker, load_gains
    from uas_sim.vehicle_params import load_vehicle

    params, gains = load_vehicle(), load_gains()
    ode = closed_loop_error_ode(params, gains)
    tube = reach_nonlinear(ode, Zonotope.box(-E0, E0), Zonotope.box(-W_BOUND, W_BOUND), OPTIONS)
    return params, FlatnessTracker(params, gains), ode, tube


def test_generated_model_is_the_simulators_closed_loop(setup):
    _, tracker, ode, tube = setup
    rng = np.random.default_rng(0)
    e = rng.uniform(-1, 1, (200, 12)) * E0 * 10
    w = rng.uniform(-1, 1, (200, 6)) * W_BOUND * 10
    refs = np.concatenate([np.zeros((200, 6)), w[:, :3], np.zeros((200, 2))], axis=1)
    expected = tracker.closed_loop(e, refs, w[:, 3:])
    expected[:, 3:6] -= w[:, :3]  # error coordinates: minus the reference acceleration
    np.testing.assert_allclose(ode.f(e, w), expected, rtol=1e-10, atol=1e-10)
    # over the tube's bounding box the tilt limit and rotor saturation are inactive: the vehicle flies the smooth law
    box = tube.bounding_box()
    e = box.lo + rng.uniform(0, 1, (2000, 12)) * (box.hi - box.lo)
    a = rng.choice([-1.0, 1.0], (2000, 3)) * W_BOUND[:3]
    refs = np.concatenate([np.zeros((2000, 6)), a, np.zeros((2000, 2))], axis=1)
    np.testing.assert_allclose(tracker.control_batch(e, refs), tracker.control_law(e, refs), rtol=1e-12)


@pytest.mark.parametrize("n", [100, pytest.param(1000, marks=pytest.mark.slow)])
def test_monte_carlo_stays_in_the_full_closed_loop_tube(setup, n):
    _, _, ode, tube = setup
    rng = np.random.default_rng(n)
    dt = 0.001
    sgn = rng.choice([-1.0, 1.0], (n, 12))
    x = np.where(rng.uniform(size=(n, 12)) < 0.7, sgn, rng.uniform(-1, 1, (n, 12))) * E0
    escapes = 0
    for k in range(len(tube)):
        z = tube.sets[k]
        box = z.interval_hull()
        pos = z.project([0, 1, 2])
        for s in range(10):
            if s % 5 == 0:
                w = rng.choice([-1.0, 1.0], (n, 6)) * W_BOUND  # bang-bang, switching every 5 ms
            k1 = ode.f(x, w)
            k2 = ode.f(x + dt / 2 * k1, w)
            k3 = ode.f(x + dt / 2 * k2, w)
            k4 = ode.f(x + dt * k3, w)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            escapes += int((~box.contains(x).all(axis=1)).sum())
            if s in (4, 9):  # exact 3-D membership (H-representation) twice per interval
                escapes += int((~pos.contains_points(x[:, :3])).sum())
        # exact 12-D membership (LP) for the samples closest to the boundary along random directions
        d = rng.normal(size=(16, 12))
        worst = np.unique(np.argmax((x - z.c) @ d.T / np.abs(d @ z.G).sum(axis=1), axis=0))
        escapes += int((~z.contains_points(x[worst])).sum())
    assert escapes == 0


def test_cheap_error_bound_contains_the_full_tube(setup):
    """The online tube adds a box E to the reference reach set; E must contain the full tube's position error."""
    _, _, _, tube = setup
    e_box = Zonotope.box(-DEFAULT_TRACKING_ERROR.position, DEFAULT_TRACKING_ERROR.position)
    assert all(e_box.contains_zonotope(z.project([0, 1, 2])) for z in tube.sets)


def test_engine_refuses_rather_than_returning_an_unsound_tube(setup):
    """For the full flight envelope the remainder does not close (docs/reachability.md): ReachError, never a tube."""
    _, _, ode, _ = setup
    big_w = np.array([3.0] * 3 + [1.0] * 3)
    with pytest.raises(ReachError):
        reach_nonlinear(ode, Zonotope.box(-E0 * 10, E0 * 10), Zonotope.box(-big_w, big_w), OPTIONS)
