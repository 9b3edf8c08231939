"""Campaign throughput by engine (issue #20): the same jobs on 1 and 2 local worker processes and on Ray (local
instance, 1 and 2 CPUs), runs per wall-clock second, and a check that every engine returned the same rows.

Target: Ray local within 10 % of the 2-process pool's throughput. The figure is wall-clock by nature (throughput);
on a shared machine it moves with the load, so the load average is printed beside it and a comparison is only
meaningful between engines measured back to back.

    nice -n 10 .venv/bin/python bench/bench_campaign_engines.py                       # 6 runs of 30 s sim time
    nice -n 10 .venv/bin/python bench/bench_campaign_engines.py --runs 20 --duration 90
"""

from __future__ import annotations

import argparse
import os
import time

from uas_bringup.campaign import run_one
from uas_bringup.campaign_engine import ProcessPoolEngine, RayEngine

TIMING = ("wall_time_s", "cpu_time_s", "timings_s")


def measure(engine, jobs) -> tuple[float, dict]:
    started = time.perf_counter()
    rows = list(engine.map(run_one, jobs))
    wall = time.perf_counter() - started
    return wall, {(r["index"], r["mode"]): {k: v for k, v in r.items() if k not in TIMING} for r in rows}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=6)
    p.add_argument("--duration", type=float, default=30.0, help="sim time per run [s]")
    p.add_argument("--mode", default="no_reach")
    p.add_argument("--seed", type=int, default=11)
    p.add_argument("--no-ray", action="store_true")
    a = p.parse_args()
    jobs = [(a.seed, i, a.mode, a.duration) for i in range(a.runs)]
    results = {}
    for name, make in [("local x1", lambda: ProcessPoolEngine(1)), ("local x2", lambda: ProcessPoolEngine(2))] + (
            [] if a.no_ray else [("ray x1", lambda: RayEngine(num_cpus=1, _node_ip_address="127.0.0.1")),
                                 ("ray x2", lambda: RayEngine(num_cpus=2, _node_ip_address="127.0.0.1"))]):
        t0 = time.perf_counter()
        engine = make()
        startup = time.perf_counter() - t0
        load = os.getloadavg()[0]
        try:
            wall, rows = measure(engine, jobs)
        finally:
            if isinstance(engine, RayEngine):
                engine.shutdown()
        results[name] = rows
        print(f"{name:9s} {a.runs} runs x {a.duration:.0f} s {a.mode}: {wall:6.1f} s wall, "
              f"{a.runs / wall:.3f} runs/s (engine start-up {startup:.1f} s, not included; load avg {load:.1f})",
              flush=True)
    first = next(iter(results.values()))
    print("rows identical across engines:", all(r == first for r in results.values()))


if __name__ == "__main__":
    main()
