"""Transit routes inside the free space: shortest paths around obstacles and concave boundaries.

Corridor centre lines never enter an obstacle (corridors.py), but the straight transit from where an agent is to
its next corridor end may cross a hangar or, in a concave area, leave the area.  A path through a building would
drag the agent's moving target point into it, where the potential-field controller can be trapped in a local
minimum (seed: "input from the high-level heuristic to keep the UAS agents near only desired local minima"); a
path outside the area leaves the airspace the user gave.  So transits go around: nodes are the vertices of the
obstacles inflated by `margin` and of the boundary shrunk by `margin` (mitred), an edge is any segment that enters
neither an obstacle's interior nor the outside of the boundary, Dijkstra gives the shortest route.  Only static
geometry; keep-out zones around aircraft are cut from the map and the reach layer guards against the aircraft.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from shapely.geometry import LineString, Polygon
from shapely.geometry.polygon import orient

Point2 = tuple[float, float]

_EPS = 1e-6   # [m] interiors are shrunk by this, so paths may touch walls and the boundary (corridor ends lie there)


def _rings(geom) -> list:
    return [g for g in getattr(geom, "geoms", [geom]) if isinstance(g, Polygon) and not g.is_empty]


def _reflex(poly: Polygon) -> list[Point2]:
    """Reflex vertices of the exterior ring: the only boundary vertices a shortest path inside it can bend at."""
    ring = np.array(orient(poly, 1.0).exterior.coords[:-1])
    prev, nxt = np.roll(ring, 1, axis=0), np.roll(ring, -1, axis=0)
    d1, d2 = ring - prev, nxt - ring
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    return [tuple(map(float, p)) for p in ring[cross < 0.0]]


class Router:
    """Shortest transit routes among `obstacles` (and inside `boundary` when given), at least `margin` off walls
    where the route turns."""

    def __init__(self, obstacles: list[Polygon], margin: float, boundary: Polygon | None = None) -> None:
        blocked = [o.buffer(-_EPS) for o in obstacles]
        inflated = [o.buffer(margin, join_style="mitre") for o in obstacles]
        nodes: list[Point2] = []
        if boundary is not None:
            outside = shapely.box(*boundary.buffer(10.0 * margin + 1.0).bounds).difference(boundary)
            blocked.append(outside.buffer(-_EPS))
            for g in _rings(boundary.buffer(-margin, join_style="mitre")):
                nodes += _reflex(g)
        self.blocked = shapely.union_all(blocked) if blocked else Polygon()
        shapely.prepare(self.blocked)
        # a convex area without obstacles: every straight segment between its points stays inside
        self.convex = not obstacles and (boundary is None or
                                         boundary.convex_hull.area - boundary.area <= 1e-9 * boundary.area)
        for g in _rings(shapely.union_all(inflated)) if inflated else []:
            nodes += [tuple(c) for c in g.exterior.coords[:-1]]
        self.nodes = [n for n in nodes if not self.blocked.intersects(shapely.Point(n))]
        self._edges = {i: [(j, math.dist(a, b)) for j, b in enumerate(self.nodes) if j != i and self.visible(a, b)]
                       for i, a in enumerate(self.nodes)}

    def visible(self, a: Point2, b: Point2) -> bool:
        """True when the segment a-b enters no obstacle's interior and does not leave the boundary."""
        return self.blocked.is_empty or not self.blocked.intersects(LineString([a, b]))

    def route(self, a: Point2, b: Point2) -> tuple[Point2, ...]:
        """Via points (excluding a and b) of the shortest path from a to b; () when the straight line is free or
        no route exists (the straight line is then the best we can give)."""
        if self.visible(a, b):
            return ()
        n = len(self.nodes)
        goal = n + 1
        dist = {n: 0.0}
        prev: dict[int, int] = {}
        heap = [(0.0, n)]
        while heap:
            d, i = heapq.heappop(heap)
            if i == goal:
                break
            if d > dist.get(i, math.inf):
                continue
            here = a if i == n else self.nodes[i]
            nbrs = [(j, math.dist(here, self.nodes[j])) for j in range(len(self.nodes))
                    if self.visible(here, self.nodes[j])] if i == n else list(self._edges[i])
            if i != n and self.visible(here, b):
                nbrs.append((goal, math.dist(here, b)))
            for j, w in nbrs:
                if d + w < dist.get(j, math.inf):
                    dist[j], prev[j] = d + w, i
                    heapq.heappush(heap, (d + w, j))
        if goal not in prev:
            return ()
        path, i = [], prev[goal]
        while i != n:
            path.append(self.nodes[i])
            i = prev[i]
        return tuple(reversed(path))

    def distances(self, points: list[Point2]) -> np.ndarray:
        """(len(points), len(points)) shortest-path lengths [m] between the points inside the free space (inf when
        unreachable): one visibility graph over points + route nodes, all segments tested at once."""
        pts = np.array(list(points) + self.nodes, dtype=float).reshape(-1, 2)
        k, m = len(pts), len(points)
        i, j = np.triu_indices(k, 1)
        lengths = np.hypot(*(pts[j] - pts[i]).T)
        if not self.convex and i.size:
            segs = shapely.linestrings(np.stack([pts[i], pts[j]], axis=1))
            ok = ~shapely.intersects(self.blocked, segs)
            i, j, lengths = i[ok], j[ok], lengths[ok]
        g = csr_matrix((np.maximum(lengths, 1e-9), (i, j)), shape=(k, k))
        return dijkstra(g, directed=False, indices=np.arange(m))[:, :m]
