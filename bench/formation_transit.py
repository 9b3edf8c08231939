"""Formation transit figures (issue #22) in the batch simulation: the shipped scenario `formation_transit` (8 agents,
2 km from the launch site to the area in a wedge, agent 3's process killed at 250 s), with the reach layer (mode
full: every agent's tube checked each reach period), against one agent flying the same 2 km alone.

Prints and writes (JSON + formation.png via uas_bringup.report_figures.formation_figure) the issue's figures:
formation error after the loss (time until < 2 m again), separation violations and NMAC (safety_metrics, as every
batch run), the reference's mean speed over the leg against the vehicle's max speed, and the transit time (run
start → release at the gate) against a single agent's over the same distance from the launch site — alone without
a formation (carrot at carrot.speed, straight to its corridor) and alone as a formation of one. Sim time;
CPU-heavy (minutes of CPU): run it niced.

    nice -n 10 .venv/bin/python bench/formation_transit.py --out /tmp/formation
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from uas_bringup.batch_sim import BatchConfig, BatchRun, reach_layer
from uas_bringup.report_figures import formation_figure
from uas_bringup.scenario import AgentSpec, load_scenario
from uas_sim.vehicle_params import load_vehicle

BOUND = 2.0   # [m] the formation-error bound


def _single(scenario, formation: bool):
    """One agent at the launch site (the centroid of the starts), no fault; with or without the formation."""
    xy = np.mean([a.start[:2] for a in scenario.agents], axis=0)
    spec = scenario.agents[0]
    return replace(scenario, name=f"{scenario.name}_single", agents=(AgentSpec(0, (xy[0], xy[1], 0.0), spec.vehicle,
                                                                                 spec.backend),),
                   faults=(), formation=scenario.formation if formation else None)


def _flown(result, origin, length: float) -> float | None:
    """First time the (single) agent is `length` [m] horizontally from `origin` (its 2 km transit done) [s]."""
    for p in result.agent_pos.values():
        far = np.flatnonzero(np.hypot(p[:, 0] - origin[0], p[:, 1] - origin[1]) >= length)
        return float(result.t[far[0]]) if far.size else None
    return None


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="formation_transit")
    p.add_argument("--mode", default="full", choices=("full", "no_reach"))
    p.add_argument("--out", default="formation_out")
    a = p.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    sc = load_scenario(a.scenario)
    cfg = BatchConfig()
    cpu = time.process_time()
    run = BatchRun(sc, a.mode, cfg, reach=reach_layer(sc, cfg) if a.mode == "full" else None)
    res = run.run()
    m = res.metrics(cfg)
    f = m["formation"]
    out_leg = f["legs"]["out"]
    vmax = load_vehicle(sc.agents[0].vehicle).max_speed
    singles = {}
    for name, with_formation in (("alone", False), ("formation_of_one", True)):
        s1 = _single(sc, with_formation)
        r1 = BatchRun(s1, "no_reach", cfg).run()
        singles[name] = _flown(r1, s1.agents[0].start, out_leg["length_m"]) if not with_formation else \
            r1.metrics(cfg)["formation"]["legs"]["out"]["done_s"]
    kills = [(at, i) for at, i in res.formation["kills"]]
    after = []
    for at, ident in kills:
        rec = next((r for r in f["reconfigurations"] if r["t_s"] >= at), None)
        after.append({"agent": ident, "killed_s": at, "reassigned_s": rec["t_s"] if rec else None,
                      "below_bound_after_kill_s": (rec["t_s"] + rec["recovered_after_s"] - at)
                      if rec and rec["recovered_after_s"] is not None else None,
                      "peak_error_m": rec["peak_error_m"] if rec else None})
    transit = out_leg["done_s"]
    figures = {
        "scenario": sc.name, "mode": a.mode, "agents": len(sc.agents), "leg_length_m": out_leg["length_m"],
        "kills": after, "separation_violations": m["separation"], "collisions": m["collisions"], "nmac": m["nmac"],
        "closest_agent_agent_m": (m["closest_agent_agent"] or {}).get("distance"),
        "alerts": m["alerts"], "emergency_entries": m["emergency_entries"],
        "mean_reference_speed_mps": out_leg["mean_speed_mps"], "max_speed_mps": vmax,
        "speed_fraction": (out_leg["mean_speed_mps"] or 0.0) / vmax,
        "transit_s": transit, "single_agent_alone_s": singles["alone"],
        "single_formation_of_one_s": singles["formation_of_one"],
        "ratio_to_alone": transit / singles["alone"] if transit and singles["alone"] else None,
        "ratio_to_formation_of_one": transit / singles["formation_of_one"]
        if transit and singles["formation_of_one"] else None,
        "max_shape_error_m": f["max_shape_error_m"], "formation": f, "errors": m["errors"],
        "cpu_time_s": time.process_time() - cpu,
    }
    (out / "formation_transit.json").write_text(json.dumps(figures, indent=1, default=float))
    formation_figure(res.formation, BOUND, out / "formation.png")
    for k, v in figures.items():
        if k != "formation":
            print(f"{k}: {v}")
    print(f"figure: {out / 'formation.png'}")


if __name__ == "__main__":
    main()
