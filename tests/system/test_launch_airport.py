"""The main job, end to end: `uas-launch` runs a shortened, accelerated default (airport) scenario as real
processes; every node comes up, the agents take off and patrol, the helicopter crossing raises tube alerts, no NMAC
happens, the report is written from the recording, and no process is left behind. Then the recording is replayed
through the report again and gives the same metrics."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.system
BIN = Path(sys.executable).parent
DURATION_S = float(os.environ.get("UAS_TEST_LAUNCH_DURATION", "60"))
RTF = float(os.environ.get("UAS_TEST_LAUNCH_RTF", "1.0"))


@pytest.fixture(scope="module")
def airport_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("airport") / "run"
    domain = 150 + os.getpid() % 80
    proc = subprocess.run(
        [str(BIN / "uas-launch"), "airport", "--duration", str(DURATION_S), "--rtf", str(RTF), "--out", str(out),
         "--domain-id", str(domain)],
        capture_output=True, text=True, timeout=DURATION_S / RTF + 240)
    return out, proc


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}").exists() and "zombie" not in Path(f"/proc/{pid}/status").read_text().lower()


def test_run_succeeds_and_leaves_no_process(airport_run):
    out, proc = airport_run
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    pids = json.loads((out / "pids.json").read_text())
    assert {"traffic", "planner", "reach", "clock", "recorder", "agent0"} <= set(pids)
    assert [label for label, pid in pids.items() if _alive(pid)] == []
    assert "[launch] done: exit 0" in proc.stdout


def test_agents_patrol_alerts_happen_and_no_nmac(airport_run):
    out, _ = airport_run
    metrics = json.loads((out / "report" / "metrics.json").read_text())
    assert metrics["counts"]["agents"] == 5 and metrics["counts"]["aircraft"] >= 2
    assert metrics["violations"]["nmac"]["count"] == 0
    assert metrics["closest_approach"]["agent_agent"]["distance"] > 1.0  # no agent collision
    assert metrics["alerts"]["total"] > 0, "the helicopter crossing must raise tube alerts"
    modes = metrics["time_in_mode_s"]
    assert len(modes) == 5 and all(m.get("patrol", 0.0) > 0.0 for m in modes.values()), modes
    assert metrics["coverage"]["final_fraction"] > 0.0
    assert metrics["reach"]["samples"] > 0
    for name in ("map.png", "coverage_age.png", "separation.png", "modes.png"):
        assert (out / "report" / name).stat().st_size > 10_000


def test_report_from_the_recording_is_reproducible(airport_run, tmp_path):
    out, _ = airport_run
    again = subprocess.run([str(BIN / "uas-report"), str(out / "recording.mcap"), "--out", str(tmp_path)],
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr[-2000:]
    first = json.loads((out / "report" / "metrics.json").read_text())
    second = json.loads((tmp_path / "metrics.json").read_text())
    assert first == second
