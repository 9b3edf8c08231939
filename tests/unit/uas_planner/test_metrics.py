"""Patrol metrics against brute-force definitions."""

import numpy as np
import pytest

from uas_planner.config import CoverageArea
from uas_planner.coverage import CoverageGrid
from uas_planner.metrics import (
    coverage_fraction,
    coverage_lower_bound,
    first_full_coverage,
    idleness,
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
