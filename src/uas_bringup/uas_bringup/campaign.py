"""`uas-campaign`: the randomized safety campaign — N random scenarios, each run in several modes (docs/campaign.md).

    uas-campaign --runs 200 --seed 1 --modes full,daa,no_reach,orca --jobs 2 --out runs/campaign-200

Every run is reproducible from (seed, run index, mode): the scenario is `randomize.random_scenario(seed, index)`,
the batch simulation (`batch_sim.BatchRun`) is deterministic given the scenario. Runs are spread over at most two
worker processes (the machine has two cores). Output in --out:
  runs.jsonl   one JSON object per (index, mode) as it finishes (metrics of `RunResult.metrics` + seed, index);
               with --resume, the (index, mode) pairs already there are not run again;
  summary.md   the per-mode table (what the README quotes), also printed;  summary.json  the same numbers.
Exit code: 0; 1 when the full mode had an NMAC or an agent collision (the campaign's target); 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import subprocess
import sys
import time
import traceback
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uas_bringup import batch_sim
from uas_bringup import campaign_stats as cs
from uas_bringup.batch_sim import MODES, BatchConfig, BatchRun
from uas_bringup.randomize import RandomizeConfig, random_scenario

MAX_JOBS = 2
# An NMAC that begins less than this after the aircraft first appeared airborne left no time to escape: a quadrotor
# level with it needs 30 m / 2 m/s = 15 s to climb out of the NMAC volume, plus detection and reaction (~5 s).
LATE_WARNING_S = 20.0


def mode_available(mode: str) -> str | None:
    """None when `mode` can run here, else why not."""
    if mode == "orca":
        try:
            from uas_controller.orca_baseline import load_rvo23d

            load_rvo23d()
        except ImportError as exc:
            return str(exc)
    if mode == "full":
        return batch_sim.reach_unavailable()
    return None


def run_one(job: tuple[int, int, str, float]) -> dict[str, Any]:
    """One (seed, index, mode, duration) -> its JSON row. Top-level so that worker processes can import it."""
    seed, index, mode, duration = job
    try:
        scenario = random_scenario(seed, index, RandomizeConfig(duration=duration) if duration else None)
        reach = batch_sim.reach_layer(scenario) if mode == "full" else None
        result = BatchRun(scenario, mode, reach=reach).run()
    except Exception as exc:  # one broken run must not end a 600-run campaign: reported as a failed run
        where = traceback.extract_tb(exc.__traceback__)[-1]
        return {"seed": seed, "index": index, "mode": mode,
                "error": f"{type(exc).__name__}: {exc} ({Path(where.filename).name}:{where.lineno})"}
    return {"seed": seed, "index": index, "airborne_agent_s": airborne_agent_seconds(result), **result.metrics()}


def airborne_agent_seconds(result: batch_sim.RunResult, config: BatchConfig | None = None) -> float:
    """Exposure of a run [agent·s]: samples with an agent in the airspace (truth height above
    `BatchConfig.airborne_height`, the metrics' own definition) times the sampling period."""
    cfg = config or BatchConfig()
    return float(sum(np.count_nonzero(p[:, 2] > cfg.airborne_height) for p in result.agent_pos.values())
                 / cfg.control_rate)


def _fmt(v: float | None, digits: int = 1) -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}f}"


def compared_rows(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows of the run indices that finished (or failed) in every mode present: the same seeds everywhere."""
    rows = list(rows)
    modes = {r["mode"] for r in rows}
    common = set.intersection(*({(r["seed"], r["index"]) for r in rows if r["mode"] == m} for m in modes)) \
        if modes else set()
    return [r for r in rows if (r["seed"], r["index"]) in common]


def _rates(rs: list[dict[str, Any]], event: str) -> dict[str, Any]:
    """Per-run proportion and per-flight-hour rate of `event` (a row's count), with exact bounds (campaign_stats).
    The rate is None when a row has no exposure (rows written before `airborne_agent_s` was recorded)."""
    k_runs = sum(1 for r in rs if r[event] > 0)
    out: dict[str, Any] = {f"{event}_per_run": cs.clopper_pearson(k_runs, len(rs)).as_dict(),
                           f"{event}_per_flight_hour": None}
    if all("airborne_agent_s" in r for r in rs):
        hours = sum(r["airborne_agent_s"] for r in rs) / 3600.0
        if hours > 0:
            out[f"{event}_per_flight_hour"] = cs.poisson_rate(sum(int(r[event]) for r in rs), hours).as_dict()
    return out


def summarize(rows: Iterable[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Totals per mode, over the run indices that finished (or failed) in every mode present: same seeds."""
    rows = compared_rows(rows)
    by_mode: dict[str, list[dict]] = {}
    failed: dict[str, int] = {}
    for r in rows:
        if "error" in r:
            failed[r["mode"]] = failed.get(r["mode"], 0) + 1
        else:
            by_mode.setdefault(r["mode"], []).append(r)
    out = {}
    for mode, rs in by_mode.items():
        def col(key: str, rs=rs) -> np.ndarray:
            return np.array([float(r[key]) for r in rs])

        ca = [r["closest_agent_aircraft"]["distance"] for r in rs if r["closest_agent_aircraft"]]
        cg = [r["closest_agent_agent"]["distance"] for r in rs if r["closest_agent_agent"]]
        out[mode] = {
            "runs": len(rs), "failed_runs": failed.get(mode, 0),
            "agents": int(col("agents").sum()), "aircraft": int(col("aircraft").sum()),
            "nmac": int(col("nmac").sum()), "runs_with_nmac": int((col("nmac") > 0).sum()),
            "nmac_late": sum(p["count"] for r in rs for p in r.get("nmac_pairs", ())
                             if p.get("warning_s", np.inf) < LATE_WARNING_S),
            "well_clear": int(col("well_clear").sum()), "separation": int(col("separation").sum()),
            "collisions": int(col("collisions").sum()), "runs_with_collision": int((col("collisions") > 0).sum()),
            "closest_agent_aircraft_min": min(ca) if ca else None,
            "closest_agent_aircraft_median": float(np.median(ca)) if ca else None,
            "closest_agent_agent_min": min(cg) if cg else None,
            "alerts": int(col("alerts_total").sum()),
            "emergency_time_s_per_run": float(col("emergency_time_s").mean()),
            "coverage_fraction_mean": float(col("coverage_fraction").mean()),
            "idleness_average_s_mean": float(col("idleness_average_s").mean()),
            "idleness_worst_s_mean": float(col("idleness_worst_s").mean()),
            "planner_errors": int(sum(sum(r.get("errors", {}).values()) for r in rs)),
            "wall_time_s_per_run": float(col("wall_time_s").mean()),
            "cpu_time_s_per_run": float(col("cpu_time_s").mean()),
            "sim_time_s_per_run": float(col("duration").mean()),
            "airborne_agent_h": sum(r["airborne_agent_s"] for r in rs) / 3600.0
            if all("airborne_agent_s" in r for r in rs) else None,
            **_rates(rs, "nmac"), **_rates(rs, "collisions"),
        }
    return out


def _closest(r: dict[str, Any]) -> float:
    c = r.get("closest_agent_aircraft")
    return float(c["distance"]) if c else math.nan


def compare(rows: Iterable[dict[str, Any]], modes: Sequence[str]) -> list[dict[str, Any]]:
    """Paired tests between every two modes on the run indices both finished (campaign_stats): runs with an NMAC
    (exact McNemar), NMAC encounters per flight hour (conditional binomial), coverage and closest agent–aircraft
    approach (Wilcoxon signed-rank)."""
    ok: dict[str, dict[tuple[int, int], dict]] = {}
    for r in rows:
        if "error" not in r:
            ok.setdefault(r["mode"], {})[(r["seed"], r["index"])] = r
    out = []
    present = [m for m in modes if m in ok]
    for i, a in enumerate(present):
        for b in present[i + 1:]:
            keys = sorted(ok[a].keys() & ok[b].keys())
            if not keys:
                continue
            ra, rb = [ok[a][k] for k in keys], [ok[b][k] for k in keys]
            tests = [cs.mcnemar_exact([r["nmac"] > 0 for r in ra], [r["nmac"] > 0 for r in rb], a, b)]
            if all("airborne_agent_s" in r for r in ra + rb):
                ha, hb = (sum(r["airborne_agent_s"] for r in x) / 3600.0 for x in (ra, rb))
                if ha > 0 and hb > 0:
                    tests.append(cs.poisson_ratio_test(sum(r["nmac"] for r in ra), ha,
                                                       sum(r["nmac"] for r in rb), hb, a, b))
            tests.append(cs.wilcoxon_paired([r["coverage_fraction"] for r in ra],
                                            [r["coverage_fraction"] for r in rb], "coverage fraction", a, b))
            tests.append(cs.wilcoxon_paired([_closest(r) for r in ra], [_closest(r) for r in rb],
                                            "closest agent-aircraft distance", a, b))
            out += [t.as_dict() for t in tests]
    return out


def summary_markdown(summary: dict[str, dict[str, Any]], header: str = "") -> str:
    modes = [m for m in MODES if m in summary]
    rows = [
        ("runs (failed)", lambda s: f"{s['runs']} ({s['failed_runs']})"),
        ("NMAC encounters (152 m / 30 m)", lambda s: f"{s['nmac']} in {s['runs_with_nmac']} runs"),
        (f"... of them < {LATE_WARNING_S:.0f} s after the aircraft appeared", lambda s: str(s["nmac_late"])),
        ("well-clear encounters (610 m / 76 m)", lambda s: str(s["well_clear"])),
        ("agent–agent separation violations", lambda s: str(s["separation"])),
        ("agent collisions (< 0.5 m)", lambda s: f"{s['collisions']} in {s['runs_with_collision']} runs"),
        ("closest agent–aircraft, min / median [m]",
         lambda s: f"{_fmt(s['closest_agent_aircraft_min'])} / {_fmt(s['closest_agent_aircraft_median'])}"),
        ("closest agent–agent, min [m]", lambda s: _fmt(s["closest_agent_agent_min"], 2)),
        ("tube alert messages (conflicts x reach periods)", lambda s: str(s["alerts"])),
        ("time in EMERGENCY_AVOID per run [agent·s]", lambda s: _fmt(s["emergency_time_s_per_run"])),
        ("coverage fraction (mean)", lambda s: _fmt(s["coverage_fraction_mean"], 3)),
        ("idleness average / worst (mean) [s]",
         lambda s: f"{_fmt(s['idleness_average_s_mean'])} / {_fmt(s['idleness_worst_s_mean'])}"),
        ("planner exceptions (counted, run continued)", lambda s: str(s["planner_errors"])),
        ("CPU / wall time per run [s] (sim time per run)",
         lambda s: f"{_fmt(s['cpu_time_s_per_run'], 1)} / {_fmt(s['wall_time_s_per_run'], 1)} "
                   f"({_fmt(s['sim_time_s_per_run'], 0)})"),
        ("exposure: airborne agent hours", lambda s: _fmt(s.get("airborne_agent_h"), 2)),
    ]
    conf = f"{100 * cs.CONFIDENCE:.0f} %"
    for event, name in (("nmac", "NMAC"), ("collisions", "agent collision")):
        rows += [(f"runs with an {name}: fraction [exact {conf} CI], one-sided {conf} upper bound",
                  lambda s, e=event: _proportion_cell(s.get(f"{e}_per_run"))),
                 (f"{name} encounters per flight hour [exact {conf} CI], one-sided upper bound",
                  lambda s, e=event: _rate_cell(s.get(f"{e}_per_flight_hour")))]
    lines = [header] if header else []
    lines += ["| metric | " + " | ".join(modes) + " |", "|---|" + "---|" * len(modes)]
    lines += [f"| {name} | " + " | ".join(f(summary[m]) for m in modes) + " |" for name, f in rows]
    return "\n".join(lines) + "\n"


def _pct(x: float) -> str:
    return f"{100 * x:.2g} %" if x > 0 else "0 %"


def _proportion_cell(p: dict | None) -> str:
    if p is None:
        return "–"
    return f"{p['k']}/{p['n']} = {_pct(p['estimate'])} [{_pct(p['low'])}, {_pct(p['high'])}], ≤ {_pct(p['upper'])}"


def _rate_cell(r: dict | None) -> str:
    if r is None:
        return "– (no exposure recorded)"
    return (f"{r['k']} / {r['exposure']:.1f} h = {r['estimate']:.3g} /h [{r['low']:.3g}, {r['high']:.3g}], "
            f"≤ {r['upper']:.3g} /h")


def comparisons_markdown(comparisons: Sequence[dict[str, Any]]) -> str:
    """The paired tests as a table: can the modes be told apart on these runs?"""
    if not comparisons:
        return ""
    lines = [f"Paired comparisons on the same seeds (two-sided p; told apart when p < "
             f"{1 - cs.CONFIDENCE:.2g}; campaign_stats.py):", "",
             "| modes | test | data | p | told apart |", "|---|---|---|---|---|"]
    for c in comparisons:
        data = ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in c["detail"].items())
        lines.append(f"| {c['a']} vs {c['b']} | {c['test']} | {data} | {c['p_value']:.3g} | "
                     f"{'yes' if c['told_apart'] else 'no'} |")
    return "\n".join(lines) + "\n"


def _read_rows(path: Path) -> list[dict]:
    if not path.exists():
        return []
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue  # a line cut by an interrupted run
    return rows


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="uas-campaign", description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=10, help="number of random scenarios (default 10)")
    p.add_argument("--seed", type=int, default=1, help="campaign seed (default 1)")
    p.add_argument("--start", type=int, default=0, help="first run index (default 0)")
    p.add_argument("--modes", default=",".join(MODES), help=f"comma-separated subset of {','.join(MODES)}")
    p.add_argument("--jobs", type=int, default=MAX_JOBS, help=f"worker processes, at most {MAX_JOBS}")
    p.add_argument("--duration", type=float, default=0.0, help="sim time per run [s] (default: RandomizeConfig)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--resume", action="store_true", help="skip the (index, mode) pairs already in runs.jsonl")
    p.add_argument("--summary-only", action="store_true",
                   help="run nothing: summarize the runs already in runs.jsonl (e.g. of a campaign still running)")
    args = p.parse_args(argv)
    modes = [m for m in args.modes.split(",") if m]
    if not modes or any(m not in MODES for m in modes):
        p.error(f"--modes: must be a comma-separated subset of {','.join(MODES)}, got {args.modes!r}")
    if args.runs < 1 or args.start < 0 or not 1 <= args.jobs <= MAX_JOBS or args.duration < 0:
        p.error(f"--runs >= 1, --start >= 0, 1 <= --jobs <= {MAX_JOBS}, --duration >= 0")
    args.modes = modes
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    modes = []
    for m in args.modes:
        why = mode_available(m)
        if why is None:
            modes.append(m)
        else:
            print(f"uas-campaign: mode {m!r} skipped: {why}", file=sys.stderr)
    if not modes:
        print("uas-campaign: no mode can run", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    runs_file = args.out / "runs.jsonl"
    rows = [r for r in _read_rows(runs_file) if r.get("seed") == args.seed] if args.resume or args.summary_only \
        else []
    if args.summary_only:
        rows = [r for r in rows if args.start <= r["index"] < args.start + args.runs]
    done = {(r["index"], r["mode"]) for r in rows}
    jobs = [] if args.summary_only else [(args.seed, i, m, args.duration) for i in range(args.start,
                                                                                      args.start + args.runs)
                                         for m in modes if (i, m) not in done]
    print(f"uas-campaign: seed {args.seed}, runs {args.start}..{args.start + args.runs - 1}, modes {modes}, "
          f"{len(jobs)} jobs on {args.jobs} worker(s) -> {args.out}", flush=True)
    started = time.perf_counter()
    with runs_file.open("a" if args.resume or args.summary_only else "w") as out:
        ctx = multiprocessing.get_context("fork")
        with ctx.Pool(processes=max(1, min(args.jobs, len(jobs))), maxtasksperchild=20) as pool:
            for n, row in enumerate(pool.imap_unordered(run_one, jobs), 1):
                out.write(json.dumps(row) + "\n")
                out.flush()
                rows.append(row)
                if "error" in row:
                    print(f"[{n}/{len(jobs)}] run {row['index']:4d} {row['mode']:8s} FAILED: {row['error']}",
                          flush=True)
                    continue
                print(f"[{n}/{len(jobs)}] run {row['index']:4d} {row['mode']:8s} {row['agents']:2d} agents "
                      f"{row['aircraft']} aircraft  NMAC {row['nmac']}  collisions {row['collisions']}  "
                      f"cpu {row['cpu_time_s']:.1f} s wall {row['wall_time_s']:.1f} s", flush=True)
    elapsed = time.perf_counter() - started
    summary = summarize(r for r in rows if r["mode"] in modes)
    summary = {m: summary[m] for m in modes if m in summary}
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=Path(__file__).parent).stdout.strip() or "unknown"
    compared = next(iter(summary.values()))["runs"] + next(iter(summary.values()))["failed_runs"] if summary else 0
    header = (f"Safety campaign, seed {args.seed}, runs {args.start}..{args.start + args.runs - 1}, "
              f"{compared} compared in every mode "
              f"({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; {elapsed:.0f} s wall on {args.jobs} "
              f"worker(s), {len(jobs)} runs this invocation, commit {commit})\n")
    comparisons = compare(compared_rows(r for r in rows if r["mode"] in modes), modes)
    text = summary_markdown(summary, header) + "\n" + comparisons_markdown(comparisons)
    (args.out / "summary.md").write_text(text)
    (args.out / "summary.json").write_text(json.dumps({"modes": summary, "comparisons": comparisons}, indent=2))
    print(text)
    full = summary.get("full")
    return 1 if full is not None and (full["nmac"] or full["collisions"]) else 0


if __name__ == "__main__":
    sys.exit(main())
