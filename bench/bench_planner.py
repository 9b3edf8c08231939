"""Benchmark of the heuristic planner (issue #5 item 8).  Prints figures; asserts nothing.

1. decomposition time vs area complexity (holes, boundary vertices);
2. planning-period (Planner.step) time vs number of agents (1-50);
3. coverage efficiency = time to first full coverage / lower bound A / (N w v), on an obstacle-free rectangle and
   on the packaged airport-like area with 4 obstacles (kinematic agents, uas_planner.patrol_sim);
4. continuous patrol on the airport area: idleness and redundant coverage in steady state.

Usage: .venv/bin/python bench/bench_planner.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import random
import statistics
import time

import numpy as np
import shapely

from uas_planner.config import CoverageArea, PlannerConfig, load_mission
from uas_planner.corridors import decompose
from uas_planner.metrics import coverage_lower_bound, first_full_coverage, idleness, redundant_fraction
from uas_planner.patrol_sim import SimAgent, simulate
from uas_planner.planner import Planner

W, V = 20.0, 10.0


def _area_with(holes: int, vertices: int, rng: random.Random) -> CoverageArea:
    """2 km x 1 km-ish area: a wavy boundary with `vertices` vertices and `holes` disjoint square holes."""
    t = np.linspace(0.0, 2 * np.pi, vertices, endpoint=False)
    r = 1.0 + 0.05 * np.sin(7 * t)
    ring = [(1000 + 1000 * ri * math.cos(ti), 500 + 500 * ri * math.sin(ti)) for ri, ti in zip(r, t, strict=True)]
    outer = shapely.Polygon(ring).buffer(-60.0)
    placed: list = []
    while len(placed) < holes:
        x, y, s = rng.uniform(200, 1800), rng.uniform(150, 850), rng.uniform(15, 60)
        sq = shapely.box(x, y, x + s, y + s)
        if outer.contains(sq) and all(sq.distance(o) > 5.0 for o in placed):
            placed.append(sq)
    return CoverageArea(ring, tuple(tuple(o.exterior.coords[:-1]) for o in placed))


def bench_decomposition(quick: bool) -> None:
    print("\n## 1. decomposition time (w = 20 m, 37 deg; median of 3)")
    print(f"{'holes':>6} {'vertices':>9} {'corridors':>10} {'ms':>9}")
    rng = random.Random(0)
    cases = [(0, 4), (0, 64), (0, 512), (4, 64), (16, 64), (64, 64)] + ([] if quick else [(256, 64), (64, 1024)])
    for holes, verts in cases:
        area = _area_with(holes, verts, rng)
        free = area.free()
        ts, n = [], 0
        for _ in range(3):
            t0 = time.perf_counter()
            n = len(decompose(free, W, 37.0))
            ts.append(1e3 * (time.perf_counter() - t0))
        print(f"{holes:>6} {verts:>9} {n:>10} {statistics.median(ts):>9.1f}")


def bench_period(quick: bool) -> None:
    print("\n## 2. planning period: Planner.step time vs agents (airport area, 99 corridors, 60 cycles)")
    print(f"{'agents':>6} {'mean ms':>8} {'p95 ms':>8} {'max ms':>8}")
    cfg = PlannerConfig(sensor_range=W, speed=V, period=1.0)
    mission = load_mission(None, cfg)
    for n in (1, 5, 10, 20, 50):
        p = Planner(cfg, mission, 0.0)
        rng = random.Random(n)
        agents = [SimAgent(i, rng.uniform(0, 1200), rng.uniform(0, 800)) for i in range(n)]
        times: list[float] = []
        step = p.step

        def timed(now, _step=step, _times=times):
            t0 = time.perf_counter()
            out = _step(now)
            _times.append(1e3 * (time.perf_counter() - t0))
            return out

        p.step = timed
        simulate(p, agents, 30.0 if quick else 60.0, dt=0.5)
        q = np.percentile(times, 95)
        print(f"{n:>6} {statistics.mean(times):>8.2f} {q:>8.2f} {max(times):>8.2f}")


def _efficiency(mission, cfg, n, starts, threshold=1.0):
    p = Planner(cfg, mission, 0.0)
    agents = [SimAgent(i, x, y) for i, (x, y) in enumerate(starts)]
    lb = coverage_lower_bound(p.grid.free_area, n, cfg.sensor_range, cfg.speed)
    r = simulate(p, agents, 6 * lb + 600, dt=1.0, stop_at=threshold)
    t99 = first_full_coverage(r.times, r.fractions, 0.99)
    t_full = first_full_coverage(r.times, r.fractions, threshold)
    vis = p.visible()
    return lb, t99, t_full, redundant_fraction(p.grid), float(vis[p.grid.free].mean())


def _starts(kind: str, n: int, bounds, rng: random.Random):
    x0, y0, x1, y1 = bounds
    if kind == "random":
        return [(rng.uniform(x0, x1), rng.uniform(y0, y1)) for _ in range(n)]
    return [(x0, y0 + (i + 0.5) * (y1 - y0) / n) for i in range(n)]          # launch line along the west edge


def bench_efficiency(quick: bool) -> None:
    seeds = range(2 if quick else 5)
    print("\n## 3. coverage efficiency T_full / T_lb  (T_lb = A_free / (N w v), w = 20 m, v = 10 m/s)")
    print("   T_full: every visible grid cell (5 m; 'visible' = within w/2 of a corridor centre line, share of free")
    print("   cells in column 'vis') seen once; T_99: 99 % of them.  mean [min, max] over seeds (random starts);")
    print("   'line' = agents start evenly on the west edge.  redund. = area covered twice within 10 s / free area")
    rect = CoverageArea(((0, 0), (1000, 0), (1000, 500), (0, 500)))
    cfg0 = PlannerConfig(sensor_range=W, speed=V, orientation_deg=0.0, refresh_time=1e6)
    airport = load_mission(None, cfg0)
    cfg90 = PlannerConfig(sensor_range=W, speed=V, orientation_deg=airport.orientation_deg, refresh_time=1e6)
    cfg_r90 = PlannerConfig(sensor_range=W, speed=V, orientation_deg=90.0, refresh_time=1e6)
    cases = [("rectangle 1000x500, 0 deg", cfg0.mission(rect), cfg0, (0, 0, 1000, 500)),
             ("rectangle 1000x500, 90 deg", cfg_r90.mission(rect), cfg_r90, (0, 0, 1000, 500)),
             ("airport 1200x800, 4 obstacles, 90 deg", cfg90.mission(airport.area), cfg90, (0, 0, 1200, 800))]
    print(f"{'area':<40} {'starts':<8} {'N':>3} {'T_lb s':>8} {'T_99/T_lb':>18} {'T_full/T_lb':>18} {'redund.':>8} "
          f"{'vis':>6}")
    for name, mission, cfg, bounds in cases:
        for kind in ("random", "line"):
            for n in (1, 2, 4, 8) if not quick else (1, 4, 8):
                r99, rfull, red, lb, vis = [], [], [], 0.0, 0.0
                for s in seeds if kind == "random" else [0]:
                    lb, t99, tf, rd, vis = _efficiency(mission, cfg, n, _starts(kind, n, bounds, random.Random(s)))
                    r99.append(t99 / lb if t99 else math.inf)
                    rfull.append(tf / lb if tf else math.inf)
                    red.append(rd)

                def fmt(v):
                    return f"{statistics.mean(v):.3f} [{min(v):.2f},{max(v):.2f}]"
                print(f"{name:<40} {kind:<8} {n:>3} {lb:>8.0f} {fmt(r99):>18} {fmt(rfull):>18} "
                      f"{statistics.mean(red):>8.4f} {vis:>6.4f}")


def bench_patrol(quick: bool) -> None:
    print("\n## 4. continuous patrol, airport area, decay time 600 s, v = 10 m/s (idleness over free 5 m cells)")
    print(f"{'N':>3} {'avg idl s':>10} {'worst idl s':>12} {'std s':>8} {'covered<600s':>13} {'redund.':>8}")
    cfg = PlannerConfig(sensor_range=W, speed=V, refresh_time=600.0)
    mission = load_mission(None, cfg)
    mission = cfg.mission(mission.area)
    for n in (4, 8) if quick else (2, 4, 8):
        p = Planner(cfg, mission, 0.0)
        rng = random.Random(n)
        agents = [SimAgent(i, rng.uniform(0, 1200), rng.uniform(0, 800)) for i in range(n)]
        samples = []
        t_end = 3000.0 if quick else 6000.0

        def sample(t, planner, _a, _s=samples, _t0=t_end / 2):
            if t >= _t0 and int(t) % 10 == 0:
                _s.append((idleness(planner.grid, t), float(np.mean(planner.grid.idleness(t) <= 600.0))))

        simulate(p, agents, t_end, dt=1.0, events=sample)
        avg = statistics.mean(s.average for s, _ in samples)
        worst = max(s.worst for s, _ in samples)
        std = statistics.mean(s.std for s, _ in samples)
        fresh = statistics.mean(f for _, f in samples)
        print(f"{n:>3} {avg:>10.0f} {worst:>12.0f} {std:>8.0f} {fresh:>13.3f} {redundant_fraction(p.grid):>8.4f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer cases and seeds")
    args = ap.parse_args()
    print("# bench_planner" + (" (quick)" if args.quick else ""))
    bench_decomposition(args.quick)
    bench_period(args.quick)
    bench_efficiency(args.quick)
    bench_patrol(args.quick)


if __name__ == "__main__":
    main()
