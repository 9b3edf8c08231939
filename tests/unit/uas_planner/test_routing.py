"""Transit routes around static obstacles: never through an obstacle, straight when free, shortest."""

import itertools
import math
import random

import pytest
import shapely
from shapely.geometry import LineString

from uas_planner.config import CoverageArea, PlannerConfig
from uas_planner.planner import AgentObservation, Planner
from uas_planner.routing import Router

HANGARS = [shapely.box(100, 40, 200, 160), shapely.box(260, 0, 300, 120),
           shapely.Polygon([(320, 150), (400, 170), (380, 240)])]


def _length(a, vias, b):
    pts = [a, *vias, b]
    return sum(math.dist(p, q) for p, q in itertools.pairwise(pts))


def test_routes_avoid_obstacles_and_are_straight_when_free():
    r = Router(HANGARS, margin=5.0)
    interiors = shapely.union_all([h.buffer(-1e-6) for h in HANGARS])
    rng = random.Random(2)
    for _ in range(40):
        a = (rng.uniform(0, 450), rng.uniform(0, 260))
        b = (rng.uniform(0, 450), rng.uniform(0, 260))
        if interiors.contains(shapely.Point(a)) or interiors.contains(shapely.Point(b)):
            continue
        vias = r.route(a, b)
        line = LineString([a, *vias, b])
        assert not line.intersects(interiors)
        if not LineString([a, b]).intersects(interiors):
            assert vias == ()
    # around the first hangar: the route goes round a corner at the margin, about the shortest way
    vias = r.route((150, 20), (150, 180))
    assert len(vias) == 2 and all(min(abs(v[0] - 95), abs(v[0] - 205)) < 1e-6 for v in vias)
    assert _length((150, 20), vias, (150, 180)) == pytest.approx(2 * math.hypot(55, 15) + 130, rel=1e-6)


def test_planner_paths_do_not_cross_obstacles():
    """With the area south of a wide hangar already covered, the agent's next corridors are beside or north of the
    hangar: the straight transits would cut through it, the published path goes around (transit legs, id -1)."""
    area = CoverageArea(((0, 0), (300, 0), (300, 200), (0, 200)), (((20, 60), (280, 60), (280, 120), (20, 120)),))
    cfg = PlannerConfig(sensor_range=20.0, orientation_deg=0.0, tasks_per_agent=3, refresh_time=1000.0)
    p = Planner(cfg, cfg.mission(area), 0.0)
    for y in (10.0, 30.0, 50.0):
        p.grid.sweep(99, (0.0, y), (300.0, y), 0.0, 10.0)
    p.observe(AgentObservation(0, (150.0, 40.0, 30.0), 1.0))
    asg = p.step(1.0).assignments[0]
    hangar = shapely.Polygon(area.obstacles[0]).buffer(-1e-6)
    pts = [(150.0, 40.0)] + [(w.x, w.y) for w in asg.waypoints]
    assert not LineString(pts).intersects(hangar)
    first_entry = next(i for i, w in enumerate(asg.waypoints) if w.corridor_id >= 0) - 1
    assert LineString([(150.0, 40.0), pts[first_entry + 1]]).intersects(hangar)     # straight would cross
    assert all(w.corridor_id == -1 for w in asg.waypoints[:first_entry + 1])


def test_routes_stay_inside_a_concave_boundary():
    ell = shapely.Polygon([(0, 0), (2000, 0), (2000, 800), (800, 800), (800, 1800), (0, 1800)])
    r = Router([], 5.0, ell)
    a, b = (1900.0, 700.0), (700.0, 1700.0)          # the straight line cuts the missing quadrant
    vias = r.route(a, b)
    assert len(vias) == 1 and math.dist(vias[0], (795.0, 795.0)) < 1e-6   # round the reflex corner, 5 m off
    assert ell.buffer(1e-6).covers(LineString([a, *vias, b]))
    d = r.distances([a, b, (100.0, 100.0)])
    assert d[0, 1] == pytest.approx(_length(a, vias, b)) and d[0, 2] == pytest.approx(math.dist(a, (100, 100)))
