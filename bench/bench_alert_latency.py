"""End-to-end tube-alert latency across processes (issue #9, item 4): from the reach node's tube-collision stamp to
the agent's mode change to EMERGENCY_AVOID, read from a run's recording. Prints p50 / p99 / max over the run.

Per entry of an agent into EMERGENCY_AVOID caused by a tube alert (AgentState.mode_cause "tube alert ...", time
AgentState.mode_since = the agent's control step that switched):
  trigger   = the first TubeAlert on /uavN/alert (severity > 0) stamped after the agent entered its previous mode —
              before that no alert was pending, so this one switched it (TubeAlert.header.stamp = the reach period's
              time, the states the tubes came from; the tube computation is inside the latency);
  e2e       = mode_since − trigger stamp                   (reach compute + DDS + agent's next control step);
  delivered = recorder receive time of the trigger − stamp (reach compute + DDS, seen by a third process);
  published = recorder receive time of the first AgentState showing the mode − mode_since.
All in the run's clock (sim time; at the default real-time factor 1 it is wall time).

    .venv/bin/python bench/bench_alert_latency.py                      # runs a 40 s close-formation scenario (~55 s)
    .venv/bin/python bench/bench_alert_latency.py --recording runs/airport-.../recording.mcap   # any recorded run
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml

SCENARIO = {   # 3 agents 25 m apart in a small area: agent-agent tube conflicts come and go all the time
    "schema_version": 1, "name": "alert_latency", "origin": {"lat": 52.46, "lon": 5.52, "alt": 0.0},
    "duration": 40.0, "real_time_factor": 1.0, "seed": 4,
    "area": {"polygon": [[-30, -20], [30, -20], [30, 20], [-30, 20]], "sensor_range": 10.0, "decay_time": 60.0,
             "patrol_altitude": 8.0},
    "agents": {"count": 3, "start_line": [[-25, -18], [25, -18]]},
    "traffic": {"flights": []},
}


def t_of(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def latencies(recording: str) -> dict[str, np.ndarray]:
    """e2e / delivered / published latencies [s] of every tube-alert-caused EMERGENCY_AVOID entry (docstring)."""
    from uas_msgs.msg import AgentState
    from uas_sim.recorder_node import decoded

    alerts: dict[int, list[tuple[float, float]]] = defaultdict(list)   # agent -> [(stamp, receive time)]
    states: dict[int, list[tuple[float, object]]] = defaultdict(list)  # agent -> [(receive time, state)]
    for rec, msg in decoded(recording):
        if rec.topic.endswith("/alert") and rec.topic.startswith("/uav"):
            if msg.severity > 0:
                alerts[msg.agent_id].append((t_of(msg.header.stamp), rec.log_time_ns * 1e-9))
        elif rec.topic.endswith("/state") and rec.topic.startswith("/uav"):
            states[msg.agent_id].append((rec.log_time_ns * 1e-9, msg))
    out: dict[str, list[float]] = {"e2e": [], "delivered": [], "published": []}
    for aid, seq in states.items():
        stamps = sorted(alerts.get(aid, []))
        for (_t0, prev), (t1, cur) in itertools.pairwise(seq):
            entered = (cur.mode == AgentState.MODE_EMERGENCY_AVOID and prev.mode != cur.mode
                       and cur.mode_cause.startswith("tube alert"))
            if not entered:
                continue
            t_mode, t_prev = t_of(cur.mode_since), t_of(prev.mode_since)
            trigger = next(((s, r) for s, r in stamps if t_prev < s <= t_mode), None)
            if trigger is None:
                continue
            out["e2e"].append(t_mode - trigger[0])
            out["delivered"].append(trigger[1] - trigger[0])
            out["published"].append(t1 - t_mode)
    return {k: np.array(v) for k, v in out.items()}


def run_scenario(out: Path, duration: float, rtf: float, domain: int) -> Path:
    from dataclasses import replace

    from uas_bringup.launcher import run
    from uas_bringup.scenario import parse_scenario

    src = out / "alert_latency.yaml"
    src.write_text(yaml.safe_dump(SCENARIO))
    scenario = replace(parse_scenario(SCENARIO, source=str(src)), real_time_factor=rtf)
    result = run(scenario, out=out / "run", domain_id=domain, duration=duration, report=False, quiet=True)
    if result.exit_code != 0:
        raise SystemExit(f"run failed (exit {result.exit_code}, died: {result.died}); logs in {out / 'run'}")
    return out / "run" / "recording.mcap"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--recording", help="analyse this recording instead of running the scenario")
    parser.add_argument("--duration", type=float, default=40.0, help="[sim s] of the scenario run")
    parser.add_argument("--rtf", type=float, default=1.0, help="real-time factor of the scenario run")
    parser.add_argument("--domain-id", type=int, default=60 + (os.getpid() + 13) % 20)
    parser.add_argument("--out", type=Path, help="run folder (default: a temporary one)")
    args = parser.parse_args(argv)
    if args.recording:
        recording = args.recording
    else:
        out = args.out or Path(tempfile.mkdtemp(prefix="alert-latency-"))
        out.mkdir(parents=True, exist_ok=True)
        print(f"running {args.duration:.0f} s of the close-formation scenario at RTF {args.rtf} (folder {out}) ...",
              flush=True)
        recording = str(run_scenario(out, args.duration, args.rtf, args.domain_id))
    lat = latencies(recording)
    n = len(lat["e2e"])
    print(f"recording {recording}: {n} tube-alert EMERGENCY_AVOID entries")
    if n == 0:
        return 1
    print(f"{'latency [ms]':<58}{'p50':>8}{'p99':>8}{'max':>8}")
    for key, what in (("e2e", "tube collision stamp (reach) -> agent's mode change"),
                      ("delivered", "tube collision stamp -> alert received by the recorder"),
                      ("published", "agent's mode change -> its state received by the recorder")):
        v = 1e3 * lat[key]
        print(f"{what:<58}{np.percentile(v, 50):8.1f}{np.percentile(v, 99):8.1f}{v.max():8.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
