"""Truncated Gaussian noise: the sensor models' error law, so their declared hard bounds hold by construction.

A Gaussian has no hard bound, but the reach layer needs one (TrafficTrack.position_bound). The simulated sensors
therefore draw each error component from N(0, sigma^2) truncated at +-k*sigma (rejection sampling, exact law);
for k = 3.5 the standard deviation is 0.9976 sigma, so the declared sigma stays correct to 0.3 %.
"""

from __future__ import annotations

import numpy as np


def truncated_normal(rng: np.random.Generator, sigma: np.ndarray, k: float) -> np.ndarray:
    """One draw per element of sigma (any shape) from N(0, sigma^2) conditioned on |x| <= k sigma."""
    sigma = np.asarray(sigma, dtype=float)
    z = rng.standard_normal(sigma.shape)
    bad = np.abs(z) > k
    while bad.any():
        z[bad] = rng.standard_normal(int(bad.sum()))
        bad = np.abs(z) > k
    return z * sigma
