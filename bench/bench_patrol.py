"""Patrol near an airport (issue #17): coverage, patrol efficiency η, time in EMERGENCY_AVOID, NMAC, closest approach.

Runs the batch simulation (uas_bringup.batch_sim, the nodes' cores in one loop) of a shipped scenario with and
without its traffic, and optionally `--campaign N` random scenarios of a campaign seed (uas_bringup.randomize), and
prints one row per run plus the ratio η(traffic) / η(no traffic).

η = coverage fraction / ideal-sweep fraction over the same airborne time: the ideal sweep covers w·v per agent and
second in the air (w = sensor range, v = the planner's speed), ideal = min(1, w·v·Σ airborne time / free area).

    nice -n 10 .venv/bin/python bench/bench_patrol.py                      # airport, full mode, 180 s
    nice -n 10 .venv/bin/python bench/bench_patrol.py --campaign 10 --seed 7
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from uas_bringup import batch_sim
from uas_bringup.batch_sim import BatchConfig, BatchRun
from uas_bringup.randomize import random_scenario
from uas_bringup.scenario import load_scenario
from uas_controller.modes import Mode


def patrol_row(result, label: str) -> dict:
    """The figures of one run (RunResult) that issue #17 asks for."""
    cfg = BatchConfig()
    m = result.metrics(cfg)
    dt = 1.0 / cfg.control_rate
    airborne = sum(float((p[:, 2] > cfg.airborne_height).sum()) * dt for p in result.agent_pos.values())
    emergency = sum(dt * sum(md is Mode.EMERGENCY_AVOID for md in ms) for ms in result.agent_mode.values())
    # EMERGENCY_AVOID while airborne (a landed escape waits on the ground in that mode: not airborne time)
    em_air = sum(dt * float(((p[:, 2] > cfg.airborne_height)
                             & np.array([md is Mode.EMERGENCY_AVOID for md in result.agent_mode[a]])).sum())
                 for a, p in result.agent_pos.items())
    sc = result.scenario
    planner = batch_sim.planner_for(sc)
    ideal = min(1.0, planner.mission.sensor_range * planner.config.speed * airborne / planner.static_free.area)
    cov = m["coverage_fraction"]
    closest = m["closest_agent_aircraft"]
    return {"run": label, "mode": result.mode, "coverage": round(cov, 3), "ideal": round(ideal, 3),
            "eta": round(cov / ideal, 3) if ideal > 0 else None,
            "emergency_s": round(emergency, 1), "airborne_s": round(airborne, 1),
            "emergency_airborne_share": round(em_air / airborne, 3) if airborne > 0 else None,
            "emergency_by_threat_s": m["emergency_by_threat_s"],
            "emergency_entries": m["emergency_entries"], "alerts": m["alerts"],
            "nmac": m["nmac"], "collisions": m["collisions"],
            "closest_aircraft_m": round(closest["distance"], 1) if closest else None,
            "cpu_s": round(result.cpu_time, 1)}


def run(scenario, mode: str, label: str) -> dict:
    reach = batch_sim.reach_layer(scenario) if mode == "full" else None
    return patrol_row(BatchRun(scenario, mode, reach=reach).run(), label)


def without_traffic(scenario):
    return replace(scenario, traffic=replace(scenario.traffic, flights=(), replay=()))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="airport")
    p.add_argument("--mode", default="full")
    p.add_argument("--campaign", type=int, default=0, help="random campaign scenarios to run (0: none)")
    p.add_argument("--seed", type=int, default=7, help="campaign seed (dev seed; not the held-out one)")
    p.add_argument("--first", type=int, default=0, help="first campaign run index")
    p.add_argument("--skip-scenario", action="store_true")
    args = p.parse_args()
    rows = []
    started = time.process_time()
    if not args.skip_scenario:
        sc = load_scenario(args.scenario)
        for label, s in (("traffic", sc), ("no_traffic", without_traffic(sc))):
            rows.append(run(s, args.mode, f"{args.scenario}/{label}"))
            print(json.dumps(rows[-1]), flush=True)
        if rows[1]["eta"]:
            print(f"eta ratio traffic/no_traffic: {rows[0]['eta'] / rows[1]['eta']:.3f}", flush=True)
    camp = []
    for i in range(args.first, args.first + args.campaign):
        sc = random_scenario(args.seed, i)
        pair = [run(sc, args.mode, f"seed{args.seed}/{i}"),
                run(without_traffic(sc), args.mode, f"seed{args.seed}/{i}/no_traffic")]
        for r in pair:
            print(json.dumps(r), flush=True)
        camp.append(pair)
    if camp:
        t, n = [c[0] for c in camp], [c[1] for c in camp]
        em = sum(r["emergency_airborne_share"] * r["airborne_s"] for r in t) / max(sum(r["airborne_s"] for r in t),
                                                                                     1e-9)
        eta_t = sum(r["eta"] or 0 for r in t) / len(t)
        eta_n = sum(r["eta"] or 0 for r in n) / len(n)
        print(f"campaign seed {args.seed}, {len(camp)} runs: mean eta {eta_t:.3f} (no traffic {eta_n:.3f}, ratio "
              f"{eta_t / max(eta_n, 1e-9):.3f}); EMERGENCY_AVOID {100 * em:.1f} % of airborne time; NMAC "
              f"{sum(r['nmac'] for r in t)}; collisions {sum(r['collisions'] for r in t)}", flush=True)
    print(f"cpu {time.process_time() - started:.0f} s")


if __name__ == "__main__":
    main()
