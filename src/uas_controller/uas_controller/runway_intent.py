"""Departure intent: an aircraft on the ground on a published runway is predicted to take off along it.

Why: a departure is airborne for only 5–15 s before it crosses a patrol area beyond the runway end (safety
campaign, docs/campaign.md: 225 of the full system's 234 departure NMAC encounters came less than 20 s after
lift-off), and a constant-velocity extrapolation of a track standing on the threshold predicts nothing at all.
But ADS-B reports aircraft on the ground (surface position, on_ground), the runways are published, and a
take-off follows its category's performance. So a ground track on a runway — standing on it, or rolling along
its course — is predicted to roll to Vr at the category's take-off acceleration, lift off after the rotation and
climb straight out along the extended centreline at its climb speed and climb rate, starting now (the earliest
take-off). A landing roll-out is predicted the same way: it may be a touch-and-go, and a false alarm costs patrol
time while a missed take-off costs an NMAC. The climb does not level off: the cleared altitude is not known.

It is a prediction, not a proof (like the conflict probe it feeds, conflict.py): the reach layer's tubes of the
airborne track stay the safety check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uas_sim.traffic.flights import ROTATION_S, Runway
from uas_sim.traffic.performance import PERFORMANCE, Performance
from uas_sim.traffic.track import EmitterCategory

PULL_UP = 0.1 * 9.80665   # [m/s²] vertical acceleration into the initial climb (~0.1 g; jets pull ~0.15 g: this
                          # keeps them lower for longer, i.e. nearer the agents' heights)


def _performance(category: int) -> Performance:
    """The category's published performance; an unknown category flies the shallowest climb gradient of the
    table (it stays longest at the agents' heights: the conservative guess)."""
    try:
        return PERFORMANCE[EmitterCategory(category)]
    except (ValueError, KeyError):
        return min(PERFORMANCE.values(), key=lambda p: p.climb_rate / p.climb_speed)


@dataclass(frozen=True)
class DepartureIntent:
    """Runways (uas_sim.traffic.flights.Runway: threshold, course, length) and when a ground track counts as on
    one: within `half_width` of the centreline (runway half width + ADS-B position error), from `before` ahead
    of the threshold to the runway end, and, when moving faster than `still_speed`, along the course within
    `align_deg`."""

    runways: tuple[Runway, ...] = ()
    half_width: float = 60.0    # [m]
    before: float = 100.0       # [m] line-up point ahead of the threshold
    align_deg: float = 30.0     # [deg]
    still_speed: float = 3.0    # [m/s]

    def runway_of(self, pos: np.ndarray, vel: np.ndarray) -> Runway | None:
        """The runway a ground track at (pos, vel) would depart from; the one whose threshold is nearest along
        the centreline when it stands on several; None when it is on none."""
        best, best_along = None, math.inf
        p, v = np.asarray(pos, float), np.asarray(vel, float)
        speed = float(np.hypot(v[0], v[1]))
        for rwy in self.runways:
            d = p - np.asarray(rwy.threshold, float)
            along, lateral = float(d @ rwy.direction), float(d @ rwy.right)
            if abs(lateral) > self.half_width or not -self.before <= along <= rwy.length:
                continue
            if speed > self.still_speed and float(v @ rwy.direction) < speed * math.cos(math.radians(self.align_deg)):
                continue
            if abs(along) < best_along:
                best, best_along = rwy, abs(along)
        return best

    def path(self, runway: Runway, pos: np.ndarray, vel: np.ndarray, category: int, t: np.ndarray) -> np.ndarray:
        """Predicted positions (T, 3) at times t [s from now]: roll from the current point and speed along the
        centreline, lift off ROTATION_S after Vr, accelerate to the climb speed and pull up at PULL_UP into the climb
        rate."""
        perf = _performance(category)
        t = np.asarray(t, float)
        d = runway.direction
        start = np.asarray(runway.threshold, float) + float((np.asarray(pos, float) - runway.threshold) @ d) * d
        v0, a = max(float(np.asarray(vel, float) @ d), 0.0), perf.takeoff_accel
        v_top = max(perf.climb_speed, v0)
        t_top = (v_top - v0) / a                       # accelerating until the climb speed
        s = np.where(t < t_top, v0 * t + 0.5 * a * t ** 2, v0 * t_top + 0.5 * a * t_top ** 2 + v_top * (t - t_top))
        tau = np.maximum(t - (max(perf.rotate_speed - v0, 0.0) / a + ROTATION_S), 0.0)   # since lift-off
        t_ramp = perf.climb_rate / PULL_UP                # the climb rate builds up at PULL_UP
        z = runway.elevation + np.where(tau < t_ramp, 0.5 * PULL_UP * tau ** 2,
                                        0.5 * perf.climb_rate * t_ramp + perf.climb_rate * (tau - t_ramp))
        out = start[None, :] + s[:, None] * d[None, :]
        out[:, 2] = z
        return out
