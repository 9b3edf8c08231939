"""Keep-out zones around piloted aircraft (seed: "piloted aircraft taking off and landing are modeled as moving
obstacles ... after each time step, target coverage area changes reflecting new obstacle information").

Each track is predicted at constant velocity over a horizon T.  The samples whose altitude lies within the vertical
keep-out half-height h of the patrol altitude band make up the keep-out volume's footprint: the predicted path
buffered by the horizontal radius R plus `sigma_scale` position sigmas.  That footprint is subtracted from the
coverage area before decomposition.  Defaults R = 610 m, h = 76 m are the "well clear" thresholds (DESIGN.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString, Point


@dataclass(frozen=True)
class Track:
    """A piloted-aircraft track: position [m, ENU], velocity [m/s, ENU], 1-sigma horizontal position error [m]."""

    id: str
    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    position_sigma: float = 0.0

    def is_finite(self) -> bool:
        return all(math.isfinite(c) for c in (*self.position, *self.velocity, self.position_sigma))


def predicted_path(track: Track, horizon: float, dt: float) -> np.ndarray:
    """(n, 3) constant-velocity predictions at t = 0, dt, ..., horizon [m]."""
    ts = np.append(np.arange(0.0, horizon, dt), horizon)
    return np.asarray(track.position)[None, :] + ts[:, None] * np.asarray(track.velocity)[None, :]


def keepout_region(tracks: list[Track], horizon: float, dt: float, radius: float, vertical: float,
                   z_band: tuple[float, float], sigma_scale: float = 3.0):
    """Union of the keep-out footprints (shapely geometry, possibly empty) of all finite tracks.

    z_band = (z_min, z_max) of the patrol altitudes [m]; only predicted samples with z in
    [z_min - vertical, z_max + vertical] count.  Consecutive relevant samples are joined into path pieces.
    """
    parts = []
    for tr in tracks:
        if not tr.is_finite():
            continue
        pts = predicted_path(tr, horizon, dt)
        near = (pts[:, 2] >= z_band[0] - vertical) & (pts[:, 2] <= z_band[1] + vertical)
        near[1:] |= near[:-1].copy()      # widen each run by one sample either side: the band may be entered
        near[:-1] |= near[1:].copy()      # between samples, so stay conservative
        r = radius + sigma_scale * max(0.0, tr.position_sigma)
        start = None
        for i in range(len(pts) + 1):
            inside = i < len(pts) and near[i]
            if inside and start is None:
                start = i
            elif not inside and start is not None:
                seg = pts[start:i, :2]
                geom = Point(seg[0]) if len(seg) == 1 else LineString(seg)
                parts.append(geom.buffer(r, quad_segs=8))
                start = None
    if not parts:
        return shapely.Polygon()
    return shapely.union_all(parts)
