"""Strategic deconfliction: where piloted aircraft are forecast to be over the next minutes (issue #17; the seed's
"dynamic obstacles update the coverage area"; docs/planner.md, "Seam").

Rebuilt each planning cycle from the tracks by the shared aircraft prediction (``uas_sim.traffic.prediction.intended``:
the sound turn-limited set ∩ the tube of each track's intent — take-off and climb-out from a runway, final approach
on the glide path, straight flight), sampled in slices of ``dt`` over ``horizon``. Each slice is grown by the
protected radius (horizontally) and half-height (vertically) the planner keeps agents out of. Two queries make the
whole interface to the planner:

* ``conflict_free(region, band, t0, t1)``: no slice overlapping [t0, t1] whose altitude interval (grown) meets the
  band [z_lo, z_hi] touches the region (shapely geometry, ENU metres);
* ``clear_from(region, band, t0)``: the earliest time ≥ t0 from which the region stays clear until the end of the
  horizon (``inf`` if never within it).

A forecast is not a proof: the agents' probe and the reach layer stay the tactical and formal layers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from uas_sim.traffic.flights import Runway
from uas_sim.traffic.prediction import IntentConfig, TrackState, intended


@dataclass(frozen=True)
class ForecastTrack:
    """A track as the planner holds it: id, and the prediction's view (estimate, hard bounds, category, ground)."""

    id: str
    state: TrackState


@dataclass(frozen=True)
class Slice:
    """Forecast occupancy of one aircraft over [t0, t1]: footprint (grown by the protected radius) and altitudes
    (grown by the protected half-height); the intent's name for the markers."""

    track_id: str
    t0: float
    t1: float
    footprint: BaseGeometry
    z_lo: float
    z_hi: float
    intent: str


class TrafficForecast:
    """The forecast of one traffic picture (module docstring). ``stamp`` [s]: the time the tracks refer to."""

    def __init__(self, tracks: list[ForecastTrack], stamp: float, now: float, horizon: float, dt: float,
                 radius: float, vertical: float, runways: tuple[Runway, ...] = (),
                 intent: IntentConfig | None = None) -> None:
        self.stamp, self.now, self.horizon = stamp, now, horizon
        self.end = now + horizon
        edges = np.append(np.arange(now, self.end, dt), self.end)
        times = np.stack([edges[:-1], edges[1:]], axis=1)
        self.slices: list[Slice] = []
        self.intents: dict[str, str] = {}
        for tr in tracks:
            sets, name = intended(tr.state, times, runways, cfg=intent or IntentConfig(), ds=min(1.0, dt))
            self.intents[tr.id] = name
            for st in sets:
                if len(st.polygon) == 0:
                    continue
                poly = shapely.convex_hull(shapely.MultiPoint(st.polygon))
                self.slices.append(Slice(tr.id, st.t0, st.t1, poly.buffer(radius, quad_segs=4),
                                         st.z_lo - vertical, st.z_hi + vertical, name))
        self._bounds = np.array([s.footprint.bounds for s in self.slices]).reshape(-1, 4)
        self._t = np.array([(s.t0, s.t1, s.z_lo, s.z_hi) for s in self.slices]).reshape(-1, 4)

    def _hits(self, region: BaseGeometry, band: tuple[float, float], t0: float, t1: float) -> np.ndarray:
        """Indices of the slices in conflict with the region and band over [t0, t1]."""
        if not self.slices or region.is_empty:
            return np.zeros(0, int)
        x0, y0, x1, y1 = region.bounds
        b, t = self._bounds, self._t
        cand = np.flatnonzero((b[:, 0] <= x1) & (b[:, 2] >= x0) & (b[:, 1] <= y1) & (b[:, 3] >= y0)
                              & (t[:, 0] <= t1) & (t[:, 1] > t0) & (t[:, 2] <= band[1]) & (t[:, 3] >= band[0]))
        return np.array([k for k in cand if self.slices[k].footprint.intersects(region)], int)

    def conflict_free(self, region: BaseGeometry, band: tuple[float, float], t0: float, t1: float) -> bool:
        """No forecast aircraft in the region and altitude band over [t0, t1] (beyond the horizon: unknown, so
        only the part inside it is judged)."""
        return self._hits(region, band, t0, min(t1, self.end)).size == 0

    def clear_from(self, region: BaseGeometry, band: tuple[float, float], t0: float) -> float:
        """The earliest time ≥ t0 from which the region stays clear over the rest of the horizon; inf if the last
        slice is in conflict."""
        hits = self._hits(region, band, t0, self.end)
        if hits.size == 0:
            return t0
        last = float(self._t[hits, 1].max())
        return math.inf if last >= self.end - 1e-9 else last

    def footprint(self, band: tuple[float, float], t0: float, t1: float) -> BaseGeometry:
        """Union of the slices over [t0, t1] that meet the band (for markers and the corridor map)."""
        parts = [s.footprint for s in self.slices if s.t0 <= t1 and s.t1 >= t0 and s.z_lo <= band[1]
                 and s.z_hi >= band[0]]
        return shapely.union_all(parts) if parts else shapely.Polygon()
