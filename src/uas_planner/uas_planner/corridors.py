"""Corridor decomposition of the coverage area (seed paper, Table 1: "decompose the known target coverage area
through reference orientation with defined width equal to sensor range; set corridors along the decomposed lines;
set waypoints at the end points of corridors").

Frame: the corridor frame (u, v) is ENU rotated by the orientation angle theta (CCW from east):
    u = x cos(theta) + y sin(theta)       (along the corridor axis)
    v = -x sin(theta) + y cos(theta)      (across corridors)
The free area is cut into strips v in [v0 + k w, v0 + (k+1) w] (w = sensor range).  Each connected piece of a strip
is a boustrophedon cell; where an obstacle cuts the piece's centre line, the piece is split between the centre-line
segments, so every corridor's centre line (its path, end points = waypoints) lies in the free area.  The strip
anchor v0 comes from the static area so that strips do not move when keep-out zones come and go.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
import shapely.ops
from shapely import affinity
from shapely.geometry import LineString, MultiPolygon, Polygon, box

Point2 = tuple[float, float]


@dataclass(frozen=True)
class Corridor:
    """One corridor: centre-line segment from `start` to `end` (ENU [m]), its strip polygon and strip index."""

    id: int
    strip: int
    u0: float                  # corridor-frame coordinate of `start` along the axis [m] (u0 <= u1)
    u1: float
    v: float                   # corridor-frame offset of the centre line [m]
    width: float               # [m] = sensor range
    orientation_deg: float
    polygon: Polygon | MultiPolygon = field(compare=False, repr=False)

    @property
    def axis(self) -> tuple[float, float]:
        t = math.radians(self.orientation_deg)
        return (math.cos(t), math.sin(t))

    def point_at(self, u: float) -> Point2:
        """ENU point of the centre line at axis coordinate u [m]."""
        c, s = self.axis
        return (u * c - self.v * s, u * s + self.v * c)

    @property
    def start(self) -> Point2:
        return self.point_at(self.u0)

    @property
    def end(self) -> Point2:
        return self.point_at(self.u1)

    @property
    def length(self) -> float:
        return self.u1 - self.u0

    def centerline(self) -> LineString:
        return LineString([self.start, self.end]) if self.length > 0 else LineString([self.start, self.start])


def to_uv(p: Point2, orientation_deg: float) -> Point2:
    """ENU (x, y) -> corridor frame (u, v)."""
    t = math.radians(orientation_deg)
    c, s = math.cos(t), math.sin(t)
    return (p[0] * c + p[1] * s, -p[0] * s + p[1] * c)


def strip_anchor(area: Polygon | MultiPolygon, orientation_deg: float) -> float:
    """Lowest v of the (static) area: the origin of the strip lattice."""
    return affinity.rotate(area, -orientation_deg, origin=(0.0, 0.0)).bounds[1]


def _polygons(geom) -> list[Polygon]:
    if geom.is_empty:
        return []
    if isinstance(geom, Polygon):
        return [geom]
    return [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon) and not g.is_empty]


def _segments(piece: Polygon, v: float, umin: float, umax: float) -> list[tuple[float, float]]:
    """Sorted (u_start, u_end) intervals where the line v = const lies in `piece` (rotated frame)."""
    inter = piece.intersection(LineString([(umin - 1.0, v), (umax + 1.0, v)]))
    segs = []
    for g in [inter] if inter.geom_type == "LineString" else getattr(inter, "geoms", []):
        if g.geom_type == "LineString" and g.length > 1e-7:
            xs = [c[0] for c in g.coords]
            segs.append((min(xs), max(xs)))
    segs.sort()
    merged: list[tuple[float, float]] = []
    for a, b in segs:
        if merged and a <= merged[-1][1] + 1e-7:
            merged[-1] = (merged[-1][0], max(b, merged[-1][1]))
        else:
            merged.append((a, b))
    return merged


def _split(piece: Polygon, v: float, segs: list[tuple[float, float]], umin: float, umax: float, lo: float,
           hi: float) -> list[tuple[float, float, float, Polygon | MultiPolygon]]:
    """Split `piece` between its centre-line segments at the middle of each gap: (u0, u1, v, part) per segment."""
    cuts = [umin - 1.0] + [0.5 * (segs[i][1] + segs[i + 1][0]) for i in range(len(segs) - 1)] + [umax + 1.0]
    return [(a, b, v, piece if len(segs) == 1 else piece.intersection(box(cuts[i], lo - 1.0, cuts[i + 1], hi + 1.0)))
            for i, (a, b) in enumerate(segs)]


def _line_through(piece: Polygon, v: float, umin: float, umax: float) -> tuple[float, list[tuple[float, float]]]:
    """Centre-line segments of `piece` at v, or (when v misses it) at a line through the piece itself."""
    segs = _segments(piece, v, umin, umax)
    if not segs:
        v = piece.representative_point().y
        segs = _segments(piece, v, umin, umax)
    return v, segs


def decompose(free: Polygon | MultiPolygon, width: float, orientation_deg: float,
              anchor: float | None = None, min_area: float = 1e-6, min_orphan: float | None = None,
              sliver: float | None = None) -> list[Corridor]:
    """Decompose `free` into corridors of `width` along `orientation_deg` (see module docstring).

    Parts of a strip piece that no centre-line segment sees (farther than width/2, e.g. beside an obstacle that
    covers only part of the strip) become corridors of their own, on a line through them, when their area is at
    least `min_orphan` [m^2] (default width^2 / 4; smaller corner slivers are left).  Returns corridors ordered by
    (strip, u) with ids 0..n-1.  Pieces whose area is below `min_area` [m^2] are dropped, and so are pieces thinner
    across the corridors than `sliver` [m] (default width / 100): a strip cut by an edge at nearly the corridor
    angle (a 30 deg rectangle decomposed at 29.9999 deg left a 3.5 m^2 wedge, 2000 m long, as an 11th corridor);
    such a sliver lies within `sliver` of the neighbouring corridor's swath.
    """
    if width <= 0.0 or not math.isfinite(width):
        raise ValueError(f"width: must be > 0, got {width}")
    if free.is_empty:
        return []
    min_orphan = 0.25 * width * width if min_orphan is None else min_orphan
    sliver = 0.01 * width if sliver is None else sliver
    rot = affinity.rotate(free, -orientation_deg, origin=(0.0, 0.0))
    umin, vmin, umax, vmax = rot.bounds
    v0 = vmin if anchor is None else anchor
    k_lo = math.floor((vmin - v0) / width + 1e-9)
    k_hi = math.ceil((vmax - v0) / width - 1e-9)
    raw: list[tuple[int, float, float, float, Polygon | MultiPolygon]] = []
    for k in range(k_lo, k_hi):
        lo, hi = v0 + k * width, v0 + (k + 1) * width
        strip = rot.intersection(box(umin - 1.0, lo, umax + 1.0, hi))
        for piece in _polygons(strip):
            if piece.area < min_area or piece.bounds[3] - piece.bounds[1] < sliver:
                continue
            vc, segs = _line_through(piece, 0.5 * (lo + hi), umin, umax)
            if not segs:
                continue
            parts = _split(piece, vc, segs, umin, umax, lo, hi)
            # seen ~ within w/2 of a segment (square caps: cheaper than disks, differs only in corner slivers)
            seen = shapely.union_all([box(a - 0.5 * width, lo - 1.0, b + 0.5 * width, hi + 1.0) for a, b in segs])
            orphans = [o for o in _polygons(piece.difference(seen)) if o.area >= min_orphan]
            if orphans:
                rest = shapely.union_all(orphans)
                parts = [(a, b, v, p.difference(rest)) for a, b, v, p in parts]
                for o in orphans:
                    vo, so = _line_through(o, o.representative_point().y, umin, umax)
                    parts += _split(o, vo, so, umin, umax, lo, hi) if so else []
            raw += [(k, *p) for p in parts]
    raw.sort(key=lambda r: (r[0], r[1]))
    out = []
    for i, (k, a, b, vc, part) in enumerate(raw):
        poly = affinity.rotate(part, orientation_deg, origin=(0.0, 0.0))
        out.append(Corridor(id=i, strip=k, u0=a, u1=b, v=vc, width=width, orientation_deg=orientation_deg,
                            polygon=shapely.make_valid(poly)))
    return out


def sweep_estimate(free: Polygon | MultiPolygon, width: float, orientation_deg: float) -> tuple[float, int]:
    """(total centre-line length [m], number of corridors) of the decomposition at `orientation_deg`, estimated from
    the strips' centre lines alone (one vectorised intersection, no splitting): what orientation choice needs."""
    rot = affinity.rotate(free, -orientation_deg, origin=(0.0, 0.0))
    umin, vmin, umax, vmax = rot.bounds
    n = max(1, math.ceil((vmax - vmin) / width - 1e-9))
    vs = vmin + (np.arange(n) + 0.5) * width
    lines = shapely.linestrings([[(umin - 1.0, v), (umax + 1.0, v)] for v in vs])
    # a centre line along a wall touches it: the pieces meeting there are one corridor (merged as decompose does)
    cuts = shapely.line_merge(shapely.intersection(rot, lines))
    length = float(shapely.length(cuts).sum())
    parts = shapely.get_num_geometries(cuts)
    return length, int(np.where(shapely.is_empty(cuts), 0, parts).sum())


def best_orientation(free: Polygon | MultiPolygon, width: float, turn_time: float, speed: float,
                     step_deg: float = 5.0, top: int = 4) -> float:
    """Orientation [deg, 0-180) minimising the sweep time length / speed + corridors * turn_time: every `step_deg`
    and along every boundary/obstacle edge longer than `width` (a rectangle's best axis is one of its edges); the
    `top` best by sweep_estimate are decided by decompose itself."""
    cands = set(np.arange(0.0, 180.0, step_deg).round(6))
    for g in _polygons(free):
        for ring in [g.exterior, *g.interiors]:
            xy = np.asarray(ring.coords)
            d = np.diff(xy, axis=0)
            for dx, dy in d[np.hypot(d[:, 0], d[:, 1]) > width]:
                cands.add(round(math.degrees(math.atan2(dy, dx)) % 180.0, 6))

    def estimate(th: float) -> float:
        length, n = sweep_estimate(free, width, th)
        return length / speed + n * turn_time

    def exact(th: float) -> float:
        cs = decompose(free, width, th)
        return sum(c.length for c in cs) / speed + len(cs) * turn_time

    # the estimate misses the corridors decompose adds for parts no centre line sees (slanted walls): the best few
    # estimates are ranked by the real decomposition (concave airport of the benchmark: 26 estimated, 37 real)
    return min(sorted(sorted(cands), key=estimate)[:top], key=exact)


STRIP_BASE = 100_000   # strip index offset per cell: strips of different cells never share an index


@dataclass(frozen=True)
class Cell:
    """A boustrophedon cell of the static free area with its own corridor orientation and strip anchor."""

    polygon: Polygon | MultiPolygon
    orientation_deg: float
    anchor: float


def _sweep_cost(free, width: float, turn_time: float, speed: float) -> tuple[float, float]:
    th = best_orientation(free, width, turn_time, speed)
    length, n = sweep_estimate(free, width, th)
    return length / speed + n * turn_time, th


def _cuts(free: Polygon | MultiPolygon) -> list[LineString]:
    """Candidate cell boundaries: lines through each reflex vertex of the outer boundary along its two edges (holes
    only split strips: decompose handles them, and a round building's many vertices would make it slow)."""
    out = []
    span = 4.0 * math.dist(free.bounds[:2], free.bounds[2:]) + 1.0
    for g in _polygons(free):
        g = shapely.geometry.polygon.orient(g, 1.0)
        xy = np.asarray(g.exterior.coords)[:-1]
        prev, nxt = np.roll(xy, 1, axis=0), np.roll(xy, -1, axis=0)
        d1, d2 = xy - prev, nxt - xy
        reflex = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0] < 0.0
        for p, a, b in zip(xy[reflex], d1[reflex], d2[reflex], strict=True):
            for d in (a, b):
                u = d / max(float(np.hypot(*d)), 1e-12)
                out.append(LineString([tuple(p - span * u), tuple(p + span * u)]))
    return out


def cells(free: Polygon | MultiPolygon, width: float, turn_time: float, speed: float, gain: float = 0.03,
          depth: int = 3) -> list[Cell]:
    """Boustrophedon cells with a per-cell orientation, where one orientation is poor: the area is cut along a line
    through a reflex vertex (along one of its edges) when the parts, each swept at its own best orientation, take
    less than (1 - gain) of the whole at its best (sweep_estimate + turn_time per corridor, + one turn per extra
    cell); the parts are cut again, `depth` levels at most.  One cell = the whole area at best_orientation."""
    whole, th = _sweep_cost(free, width, turn_time, speed)
    best: tuple[float, list] | None = None
    if depth > 0:
        for cut in _cuts(free):
            parts = [p for p in _polygons(shapely.ops.split(free, cut)) if p.area > width * width] \
                if free.geom_type == "Polygon" else []
            if len(parts) < 2:
                continue
            total = sum(_sweep_cost(p, width, turn_time, speed)[0] for p in parts) + (len(parts) - 1) * turn_time
            if total < (1.0 - gain) * whole and (best is None or total < best[0]):
                best = (total, parts)
    if best is None:
        return [Cell(free, th, strip_anchor(free, th))]
    return [c for p in best[1] for c in cells(p, width, turn_time, speed, gain, depth - 1)]


def decompose_cells(free: Polygon | MultiPolygon, cell_list: list[Cell], width: float) -> list[Corridor]:
    """Corridors of `free` (the static area, or it minus keep-out) cell by cell, each at its cell's orientation and
    anchor; strips are numbered cell * STRIP_BASE + k, ids 0..n-1 in (cell, strip, u) order."""
    out: list[Corridor] = []
    for i, cell in enumerate(cell_list):
        part = free.intersection(cell.polygon) if len(cell_list) > 1 else free
        for c in decompose(part, width, cell.orientation_deg, anchor=cell.anchor):
            out.append(Corridor(len(out), i * STRIP_BASE + c.strip, c.u0, c.u1, c.v, c.width, c.orientation_deg,
                                c.polygon))
    return out
