"""CI slice of the safety campaign: `uas-campaign` as a real command (worker processes) on a few seeds, every mode
that can run here, compared on the same seeds. Issue #9's target for the full system is 0 NMAC and 0 agent
collisions: both are asserted on the slice. Run 1 had an NMAC with a departure that lifted off 10 s before it
reached an agent until the agents predicted take-offs from ADS-B ground tracks on a runway (runway_intent.py); the
200-run campaign still has NMAC encounters (docs/campaign.md)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from uas_bringup.batch_sim import MODES
from uas_bringup.campaign import mode_available

pytestmark = pytest.mark.system

RUNS = 2
SEED = 1
DURATION = 60.0   # [s] sim time per run (the campaign's default is 90 s): CI time


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    modes = [m for m in MODES if mode_available(m) is None]
    if not modes:
        pytest.skip("no campaign mode can run here")
    out = tmp_path_factory.mktemp("campaign")
    exe = Path(sys.executable).parent / "uas-campaign"
    argv = [str(exe)] if exe.exists() else [sys.executable, "-m", "uas_bringup.campaign"]
    proc = subprocess.run([*argv, "--runs", str(RUNS), "--seed", str(SEED), "--modes", ",".join(modes),
                           "--jobs", "2", "--duration", str(DURATION), "--out", str(out)],
                          capture_output=True, text=True, timeout=900)
    rows = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()] \
        if (out / "runs.jsonl").exists() else []
    return modes, proc, rows, out


@pytest.mark.timeout(960)
def test_campaign_slice_runs_every_mode_on_the_same_seeds_without_collisions(campaign):
    modes, proc, rows, out = campaign
    assert proc.returncode in (0, 1), proc.stdout[-3000:] + proc.stderr[-3000:]   # 1: the full system had an NMAC
    assert sorted((r["index"], r["mode"]) for r in rows) == sorted((i, m) for i in range(RUNS) for m in modes)
    for i in range(RUNS):   # same seeds: every mode flew the same scenario
        same = [r for r in rows if r["index"] == i]
        assert len({(r["scenario"], r["agents"], r["aircraft"]) for r in same}) == 1
    for r in rows:
        assert "error" not in r and not r["faults"], r
        if r["mode"] == "full":
            assert r["collisions"] == 0, r["collision_pairs"]
    summary = (out / "summary.md").read_text()
    assert "| metric | " + " | ".join(modes) + " |" in summary.splitlines()
    assert "NMAC encounters" in summary
    assert f"| runs with an NMAC: fraction [exact 95 % CI], one-sided 95 % upper bound | 0/{RUNS} = 0 %" in summary
    assert all(r["airborne_agent_s"] > 0 and len(r["code_hash"]) == 64 for r in rows)


@pytest.mark.timeout(960)
def test_campaign_names_its_code_and_writes_the_rows_as_a_table(campaign):
    import pyarrow.parquet as pq

    modes, _, rows, out = campaign
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["seed"] == SEED and not manifest["holdout"] and manifest["seed_source"] == "given"
    assert len(manifest["provenance"]["code_hash"]) == 64 and "commit" in manifest["provenance"]
    assert {r["code_hash"] for r in rows} == {manifest["provenance"]["code_hash"]}   # workers ran the same code
    table = pq.read_table(out / "runs.parquet").to_pylist()
    assert sorted((r["index"], r["mode"], r["nmac"]) for r in table) == \
        sorted((r["index"], r["mode"], r["nmac"]) for r in rows)
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["modes"]) == set(modes) and summary["comparisons"]


@pytest.mark.timeout(960)
def test_full_system_has_no_nmac_on_the_slice(campaign):
    modes, proc, rows, _ = campaign
    if "full" not in modes:
        pytest.skip("mode full cannot run here")
    assert proc.returncode == 0
    assert all(r["nmac"] == 0 for r in rows if r["mode"] == "full"), [(r["index"], r["nmac"]) for r in rows]
