"""Patrol metrics against brute-force definitions."""

import itertools

import numpy as np
import pytest

from uas_planner.config import CoverageArea
from uas_planner.coverage import CoverageGrid
from uas_planner.metrics import (
    coverage_fraction,
    coverage_lower_bound,
    first_full_coverage,
    ideal_sweep_fraction,
    idleness,
    patrol_efficiency,
    redundant_fraction,
)

AREA = CoverageArea(((0, 0), (100, 0), (100, 50), (0, 50)))


def test_fraction_and_idleness_match_brute_force():
    g = CoverageGrid(AREA.free(), 5.0, 0.0)
    rng = np.random.default_rng(3)
    times = rng.uniform(0.0, 100.0, g.last.shape)
    times[rng.uniform(size=times.shape) < 0.3] = np.nan
    g.last[:] = times
    flat = times[g.free]
    assert coverage_fraction(g) == pytest.approx(np.mean(~np.isnan(flat)))
    assert coverage_fraction(g, now=100.0, window=20.0) == pytest.approx(np.mean(np.nan_to_num(flat, nan=-1) >= 80))
    idl = np.array([120.0 - (0.0 if np.isnan(t) else t) for t in flat])
    s = idleness(g, 120.0)
    assert (s.average, s.worst, s.std) == pytest.approx((idl.mean(), idl.max(), idl.std()))
    with pytest.raises(ValueError, match="now"):
        coverage_fraction(g, window=5.0)


def test_lower_bound_and_first_full_coverage():
    assert coverage_lower_bound(5000.0, 2, 10.0, 5.0) == 50.0
    with pytest.raises(ValueError):
        coverage_lower_bound(5000.0, 0, 10.0, 5.0)
    assert first_full_coverage([0, 1, 2, 3], [0.1, 0.99, 1.0, 1.0]) == 2
    assert first_full_coverage([0, 1], [0.1, 0.5]) is None
    assert first_full_coverage([0, 1], [0.1, 0.99], threshold=0.99) == 1


def test_redundant_fraction():
    g = CoverageGrid(AREA.free(), 5.0, 0.0)
    g.sweep(0, (50.0, 25.0), (50.0, 25.0), 0.0, 5.0)
    g.sweep(1, (50.0, 25.0), (50.0, 25.0), 1.0, 5.0)
    assert redundant_fraction(g) == pytest.approx(g.redundant_area / 5000.0) and g.redundant_area > 0


def test_ideal_sweep_fraction_is_t_over_the_lower_bound_capped_at_one():
    # 2 agents, 10 m swath, 5 m/s over 5000 m^2: T_lb = 50 s
    assert ideal_sweep_fraction(5000.0, 2, 10.0, 5.0, 20.0) == pytest.approx(0.4)
    assert ideal_sweep_fraction(5000.0, 2, 10.0, 5.0, 80.0) == 1.0
    assert ideal_sweep_fraction(5000.0, 2, 10.0, 5.0, 0.0) == 0.0
    assert patrol_efficiency(0.3, 5000.0, 2, 10.0, 5.0, 20.0) == pytest.approx(0.75)
    assert patrol_efficiency(0.0, 5000.0, 2, 10.0, 5.0, 0.0) is None
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="elapsed"):
            ideal_sweep_fraction(5000.0, 2, 10.0, 5.0, bad)


def test_a_lawnmower_sweep_is_an_ideal_sweep_up_to_its_turns():
    """One agent sweeping the 100 x 50 m area in 10 m lanes at 5 m/s: what the grid says it covered stays at the ideal
    fraction while it sweeps a lane (never ahead of it but for the footprint's edges); η is the share of the
    flight spent on lanes (300 m of 320 m at the end of the third)."""
    w, v, dt = 10.0, 5.0, 0.2
    g = CoverageGrid(AREA.free(), 1.0, 0.0)
    lanes = [((0.0, y), (100.0, y)) if k % 2 == 0 else ((100.0, y), (0.0, y)) for k, y in enumerate(range(5, 50, 10))]
    path = [p for a, b in lanes for p in (a, b)]
    pts, t = [np.array(path[0])], 0.0
    for a, b in itertools.pairwise(path):
        n = round(float(np.linalg.norm(np.subtract(b, a))) / (v * dt))
        pts += [np.array(a) + (np.subtract(b, a)) * (k / n) for k in range(1, n + 1)]
    ahead, eta = [], {}
    for k in range(1, len(pts)):
        t = k * dt
        g.sweep(1, pts[k - 1], pts[k], t, w / 2)
        ahead.append(coverage_fraction(g) - ideal_sweep_fraction(g.free_area, 1, w, v, t))
        eta[round(t, 1)] = patrol_efficiency(coverage_fraction(g), g.free_area, 1, w, v, t)
    assert coverage_fraction(g) == pytest.approx(1.0)
    # never ahead of the ideal sweep by more than the round footprint's first half disc (39 m^2 of 5000 m^2)
    # and the grid's 1 m cells along the swath edges
    assert max(ahead) <= (np.pi * 5.0**2 / 2 + 2 * 100.0 * 1.0) / 5000.0
    assert eta[64.0] == pytest.approx(300.0 / 320.0, abs=0.02)   # end of lane 3: 320 m flown for 300 m of lanes
    assert eta[round(t, 1)] == 1.0   # all covered, and the ideal sweep is done too (T_lb = 100 s < 108 s flown)
