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
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from uas_bringup.batch_sim import BatchConfig, BatchRun, reach_layer
from uas_bringup.report_figures import formation_figure
from uas_bringup.scenario import AgentSpec, load_scenario
from uas_controller.modes import Mode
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


def _run(job: tuple[str, str, str]) -> tuple[str, dict, dict | None]:
    """One batch run (in a worker process): 'main' (the scenario, `mode`) or a single agent ('alone' / 'one')."""
    name, scenario, mode = job
    sc, cfg = load_scenario(scenario), BatchConfig()
    leg = float(np.hypot(*(np.asarray(sc.formation.gate) - np.mean([a.start[:2] for a in sc.agents], axis=0))))
    if name != "main":
        sc, mode = _single(sc, name == "one"), "no_reach"
    res = BatchRun(sc, mode, cfg, reach=reach_layer(sc, cfg) if mode == "full" else None).run()
    m = res.metrics(cfg)
    m["flown_leg_s"] = _flown(res, sc.agents[0].start, leg) if name == "alone" else None
    if res.formation is not None:   # agent-seconds in EMERGENCY_AVOID during the outbound transit and after it
        out = m["formation"]["legs"]["out"]
        start, done = out["assembled_s"] or 0.0, out["done_s"] or np.inf
        ea = np.array([[mode is Mode.EMERGENCY_AVOID for mode in modes] for modes in res.agent_mode.values()])
        dt = 1.0 / cfg.control_rate
        during = (res.t >= start) & (res.t <= done)
        m["emergency_agent_s"] = {"before_transit": float(ea[:, res.t < start].sum() * dt),
                                  "during_transit": float(ea[:, during].sum() * dt),
                                  "after_release": float(ea[:, res.t > done].sum() * dt)}
    return name, m, res.formation


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="formation_transit")
    p.add_argument("--mode", default="full", choices=("full", "no_reach"))
    p.add_argument("--out", default="formation_out")
    a = p.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    sc = load_scenario(a.scenario)
    cpu = time.process_time()
    with ProcessPoolExecutor(3) as pool:   # the three runs are independent: main, one agent alone, a formation of one
        runs = {name: (m, form) for name, m, form in pool.map(_run, [(n, a.scenario, a.mode)
                                                                    for n in ("main", "alone", "one")])}
    m, formation = runs["main"]
    f = m["formation"]
    out_leg = f["legs"]["out"]
    vmax = load_vehicle(sc.agents[0].vehicle).max_speed
    singles = {"alone": runs["alone"][0]["flown_leg_s"],
               "formation_of_one": runs["one"][0]["formation"]["legs"]["out"]["done_s"]}
    after = []
    for at, ident in formation["kills"]:
        rec = next((r for r in f["reconfigurations"] if r["t_s"] >= at), None)
        after.append({"agent": ident, "killed_s": at, "reassigned_s": rec["t_s"] if rec else None,
                      "below_bound_after_kill_s": (rec["t_s"] + rec["recovered_after_s"] - at)
                      if rec and rec["recovered_after_s"] is not None else None,
                      "peak_error_m": rec["peak_error_m"] if rec else None})
    transit = out_leg["done_s"]
    t, err = formation["t"], formation["shape_error"]
    steady = np.isfinite(err) & (t > (out_leg["assembled_s"] or 0.0) + 30.0) & \
        (t < (formation["kills"][0][0] if formation["kills"] else np.inf))
    figures = {
        "scenario": sc.name, "mode": a.mode, "agents": len(sc.agents), "leg_length_m": out_leg["length_m"],
        "kills": after, "separation_violations": m["separation"], "collisions": m["collisions"], "nmac": m["nmac"],
        "closest_agent_agent_m": (m["closest_agent_agent"] or {}).get("distance"),
        "alerts": m["alerts"], "emergency_entries": m["emergency_entries"],
        "emergency_agent_s": m.get("emergency_agent_s"),
        "steady_shape_error_max_m": float(err[steady].max()) if steady.any() else None,
        "mean_reference_speed_mps": out_leg["mean_speed_mps"], "max_speed_mps": vmax,
        "speed_fraction": (out_leg["mean_speed_mps"] or 0.0) / vmax,
        "transit_s": transit, "single_agent_alone_s": singles["alone"],
        "single_formation_of_one_s": singles["formation_of_one"],
        "ratio_to_alone": transit / singles["alone"] if transit and singles["alone"] else None,
        "ratio_to_formation_of_one": transit / singles["formation_of_one"]
        if transit and singles["formation_of_one"] else None,
        "max_shape_error_m": f["max_shape_error_m"], "formation": f, "errors": m["errors"],
        "cpu_time_s_main_run": m["cpu_time_s"], "cpu_time_s_this_process": time.process_time() - cpu,
    }
    (out / "formation_transit.json").write_text(json.dumps(figures, indent=1, default=float))
    formation_figure(formation, BOUND, out / "formation.png")
    for k, v in figures.items():
        if k != "formation":
            print(f"{k}: {v}")
    print(f"figure: {out / 'formation.png'}")


if __name__ == "__main__":
    main()
