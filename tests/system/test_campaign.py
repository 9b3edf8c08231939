"""CI slice of the safety campaign: `uas-campaign` as a real command (worker processes) on a few seeds, every mode
that can run here; the full system must have 0 NMAC and 0 agent collisions on them (issue #9 target)."""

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


@pytest.mark.timeout(180)
def test_campaign_slice_all_available_modes(tmp_path):
    modes = [m for m in MODES if mode_available(m) is None]
    if not modes:
        pytest.skip("no campaign mode can run here")
    exe = Path(sys.executable).parent / "uas-campaign"
    argv = [str(exe)] if exe.exists() else [sys.executable, "-m", "uas_bringup.campaign"]
    proc = subprocess.run([*argv, "--runs", str(RUNS), "--seed", str(SEED), "--modes", ",".join(modes),
                           "--jobs", "2", "--out", str(tmp_path)], capture_output=True, text=True, timeout=170)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    rows = [json.loads(line) for line in (tmp_path / "runs.jsonl").read_text().splitlines()]
    assert sorted((r["index"], r["mode"]) for r in rows) == sorted((i, m) for i in range(RUNS) for m in modes)
    for i in range(RUNS):   # same seeds: every mode flew the same scenario
        same = [r for r in rows if r["index"] == i]
        assert len({(r["scenario"], r["agents"], r["aircraft"]) for r in same}) == 1
    for r in rows:
        assert not r["faults"], r["faults"]
        if r["mode"] == "full":
            assert r["nmac"] == 0 and r["collisions"] == 0, r
    summary = (tmp_path / "summary.md").read_text()
    assert "| metric | " + " | ".join(modes) + " |" in summary.splitlines()
    assert "NMAC encounters" in summary
