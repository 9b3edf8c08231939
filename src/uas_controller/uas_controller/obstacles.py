"""Static obstacles O of the seed paper (control towers, hangars) as vertical prisms.

A prism is a simple polygon footprint (ENU x/y, metres, counter- or clockwise) extruded from ``z_min`` to
``z_max``. The potential needs only two queries: "is x inside O" and "the nearest point of O to x", from which the
distance δ and its gradient (x − nearest)/δ follow.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely


@dataclass(frozen=True, eq=False)
class Prism:
    """Vertical prism: polygon ``footprint`` (K×2, m, ENU) between heights ``z_min`` < ``z_max`` (m)."""

    footprint: np.ndarray
    z_min: float
    z_max: float
    name: str = ""

    def __post_init__(self) -> None:
        pts = np.asarray(self.footprint, dtype=float)
        label = f"obstacle{'.' + self.name if self.name else ''}"
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 3 or not np.all(np.isfinite(pts)):
            raise ValueError(f"{label}.footprint: must be K>=3 finite (x, y) vertices, got shape {pts.shape}")
        if not (np.isfinite(self.z_min) and np.isfinite(self.z_max)) or self.z_max <= self.z_min:
            raise ValueError(f"{label}.z_max: must be > z_min ({self.z_min}), got {self.z_max}")
        polygon = shapely.Polygon(pts)
        if not polygon.is_valid or polygon.area <= 0.0:
            raise ValueError(f"{label}.footprint: must be a simple polygon with positive area")
        object.__setattr__(self, "footprint", pts)
        object.__setattr__(self, "_polygon", polygon)
        shapely.prepare(polygon)
        # Edge segments a→b of the closed ring, for vectorised nearest-point queries.
        object.__setattr__(self, "_a", pts)
        object.__setattr__(self, "_ab", np.roll(pts, -1, axis=0) - pts)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], name: str = "") -> Prism:
        """From ``{name, footprint: [[x, y], ...], height}`` (the launcher's ``obstacles_yaml``: a prism from the
        ground) or ``{footprint, z_min, z_max}``; other keys (e.g. ``kind``) are ignored."""
        label = f"obstacle.{data.get('name', name) if isinstance(data, Mapping) else name}"
        if not isinstance(data, Mapping) or "footprint" not in data or not ({"height", "z_max"} & set(data)):
            raise ValueError(f"{label}: must be a mapping with footprint and height (or z_max)")
        try:
            footprint = np.asarray(data["footprint"], dtype=float)
            top = float(data["z_max"] if "z_max" in data else data["height"])
            bottom = float(data.get("z_min", 0.0))
        except (TypeError, ValueError):
            raise ValueError(f"{label}: footprint, height, z_min and z_max must be numbers") from None
        return cls(footprint, bottom, top, name=str(data.get("name", name)))

    def contains(self, x: np.ndarray) -> bool:
        """True if x (3,) is inside or on the prism."""
        return bool(self.z_min <= x[2] <= self.z_max and shapely.intersects_xy(self._polygon, x[0], x[1]))

    def nearest_point(self, x: np.ndarray) -> np.ndarray:
        """Nearest point of the (closed) prism to x (3,); equals x when x is inside."""
        inside_xy = bool(shapely.intersects_xy(self._polygon, x[0], x[1]))
        z = min(max(x[2], self.z_min), self.z_max)
        if inside_xy:
            return np.array([x[0], x[1], z])
        rel = x[:2] - self._a
        t = np.clip(np.einsum("ij,ij->i", rel, self._ab) / np.einsum("ij,ij->i", self._ab, self._ab), 0.0, 1.0)
        candidates = self._a + t[:, None] * self._ab
        k = int(np.argmin(np.einsum("ij,ij->i", candidates - x[:2], candidates - x[:2])))
        return np.array([candidates[k, 0], candidates[k, 1], z])


def load_obstacles(items: Sequence[Mapping[str, Any]]) -> tuple[Prism, ...]:
    """Prisms from a YAML list; each entry is validated and errors name the entry."""
    return tuple(Prism.from_dict(item, name=str(i)) for i, item in enumerate(items))
