"""Patrol metrics on the coverage-age grid (Machado et al. 2002; issue #5 item 6).

- coverage fraction: share of free cells covered (ever, or within a window such as the decay time);
- idleness of a cell: time since it was last covered; average, worst and standard deviation over free cells;
- redundant coverage: area covered by a second agent within `redundancy_window` of the first, over the free area;
- time to first full coverage, and its lower bound T_lb = A_free / (N · w · v): N agents sweeping swaths of width w
  at speed v cannot cover the free area faster, whatever the path;
- the ideal-sweep fraction after a time t, min(1, N · w · v · t / A_free) = min(1, t / T_lb): the most any patrol can
  have covered by then, and the patrol efficiency η = coverage fraction achieved / ideal-sweep fraction over the
  same time (1: no time lost to transit, overlap, take-off, avoidance or waiting; issue #17).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .coverage import CoverageGrid


def coverage_fraction(grid: CoverageGrid, now: float | None = None, window: float | None = None,
                      within: np.ndarray | None = None) -> float:
    """Fraction of free cells (and of `within`, a (ny, nx) mask, e.g. Planner.visible()) covered at least once,
    or (with now and window) within [now - window, now]."""
    last = grid.last[grid.free if within is None else grid.free & within]
    if last.size == 0:
        return 0.0
    if window is None:
        return float(np.count_nonzero(~np.isnan(last))) / last.size
    if now is None:
        raise ValueError("now: required with window")
    return float(np.count_nonzero(last >= now - window)) / last.size


@dataclass(frozen=True)
class Idleness:
    average: float   # [s]
    worst: float     # [s]
    std: float       # [s]


def idleness(grid: CoverageGrid, now: float) -> Idleness:
    """Instantaneous idleness statistics over the free cells at time `now`."""
    idl = grid.idleness(now)
    if idl.size == 0:
        return Idleness(0.0, 0.0, 0.0)
    return Idleness(float(idl.mean()), float(idl.max()), float(idl.std()))


def redundant_fraction(grid: CoverageGrid) -> float:
    """Redundantly covered area (see coverage.py) over the free area."""
    return grid.redundant_area / grid.free_area if grid.free_area > 0 else 0.0


def coverage_lower_bound(free_area: float, n_agents: int, sensor_width: float, speed: float) -> float:
    """T_lb = A / (N · w · v) [s]."""
    if n_agents < 1 or sensor_width <= 0 or speed <= 0:
        raise ValueError("n_agents, sensor_width, speed: must be positive")
    return free_area / (n_agents * sensor_width * speed)


def ideal_sweep_fraction(free_area: float, n_agents: int, sensor_width: float, speed: float, elapsed: float
                         ) -> float:
    """min(1, N · w · v · t / A_free): the coverage fraction of an ideal sweep after `elapsed` [s] (t / T_lb)."""
    if elapsed < 0.0 or not np.isfinite(elapsed):
        raise ValueError(f"elapsed: must be finite and >= 0, got {elapsed}")
    return min(1.0, elapsed / coverage_lower_bound(free_area, n_agents, sensor_width, speed))


def patrol_efficiency(achieved: float, free_area: float, n_agents: int, sensor_width: float, speed: float,
                      elapsed: float) -> float | None:
    """η = achieved coverage fraction / ideal_sweep_fraction over the same `elapsed` time (None when t = 0)."""
    ideal = ideal_sweep_fraction(free_area, n_agents, sensor_width, speed, elapsed)
    return achieved / ideal if ideal > 0.0 else None


def first_full_coverage(times: list[float], fractions: list[float], threshold: float = 1.0) -> float | None:
    """First sample time at which the coverage fraction reached `threshold` (None if never)."""
    for t, f in zip(times, fractions, strict=True):
        if f >= threshold:
            return t
    return None
