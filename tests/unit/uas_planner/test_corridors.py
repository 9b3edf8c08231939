"""Corridor decomposition: coverage of the free area, no obstacle entered, width, rotation invariance."""

import math

import pytest
import shapely
from shapely import affinity
from shapely.geometry import Polygon

from uas_planner.config import CoverageArea
from uas_planner.corridors import (
    best_orientation,
    cells,
    decompose,
    decompose_cells,
    strip_anchor,
    sweep_estimate,
    to_uv,
)

W = 20.0
RECT = CoverageArea(((0, 0), (400, 0), (400, 200), (0, 200)))
L_SHAPE = CoverageArea(((0, 0), (300, 0), (300, 100), (120, 100), (120, 260), (0, 260)))
HOLES = CoverageArea(((0, 0), (500, 0), (520, 300), (250, 380), (-20, 300)),
                     (((60, 60), (140, 60), (140, 110), (60, 110)),            # hangar
                      ((250, 150), (270, 150), (270, 170), (250, 170)),        # tower (smaller than w)
                      ((330, 80), (420, 120), (400, 220), (310, 180)),         # rotated hangar
                      ((150, 250), (260, 240), (250, 300))))                   # triangle
SHAPES = {"rect": RECT, "L": L_SHAPE, "holes": HOLES}


@pytest.mark.parametrize("angle", [0.0, 90.0, 37.0])
@pytest.mark.parametrize("name", list(SHAPES))
def test_corridors_tile_free_area_and_avoid_obstacles(name, angle):
    area = SHAPES[name]
    free = area.free()
    cs = decompose(free, W, angle)
    union = shapely.union_all([c.polygon for c in cs], grid_size=1e-6)   # (GEOS 3.14 cascaded union drops pieces)
    assert union.area >= 0.995 * free.area
    assert union.difference(free).area <= 1e-6 * free.area              # never outside the free area
    assert sum(c.polygon.area for c in cs) == pytest.approx(union.area, rel=1e-6)   # no overlaps
    obstacles = [Polygon(o).buffer(-1e-6) for o in area.obstacles]   # interiors: running along a wall is fine
    for c in cs:
        line = c.centerline()
        assert free.buffer(1e-6).covers(line), f"corridor {c.id} leaves the free area"
        assert all(line.intersection(o).length <= 1e-6 for o in obstacles), f"corridor {c.id} crosses an obstacle"
        assert c.width == W and c.orientation_deg == angle
        _, vmin, _, vmax = affinity.rotate(c.polygon, -angle, origin=(0, 0)).bounds
        assert vmax - vmin <= W + 1e-6                                  # a corridor is one strip wide
        assert c.u0 <= c.u1
    assert [c.id for c in cs] == list(range(len(cs)))
    seen = shapely.union_all([c.centerline().buffer(0.5 * W) for c in cs], grid_size=1e-6)
    unseen = free.difference(seen)                                   # a patrol sees all but corner slivers:
    assert unseen.area <= 0.01 * free.area
    assert all(g.area < 0.5 * W * W for g in getattr(unseen, "geoms", [unseen]))    # thin slivers only


def test_rectangle_strip_count_and_lengths():
    cs = decompose(RECT.free(), W, 0.0)
    assert len(cs) == math.ceil(200 / W)
    assert all(c.length == pytest.approx(400.0) for c in cs)
    cs90 = decompose(RECT.free(), W, 90.0)
    assert len(cs90) == math.ceil(400 / W)
    assert all(c.length == pytest.approx(200.0) for c in cs90)


def test_rotation_invariance():
    """Rotating the area and the orientation together rotates the corridors (same count, lengths, areas).

    The strip lattice is shifted so that no centre line runs exactly along an obstacle wall (there, round-off
    decides either way, both valid)."""
    free = HOLES.free()
    anchor = strip_anchor(free, 0.0) - 3.3
    base = decompose(free, W, 0.0, anchor=anchor)
    rot = decompose(affinity.rotate(free, 37.0, origin=(0, 0)), W, 37.0, anchor=anchor)
    assert len(rot) == len(base)
    for a, b in zip(base, rot, strict=True):
        assert b.length == pytest.approx(a.length, abs=1e-6)
        assert b.polygon.area == pytest.approx(a.polygon.area, rel=1e-6, abs=1e-6)
        ex, ey = affinity.rotate(shapely.Point(a.start), 37.0, origin=(0, 0)).coords[0]
        assert math.dist((ex, ey), b.start) < 1e-6


def test_obstacle_splits_strips_it_cuts():
    area = CoverageArea(((0, 0), (300, 0), (300, 100), (0, 100)), (((100, 25), (200, 25), (200, 75), (100, 75)),))
    cs = decompose(area.free(), W, 0.0)
    by_strip = {}
    for c in cs:
        by_strip.setdefault(c.strip, []).append(c)
    main = {k: [c for c in v if abs(c.v - (20 * k + 10)) < 1e-9] for k, v in by_strip.items()}
    assert sorted(k for k, v in main.items() if len(v) == 2) == [1, 2, 3]   # centre lines 30, 50, 70 are cut
    for k in (1, 2, 3):
        left, right = sorted(main[k], key=lambda c: c.u0)
        assert left.u1 == pytest.approx(100.0) and right.u0 == pytest.approx(200.0)
    # the 5 m slivers beside the obstacle in strips 1 and 3 are out of sight of those centre lines: own corridors
    for k, (vlo, vhi) in ((1, (20, 25)), (3, (75, 80))):
        (sliver,) = [c for c in by_strip[k] if c not in main[k]]
        assert vlo < sliver.v < vhi and 100.0 <= sliver.u0 < sliver.u1 <= 200.0 and sliver.length > 60.0
    assert len(by_strip[2]) == 2


def test_anchor_keeps_strip_lattice_when_area_shrinks():
    free = RECT.free()
    anchor = strip_anchor(free, 37.0)
    keep_out = shapely.Point(200, 100).buffer(60)
    cs = decompose(free.difference(keep_out), W, 37.0, anchor=anchor)
    for c in cs:
        frac = ((c.v - anchor) / W) % 1.0
        if abs(frac - 0.5) > 1e-6:                   # only fallback centre lines may sit off the strip middle
            assert c.polygon.area < W * W
        assert keep_out.intersection(c.centerline()).length <= 1e-6


def test_to_uv_roundtrip():
    cs = decompose(RECT.free(), W, 37.0)
    c = cs[3]
    u, v = to_uv(c.point_at(12.5), 37.0)
    assert u == pytest.approx(12.5) and v == pytest.approx(c.v)


@pytest.mark.parametrize("angle", [30.0, 30.0000001, 29.9999, 29.99])
def test_a_sliver_from_a_nearly_parallel_edge_is_no_corridor(angle):
    th = math.radians(30.0)
    ring = [(x * math.cos(th) - y * math.sin(th), x * math.sin(th) + y * math.cos(th))
            for x, y in [(0, 0), (2000, 0), (2000, 1000), (0, 1000)]]
    cs = decompose(Polygon(ring), 100.0, angle)
    assert len(cs) == 10 and min(c.length for c in cs) > 1990.0


def test_best_orientation_follows_the_long_axis_and_the_runway():
    th = math.radians(30.0)
    ring = [(x * math.cos(th) - y * math.sin(th), x * math.sin(th) + y * math.cos(th))
            for x, y in [(0, 0), (2000, 0), (2000, 1000), (0, 1000)]]
    assert best_orientation(Polygon(ring), 100.0, 20.0, 10.0) == pytest.approx(30.0, abs=1e-6)
    # a runway hole at 103 deg in a square: no angle on a 1 deg lattice sweeps 1 % faster than the chosen one
    # (candidates: every 5 deg and the edge directions)
    runway = affinity.rotate(shapely.box(300, 1450, 2700, 1550), 103.0, origin=(1500, 1500))
    area = shapely.box(0, 0, 3000, 3000).difference(runway)

    def cost(th):
        length, n = sweep_estimate(area, 100.0, th)
        return length / 10.0 + 20.0 * n

    best = best_orientation(area, 100.0, 20.0, 10.0)
    assert cost(best) <= 1.01 * min(cost(float(th)) for th in range(180))
    assert cost(best) < cost(13.0)                 # across the runway every strip it crosses is cut in two


def test_cells_get_their_own_orientation_where_one_is_poor():
    # two long thin arms at right angles: at any single angle one arm is swept across, in many short corridors
    ell = Polygon([(0, 0), (3000, 0), (3000, 300), (300, 300), (300, 3000), (0, 3000)])
    cl = cells(ell, 100.0, 20.0, 10.0)
    assert len(cl) == 2 and sorted(round(c.orientation_deg) % 180 for c in cl) == [0, 90]
    cs = decompose_cells(ell, cl, 100.0)
    assert len(cs) == 6 and len({c.strip for c in cs}) == 6
    assert shapely.union_all([c.polygon for c in cs], grid_size=1e-6).symmetric_difference(ell).area < 1e-3
    # a rectangle (one orientation is good) stays one cell
    assert len(cells(shapely.box(0, 0, 2000, 1000), 100.0, 20.0, 10.0)) == 1
