"""LTI tubes against closed-form reachable sets: support functions in many directions (soundness + tightness)."""

import itertools

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import expm

from uas_reach.reach_linear import LinearStep, ReachOptions, reach_lti
from uas_reach.zonotope import Zonotope

ANGLES = np.linspace(0, 2 * np.pi, 24, endpoint=False)
DIRS = np.stack([np.cos(ANGLES), np.sin(ANGLES)], axis=1)


DAMPING, OMEGA = 0.3, 1.0
A_ROT = np.array([[-DAMPING, OMEGA], [-OMEGA, -DAMPING]])


def exp_rot_t(s):
    """Closed form of e^{s A^T} for A = -δ I + ω J (damped rotation)."""
    c, n = np.cos(OMEGA * s), np.sin(OMEGA * s)
    return np.exp(-DAMPING * s) * np.array([[c, -n], [n, c]])


def exact_support(x0, u, t, d):
    """h_{R(t)}(d) = h_X0(e^{tA^T} d) + ∫_0^t h_U(e^{sA^T} d) ds  (exact reachable set of x' = Ax + u)."""
    hx = x0.support(exp_rot_t(t) @ d)
    hu = quad(lambda s: u.support(exp_rot_t(s) @ d), 0, t, epsabs=1e-13, epsrel=1e-12, limit=200)[0] if t else 0.0
    return hx + hu


def double_integrator_support(t, d, p0, v0, amax):
    """Closed form for p'' = a, |a| <= amax, exact initial state: d.(p0 + v0 t) + amax ∫_0^t |d1 s + d2| ds."""
    d1, d2 = (0.0 if abs(v) < 1e-12 else v for v in d)
    base = d1 * (p0 + v0 * t) + d2 * v0

    def prim(s):  # antiderivative of |d1 s + d2|
        y = d1 * s + d2
        return y * abs(y) / (2 * d1) if d1 != 0 else abs(d2) * s

    ss = [0.0, t]
    if d1 != 0 and 0 < -d2 / d1 < t:
        ss.insert(1, -d2 / d1)
    integral = sum(abs(prim(b) - prim(a)) for a, b in itertools.pairwise(ss))
    return base + amax * integral


@pytest.mark.parametrize("steps_checked", [(0, 10, 40, 59)])
def test_damped_rotation_tube_contains_exact_sets_over_each_interval(steps_checked):
    a = A_ROT
    np.testing.assert_allclose(expm(a.T * 0.7), exp_rot_t(0.7), atol=1e-14)
    x0 = Zonotope.box([0.9, -0.1], [1.1, 0.1])
    u = Zonotope.box([-0.05, -0.05], [0.15, 0.05])  # not centred: exercises the u_c path and F~
    tube = reach_lti(a, x0, u, ReachOptions(time_step=0.05, horizon=3.0, order=30))
    for k in steps_checked:
        lo, hi = tube.times[k]
        h_tube = tube.sets[k].support(DIRS)
        for t in np.linspace(lo, hi, 4):
            h_ex = np.array([exact_support(x0, u, t, d) for d in DIRS])
            assert (h_tube >= h_ex - 1e-10).all(), f"escape at step {k}, t={t}"
        h_pt = tube.points[k].support(DIRS)
        h_ex_end = np.array([exact_support(x0, u, hi, d) for d in DIRS])
        assert (h_pt >= h_ex_end - 1e-10).all()
        assert (h_pt - h_ex_end).max() < 0.05  # tight: within 5 cm-equivalents after 3 s


def test_double_integrator_matches_closed_form_support():
    a = np.array([[0.0, 1.0], [0.0, 0.0]])
    p0, v0, amax = 1.0, 2.0, 3.0
    x0 = Zonotope([p0, v0])
    u = Zonotope([0.0, 0.0], [[0.0], [amax]])
    tube = reach_lti(a, x0, u, ReachOptions(time_step=0.1, horizon=2.0, order=40))
    ratios = []
    for k in range(len(tube)):
        t1 = tube.times[k, 1]
        ex = np.array([double_integrator_support(t1, d, p0, v0, amax) for d in DIRS])
        got = tube.points[k].support(DIRS)
        assert (got >= ex - 1e-9).all()
        ratios.append((got - ex).max() / (1 + np.abs(ex).max()))
    assert max(ratios) < 0.04  # over-approximation below 4 % of the set extent (measured 2.7 % at r = 0.1 s)


def test_taylor_enclosure_contains_expm():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(5, 5))
    step = LinearStep(a, 0.2, 6)
    e = expm(0.2 * a)
    assert ((step.Phi.lo <= e) & (e <= step.Phi.hi)).all()
    gamma = np.linalg.solve(a, e - np.eye(5))
    assert ((step.Gamma.lo <= gamma) & (gamma <= step.Gamma.hi)).all()


def test_options_validation_names_field():
    with pytest.raises(ValueError, match=r"reach\.time_step"):
        ReachOptions(time_step=0.0)
    with pytest.raises(ValueError, match=r"reach\.horizon"):
        ReachOptions(time_step=0.1, horizon=0.01)
    with pytest.raises(ValueError, match=r"reach\.reduction"):
        ReachOptions(reduction="nope")
