"""Transit routes around static obstacles: shortest path on a visibility graph.

Corridor centre lines never enter an obstacle (corridors.py), but the straight transit from where an agent is to
its next corridor end may cross a hangar.  A path through a building would drag the agent's moving target point
into it, where the potential-field controller can be trapped in a local minimum (seed: "input from the high-level
heuristic to keep the UAS agents near only desired local minima").  So transits go around: nodes are the vertices
of the obstacles inflated by `margin` (mitred), an edge is any segment that does not enter an obstacle's interior,
Dijkstra gives the shortest route.  Only static obstacles; keep-out zones around aircraft are cut from the map and
the reach layer guards against the aircraft themselves.
"""

from __future__ import annotations

import heapq
import math

import shapely
from shapely.geometry import LineString, Polygon

Point2 = tuple[float, float]


class Router:
    def __init__(self, obstacles: list[Polygon], margin: float) -> None:
        self.blocked = shapely.union_all([o.buffer(-1e-6) for o in obstacles]) if obstacles else Polygon()
        shapely.prepare(self.blocked)
        inflated = shapely.union_all([o.buffer(margin, join_style="mitre") for o in obstacles]) if obstacles \
            else Polygon()
        parts = getattr(inflated, "geoms", [inflated])
        self.nodes: list[Point2] = [tuple(c) for g in parts if not g.is_empty for c in g.exterior.coords[:-1]]
        self.nodes = [n for n in self.nodes if not self.blocked.contains(shapely.Point(n))]
        self._edges = {i: [(j, math.dist(a, b)) for j, b in enumerate(self.nodes) if j != i and self.visible(a, b)]
                       for i, a in enumerate(self.nodes)}

    def visible(self, a: Point2, b: Point2) -> bool:
        """True when the segment a-b does not enter any obstacle's interior."""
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
