"""Closed-form flat-output trajectories (position, velocity, acceleration, yaw) used to validate and benchmark the
tracker: a horizontal circle and a figure-eight. Exact derivatives, so the tracker's feed-forward is exact too."""

from __future__ import annotations

import math

from uas_sim.frames import wrap_angle
from uas_sim.tracking import Reference


def circle(t: float, radius: float = 2.0, omega: float = 1.0, z: float = 1.0) -> Reference:
    """Counter-clockwise circle about the origin at height z [m]; speed radius*omega, nose along the velocity."""
    c, s = math.cos(omega * t), math.sin(omega * t)
    return Reference(
        pos=[radius * c, radius * s, z],
        vel=[-radius * omega * s, radius * omega * c, 0.0],
        acc=[-radius * omega * omega * c, -radius * omega * omega * s, 0.0],
        yaw=wrap_angle(omega * t + math.pi / 2),
        yaw_rate=omega,
    )


def figure_eight(t: float, a: float = 3.0, omega: float = 1.5, yaw_rate: float = 0.8) -> Reference:
    """x = a sin(wt), y = a/2 sin(2wt), z = 1 + a/6 sin(wt), yaw turning at yaw_rate.

    With the defaults: up to 6.4 m/s and 14.4 m/s^2 — beyond the Hummingbird's 35 deg tilt limit at the lobes, so
    the tracker's tilt limit and the rotor saturation are exercised.
    """
    s1, c1 = math.sin(omega * t), math.cos(omega * t)
    s2, c2 = math.sin(2 * omega * t), math.cos(2 * omega * t)
    h = a / 6.0
    return Reference(
        pos=[a * s1, 0.5 * a * s2, 1.0 + h * s1],
        vel=[a * omega * c1, a * omega * c2, h * omega * c1],
        acc=[-a * omega**2 * s1, -2 * a * omega**2 * s2, -h * omega**2 * s1],
        yaw=wrap_angle(yaw_rate * t),
        yaw_rate=yaw_rate,
    )
