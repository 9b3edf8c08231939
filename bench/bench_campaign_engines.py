"""Campaign throughput by engine (issue #20): the same jobs on 1 and 2 local worker processes and on Ray (local
instance, 1 and 2 CPUs): runs per wall-clock hour, runs per CPU-hour, and a check that every engine returned the
same rows.

Runs per CPU-hour counts the CPU of the whole process tree the engine used (the driver, the pool's workers; Ray's
GCS, raylet and workers), read from /proc every `--sample` seconds (a process that ends between two readings
loses at most that much), so an engine's overhead costs it; "run CPU" is the runs' own CPU (`cpu_time_s`), the
same work whatever the engine. Target: Ray local within 10 % of the 2-process pool's throughput. Wall-clock
throughput moves with the machine's load, so the load average is printed beside it and engines are only compared
back to back.

    nice -n 10 .venv/bin/python bench/bench_campaign_engines.py                       # 6 runs of 30 s sim time
    nice -n 10 .venv/bin/python bench/bench_campaign_engines.py --runs 20 --duration 90
"""

from __future__ import annotations

import argparse
import os
import threading
import time
from pathlib import Path

from uas_bringup.campaign import run_one
from uas_bringup.campaign_engine import ProcessPoolEngine, RayEngine

TIMING = ("wall_time_s", "cpu_time_s", "timings_s")
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def _stat(pid: int) -> tuple[int, float] | None:
    """(parent pid, utime + stime of the process [s]) from /proc/<pid>/stat, None when it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()   # after "(comm)": state ppid ... utime(12) stime(13)
    return int(fields[1]), (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


class TreeCpu:
    """CPU seconds used by this process and its descendants while running, sampled from /proc in a thread."""

    def __init__(self, period: float) -> None:
        self.period, self.root = period, os.getpid()
        self.seen: dict[int, float] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _sample(self) -> None:
        stats = {}
        for entry in os.listdir("/proc"):
            if entry.isdigit() and (s := _stat(int(entry))) is not None:
                stats[int(entry)] = s
        tree, grew = {self.root}, True
        while grew:
            new = {pid for pid, (ppid, _) in stats.items() if ppid in tree and pid not in tree}
            tree |= new
            grew = bool(new)
        for pid in tree:
            if pid in stats:
                self.seen[pid] = max(self.seen.get(pid, 0.0), stats[pid][1])

    def _loop(self) -> None:
        while not self._stop.wait(self.period):
            self._sample()

    def __enter__(self) -> TreeCpu:
        self._sample()
        self.start = dict(self.seen)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._sample()
        self._stop.set()
        self._thread.join()

    @property
    def used(self) -> float:
        return sum(v - self.start.get(pid, 0.0) for pid, v in self.seen.items())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=6)
    p.add_argument("--duration", type=float, default=30.0, help="sim time per run [s]")
    p.add_argument("--mode", default="no_reach")
    p.add_argument("--seed", type=int, default=11)
    p.add_argument("--sample", type=float, default=0.5, help="[s] /proc sampling period of the CPU count")
    p.add_argument("--no-ray", action="store_true")
    a = p.parse_args()
    jobs = [(a.seed, i, a.mode, a.duration) for i in range(a.runs)]
    results = {}
    engines = [("local x1", lambda: ProcessPoolEngine(1)), ("local x2", lambda: ProcessPoolEngine(2))]
    if not a.no_ray:
        engines += [("ray x1", lambda: RayEngine(num_cpus=1, _node_ip_address="127.0.0.1")),
                    ("ray x2", lambda: RayEngine(num_cpus=2, _node_ip_address="127.0.0.1"))]
    for name, make in engines:
        t0 = time.perf_counter()
        engine = make()
        startup = time.perf_counter() - t0
        load = os.getloadavg()[0]
        with TreeCpu(a.sample) as cpu:
            started = time.perf_counter()
            rows = list(engine.map(run_one, jobs))
            wall = time.perf_counter() - started
        if isinstance(engine, RayEngine):
            engine.shutdown()
        run_cpu = sum(r["cpu_time_s"] for r in rows)
        results[name] = {(r["index"], r["mode"]): {k: v for k, v in r.items() if k not in TIMING} for r in rows}
        print(f"{name:9s} {a.runs} runs x {a.duration:.0f} s {a.mode}: {wall:6.1f} s wall = "
              f"{3600 * a.runs / wall:6.0f} runs/h; tree CPU {cpu.used:6.1f} s = {3600 * a.runs / cpu.used:6.0f} "
              f"runs/CPU-h (run CPU {run_cpu:.1f} s = {3600 * a.runs / run_cpu:.0f} runs/CPU-h); engine start-up "
              f"{startup:.1f} s, not included; load avg {load:.1f}", flush=True)
    first_name, first = next(iter(results.items()))
    print("rows identical across engines:", all(r == first for r in results.values()))
    for name, rows in results.items():   # what differs, so a mismatch can be told from an edit (code_hash)
        diff = sorted({k for key in first for k in first[key] if rows.get(key, {}).get(k) != first[key][k]})
        if diff:
            print(f"  {name} vs {first_name}: fields differ: {', '.join(diff)}")


if __name__ == "__main__":
    main()
