"""Rare-event search for NMAC encounters: cross-entropy importance sampling over one-encounter scenarios.

    python -m uas_bringup.rare_event_search --out runs/rare --mode full                   # CE search (default)
    python -m uas_bringup.rare_event_search --out runs/rare-mc --method uniform --runs 40  # the baseline
    uas-launch runs/rare/encounters/<name>.yaml                                           # replay one found

Each sample is (aircraft kind, u) of `encounter_space.EncounterSpace` (the patrol setup of one campaign scenario,
one aircraft, the wind, sensor errors), flown in the batch simulation (`batch_sim.BatchRun`, as the campaign) in
one mode; its score is the run's `nmac_margin` (closest agent–aircraft approach in units of the NMAC cylinder;
< 1 is an NMAC). `rare_event.cross_entropy_search` moves the sampling toward low scores; the importance weights give
the probability of an NMAC per encounter with its interval. Every scenario with an NMAC is written to
`encounters/` as scenario YAML (it replays in `uas-launch`, and in the batch simulation with
`uas-campaign`-equal results: a run is a pure function of its scenario). Output in --out: `samples.jsonl` (one line
per sample, as it finishes), `summary.json` (estimate, events, CPU time, events per CPU hour, the proposals).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from uas_bringup import batch_sim
from uas_bringup import rare_event as rare
from uas_bringup.batch_sim import MODES, BatchRun
from uas_bringup.encounter_space import DIMS, KINDS, EncounterSpace
from uas_bringup.scenario import parse_scenario


class EncounterEvaluator:
    """(kind, u) → (score, info): builds the scenario, flies it, scores it; counts the CPU time it spent."""

    def __init__(self, space: EncounterSpace, mode: str, out: Path | None = None) -> None:
        if mode not in MODES:
            raise ValueError(f"rare-event search: mode must be one of {list(MODES)}, got {mode!r}")
        self.space, self.mode, self.out = space, mode, out
        self.cpu_s = 0.0
        self.runs = 0

    def __call__(self, kind: int, u: np.ndarray) -> tuple[float, dict[str, Any]]:
        started = time.process_time()
        try:
            data = self.space.build(kind, u)
            if data is None:
                return math.inf, {"in_space": False}
            scenario = parse_scenario(data, source="encounter")
            reach = batch_sim.reach_layer(scenario) if self.mode == "full" else None
            m = BatchRun(scenario, self.mode, reach=reach).run().metrics()
            self.runs += 1
        finally:
            self.cpu_s += time.process_time() - started
        margin = m["nmac_margin"]
        score = math.inf if margin is None else float(margin)
        info = {"in_space": True, "kind": KINDS[kind], "nmac": m["nmac"], "nmac_margin": margin,
                "closest_agent_aircraft": m["closest_agent_aircraft"], "cpu_time_s": m["cpu_time_s"],
                "agents": m["agents"], "name": data["name"]}
        if m["nmac"] and self.out is not None:
            path = self.out / "encounters" / f"{data['name']}-{self.runs:04d}.yaml"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(yaml.safe_dump(data, sort_keys=False))
            info["scenario_yaml"] = str(path)
        return score, info


def _sample_row(s: rare.Sample) -> dict[str, Any]:
    return {"stage": s.stage, "kind": KINDS[s.k], "u": [float(x) for x in s.u], "score": s.score,
            "weight": s.weight, **s.info}


def run_search(method: str, space: EncounterSpace, mode: str, out: Path, seed: int, ce: rare.CEConfig,
               runs: int, space_draws: int = 1000) -> dict[str, Any]:
    """One search (`method` "ce" or "uniform") into `out`; returns the summary (also written to summary.json)."""
    out.mkdir(parents=True, exist_ok=True)
    evaluate = EncounterEvaluator(space, mode, out)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
    started = time.perf_counter()
    with (out / "samples.jsonl").open("w") as f:
        def log(s: rare.Sample) -> None:
            f.write(json.dumps(_sample_row(s)) + "\n")
            f.flush()
            print(f"stage {s.stage} {KINDS[s.k]:10s} score {s.score:7.3f} "
                  f"{'NMAC' if s.score < ce.level else ''}", flush=True)

        if method == "ce":
            samples, proposals = rare.cross_entropy_search(evaluate, space.kind_weights, DIMS, ce, rng, log)
        elif method == "uniform":
            samples, proposals = rare.uniform_search(evaluate, space.kind_weights, DIMS, runs, rng, log), []
        else:
            raise ValueError(f"rare-event search: method must be 'ce' or 'uniform', got {method!r}")
    joint = rare.importance_estimate(samples, ce.level)
    in_space, n_space = space.in_space_fraction(space_draws, np.random.default_rng([seed, 8]))
    hours = evaluate.cpu_s / 3600.0
    summary = {
        "method": method, "mode": mode, "seed": seed, "base": [space.base_seed, space.base_index],
        "samples": len(samples), "runs": evaluate.runs, "events": joint.events,
        "cpu_s": evaluate.cpu_s, "wall_s": time.perf_counter() - started,
        "events_per_cpu_hour": joint.events / hours if hours > 0 else None,
        "p_event_and_in_space": joint.as_dict(), "p_in_space": {"fraction": in_space, "draws": n_space},
        # per encounter of the space: divide by P(in the space) (its own Monte Carlo error is ~1/sqrt(draws))
        "p_per_encounter": {k: (v / in_space if in_space > 0 else None)
                            for k, v in joint.as_dict().items() if k in ("estimate", "low", "high")},
        "proposals": [q.as_dict() for q in proposals], "ce": ce.__dict__,
        "min_score": min((s.score for s in samples), default=None),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="rare_event_search", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--method", choices=("ce", "uniform"), default="ce")
    p.add_argument("--mode", choices=MODES, default="full")
    p.add_argument("--seed", type=int, default=1, help="sampling seed (default 1)")
    p.add_argument("--base", default="1:0", help="patrol setup: campaign SEED:INDEX (default 1:0)")
    p.add_argument("--runs", type=int, default=40, help="uniform: samples (default 40)")
    p.add_argument("--samples-per-stage", type=int, default=rare.CEConfig.samples_per_stage)
    p.add_argument("--stages", type=int, default=rare.CEConfig.stages)
    p.add_argument("--final-samples", type=int, default=rare.CEConfig.final_samples)
    p.add_argument("--space-draws", type=int, default=1000,
                   help="geometry-only draws estimating P(in the space) (default 1000, ~30 s CPU)")
    a = p.parse_args(argv)
    try:
        base_seed, base_index = (int(x) for x in a.base.split(":"))
        ce = rare.CEConfig(samples_per_stage=a.samples_per_stage, stages=a.stages, final_samples=a.final_samples)
        if a.runs < 1 or a.space_draws < 1:
            raise ValueError("--runs and --space-draws: must be >= 1")
    except ValueError as exc:
        p.error(str(exc))
    summary = run_search(a.method, EncounterSpace(base_seed, base_index), a.mode, a.out, a.seed, ce, a.runs,
                         a.space_draws)
    print(json.dumps({k: v for k, v in summary.items() if k not in ("proposals", "ce")}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
