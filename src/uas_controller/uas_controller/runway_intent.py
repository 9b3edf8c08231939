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

from dataclasses import dataclass

import numpy as np

from uas_sim.traffic.flights import Runway
from uas_sim.traffic.prediction import departure_path, runway_under


@dataclass(frozen=True)
class DepartureIntent:
    """Runways (uas_sim.traffic.flights.Runway: threshold, course, length) and when a ground track counts as on
    one: within `half_width` of the centreline (runway half width + ADS-B position error), from `before` ahead
    of the threshold to the runway end, and, when moving faster than `still_speed`, along the course within
    `align_deg`. The model is the shared aircraft prediction's (uas_sim.traffic.prediction)."""

    runways: tuple[Runway, ...] = ()
    half_width: float = 60.0    # [m]
    before: float = 100.0       # [m] line-up point ahead of the threshold
    align_deg: float = 30.0     # [deg]
    still_speed: float = 3.0    # [m/s]

    def runway_of(self, pos: np.ndarray, vel: np.ndarray) -> Runway | None:
        """The runway a ground track at (pos, vel) would depart from (prediction.runway_under); None when none."""
        return runway_under(self.runways, pos, vel, self.half_width, self.before, self.align_deg, self.still_speed)

    def path(self, runway: Runway, pos: np.ndarray, vel: np.ndarray, category: int, t: np.ndarray) -> np.ndarray:
        """Predicted positions (T, 3) at times t [s from now] (prediction.departure_path)."""
        return departure_path(runway, pos, vel, category, t)
