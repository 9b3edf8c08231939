"""Sampled trajectories against a nonlinear tube, shared by the engine tests (not a test module)."""

import numpy as np


def samples(x0, n, rng):
    """Corners and uniform interior points of a box-like zonotope."""
    a = rng.choice([-1.0, 1.0], (n, x0.n_generators))
    a[n // 2 :] = rng.uniform(-1, 1, (n - n // 2, x0.n_generators))
    return x0.c + a @ x0.G.T


def escapes(ode, tube, x, w=None, rng=None, dt=0.002, exact=True):
    """RK4 the samples (bang-bang input, switched every 5 steps); count states outside the time-interval sets
    at every step and outside the time-point sets at their times."""
    count = 0
    wk = np.zeros((len(x), 0))
    for k in range(len(tube)):
        n_sub = max(1, round((tube.times[k, 1] - tube.times[k, 0]) / dt))
        h = (tube.times[k, 1] - tube.times[k, 0]) / n_sub
        for s in range(n_sub):
            if w is not None and s % 5 == 0:
                wk = w.c + rng.choice([-1.0, 1.0], (len(x), w.n_generators)) @ w.G.T
            k1 = ode.f(x, wk)
            k2 = ode.f(x + h / 2 * k1, wk)
            k3 = ode.f(x + h / 2 * k2, wk)
            k4 = ode.f(x + h * k3, wk)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            count += int((~tube.sets[k].interval_hull().contains(x).all(axis=1)).sum())
        inside = tube.points[k].contains_points(x) if exact else tube.points[k].interval_hull().contains(x).all(axis=1)
        count += int((~inside).sum())
    return count, x
