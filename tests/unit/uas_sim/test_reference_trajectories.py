"""reference_trajectories.py: the feed-forward derivatives are the true derivatives (central differences)."""

import numpy as np
import pytest

from uas_sim.frames import wrap_angle
from uas_sim.reference_trajectories import circle, figure_eight


@pytest.mark.parametrize("traj", [circle, figure_eight])
def test_derivatives_match_finite_differences(traj):
    h = 1e-5
    for t in np.linspace(0.0, 10.0, 23):
        a, b, c = traj(t - h), traj(t), traj(t + h)
        np.testing.assert_allclose((c.pos - a.pos) / (2 * h), b.vel, atol=1e-6)
        np.testing.assert_allclose((c.vel - a.vel) / (2 * h), b.acc, atol=1e-5)
        assert wrap_angle(c.yaw - a.yaw) / (2 * h) == pytest.approx(b.yaw_rate, abs=1e-6)


def test_circle_geometry():
    r = circle(0.7, radius=3.0, omega=0.5, z=2.0)
    assert np.hypot(*r.pos[:2]) == pytest.approx(3.0) and r.pos[2] == 2.0
    assert np.linalg.norm(r.vel) == pytest.approx(1.5) and np.linalg.norm(r.acc) == pytest.approx(0.75)
