"""Soak (issue #19, item 7): the airport scenario for 10 minutes of sim time with the CPU saturated by a busy-load of
this script's own, then the figures of record read back from the run folder:

* per agent: /uavN/state samples recorded, the largest gap between their stamps, the last stamp against the run's
  end, and whether it stopped early — a *silent stop* unless its log says why (the agent's publication watchdog,
  "state publication stalled") and /diagnostics has an entry for it saying so;
* samples of /uavN/state lost at the reach and planner subscriptions (their `states_lost_total` diagnostics:
  gaps in the publication sequence numbers, uas_sim/qos.py SampleLoss) against the samples they received;
* the machine: load average before / after, CPU time of the busy-load.

Too long for CI (about 12 minutes of wall time at RTF 1): a script. Everything it starts is in process groups of
its own and stopped by process group; the busy-load ends by itself at its deadline too (bounded). Run it niced:

    nice -n 10 .venv/bin/python bench/soak.py                       # 600 s airport + 2 busy processes
    nice -n 10 .venv/bin/python bench/soak.py --duration 120 --load 1
    .venv/bin/python bench/soak.py --analyse runs/soak-...          # figures of an existing soak run folder
"""

from __future__ import annotations

import argparse
import itertools
import os
import re
import signal
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STOP_MARGIN_S = 2.0  # [s] sim: an agent whose last state is older than this at the run's end stopped early
BUSY = "import sys, time\nend = time.monotonic() + float(sys.argv[1])\nwhile time.monotonic() < end:\n    pass\n"


def start_group(argv: list[str], log: Path, env: dict | None = None) -> subprocess.Popen:
    """A child in a process group of its own (stopped by killpg), output to `log`."""
    with open(log, "wb") as out:
        return subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, start_new_session=True, env=env)


def stop_group(proc: subprocess.Popen, grace_s: float = 20.0) -> None:
    """SIGINT to the child's process group, SIGKILL after `grace_s` (only groups this script made)."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    except ProcessLookupError:
        pass


def run(args: argparse.Namespace) -> Path:
    out = Path(args.out or ROOT / "runs" / f"soak-{time.strftime('%Y%m%d-%H%M%S')}").resolve()
    out.mkdir(parents=True, exist_ok=True)
    wall_limit = args.duration / args.rtf * 1.5 + 300.0   # startup under load + the report: then it is a failure
    busy_s = wall_limit + 60.0
    print(f"[soak] {args.scenario} {args.duration:.0f} s sim at RTF {args.rtf}, busy-load {args.load} process(es), "
          f"load average {os.getloadavg()[0]:.1f}; run folder {out}", flush=True)
    busy = [start_group([sys.executable, "-c", BUSY, str(busy_s)], out / f"busy{i}.log") for i in range(args.load)]
    launch = [sys.executable, "-m", "uas_bringup.launcher", args.scenario, "--duration", str(args.duration),
              "--rtf", str(args.rtf), "--out", str(out / "run"), "--quiet"]
    if args.domain_id is not None:
        launch += ["--domain-id", str(args.domain_id)]
    started, cpu0 = time.monotonic(), os.times()
    proc = start_group(launch, out / "launch.log")
    try:
        proc.wait(timeout=wall_limit)
    except subprocess.TimeoutExpired:
        print(f"[soak] the run did not end within {wall_limit:.0f} s of wall time: stopped", flush=True)
    finally:
        stop_group(proc, grace_s=60.0)   # the launcher stops its nodes (their own groups) on SIGINT
        for b in busy:
            stop_group(b, grace_s=2.0)
    cpu1 = os.times()
    print(f"[soak] wall {time.monotonic() - started:.0f} s, launcher exit {proc.returncode}, CPU of all children "
          f"{cpu1.children_user + cpu1.children_system - cpu0.children_user - cpu0.children_system:.0f} s "
          f"(busy-load + the run), load average {os.getloadavg()[0]:.1f}", flush=True)
    return out / "run"


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def analyse(run_dir: Path) -> dict:
    """The figures of a soak run folder (module docstring); prints them and returns them."""
    from uas_sim.recorder_node import decoded

    states: dict[int, list[float]] = defaultdict(list)
    diag: dict[str, list[tuple[float, int, str, dict]]] = defaultdict(list)
    end = 0.0
    for rec, msg in decoded(str(run_dir / "recording.mcap")):
        end = max(end, rec.log_time_ns * 1e-9)
        if (m := re.fullmatch(r"/uav(\d+)/state", rec.topic)) and hasattr(msg, "header"):
            states[int(m.group(1))].append(_t(msg.header.stamp))
        elif rec.topic == "/diagnostics":
            for s in msg.status:
                diag[s.name].append((_t(msg.header.stamp), s.level, s.message, {kv.key: kv.value for kv in s.values}))
    figures: dict = {"end_s": end, "agents": {}, "silent_stops": 0}
    print(f"[soak] recording ends at sim {end:.1f} s")
    for a, ts in sorted(states.items()):
        ts.sort()
        gaps = [b - c for c, b in itertools.pairwise(ts)]
        stopped = end - ts[-1] > STOP_MARGIN_S
        log = (run_dir / "logs" / f"agent{a}.log")
        said = stopped and log.is_file() and "state publication stalled" in log.read_text(errors="replace")
        stalls = diag.get(f"/uav{a}/agent: state publication", [])
        diag_said = any("state publication stalled" in msg for _t0, _lvl, msg, _v in stalls)
        silent = stopped and not (said and diag_said)
        figures["silent_stops"] += int(silent)
        figures["agents"][a] = {"samples": len(ts), "last_s": ts[-1], "max_gap_s": max(gaps, default=0.0),
                                "stopped_early": stopped, "silent": silent, "watchdog_stalls": len(stalls)}
        print(f"  agent {a}: {len(ts)} states, last at {ts[-1]:.1f} s, largest stamp gap {max(gaps, default=0):.2f} s, "
              f"publication stalls reported {len(stalls)}"
              + "".join(f"\n      {msg}" for _t0, _lvl, msg, _v in stalls)
              + (f", STOPPED {end - ts[-1]:.1f} s before the end ({'silent' if silent else 'explained'})"
                 if stopped else ""))
    for node in ("reach", "planner"):
        rows = diag.get(node, [])
        lost = max((int(v.get("states_lost_total", 0)) for *_x, v in rows), default=None)
        figures[f"{node}_states_lost"] = lost
        print(f"  {node}: /uavN/state samples lost at its subscriptions: {lost} (from {len(rows)} diagnostics)")
    print(f"[soak] silent stops: {figures['silent_stops']}; lost /uavN/state samples: reach "
          f"{figures['reach_states_lost']}, planner {figures['planner_states_lost']}")
    return figures


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="airport")
    p.add_argument("--duration", type=float, default=600.0, help="[sim s] (default 600)")
    p.add_argument("--rtf", type=float, default=1.0, help="real-time factor (default 1)")
    p.add_argument("--load", type=int, default=os.cpu_count() or 2, help="busy processes (default: one per core)")
    p.add_argument("--domain-id", type=int, default=None)
    p.add_argument("--out", type=Path, default=None, help="soak folder (default runs/soak-<time>)")
    p.add_argument("--analyse", type=Path, default=None, metavar="RUN_DIR", help="only read an existing run folder")
    args = p.parse_args(argv)
    run_dir = args.analyse or run(args)
    figures = analyse(run_dir)
    return 0 if figures["silent_stops"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
