"""Campaign command: arguments, the per-mode summary (known rows -> known totals), the markdown table, resume."""

from __future__ import annotations

import json

import pytest

from uas_bringup.campaign import _read_rows, parse_args, summarize, summary_markdown


def row(mode: str, index: int, nmac: int = 0, collisions: int = 0, closest: float | None = 300.0) -> dict:
    return {"seed": 1, "index": index, "mode": mode, "agents": 4, "aircraft": 2, "nmac": nmac, "well_clear": 2 * nmac,
            "separation": collisions, "collisions": collisions, "alerts_total": 3, "emergency_time_s": 10.0,
            "coverage_fraction": 0.5, "idleness_average_s": 30.0, "idleness_worst_s": 90.0,
            "wall_time_s": 4.0, "cpu_time_s": 3.0,
            "duration": 90.0, "errors": {"planner: X": 1} if index == 0 else {},
            "closest_agent_aircraft": None if closest is None else {"distance": closest},
            "closest_agent_agent": {"distance": 12.0 + index},
            "nmac_pairs": [{"agent": 0, "aircraft": 1, "count": nmac, "warning_s": 10.0 if index == 0 else 30.0}]
            if nmac else []}


def test_summary_totals_per_mode():
    rows = [row("full", 0), row("full", 1, closest=None), row("no_reach", 0, nmac=2, closest=80.0),
            row("no_reach", 1, nmac=1, collisions=1, closest=120.0),
            {"seed": 1, "index": 2, "mode": "full", "error": "ValueError: x"}, row("no_reach", 2),
            row("no_reach", 3, nmac=9)]   # index 3 has no full run: not compared
    s = summarize(rows)
    assert s["full"]["failed_runs"] == 1 and s["no_reach"]["failed_runs"] == 0 and s["no_reach"]["runs"] == 3
    assert s["full"]["nmac"] == 0 and s["full"]["runs"] == 2 and s["full"]["closest_agent_aircraft_min"] == 300.0
    assert s["no_reach"]["nmac"] == 3 and s["no_reach"]["runs_with_nmac"] == 2   # index 3 left out
    assert s["no_reach"]["nmac_late"] == 2   # index 0's two began 10 s after the aircraft appeared (< 20 s)
    assert s["no_reach"]["collisions"] == 1 and s["no_reach"]["runs_with_collision"] == 1
    assert s["no_reach"]["closest_agent_aircraft_median"] == pytest.approx(120.0)
    assert s["full"]["planner_errors"] == 1 and s["full"]["alerts"] == 6
    table = summary_markdown(s, "title")
    lines = table.splitlines()
    assert lines[0] == "title" and lines[1] == "| metric | full | no_reach |"
    assert "| NMAC encounters (152 m / 30 m) | 0 in 0 runs | 3 in 2 runs |" in lines


def test_arguments_are_checked():
    a = parse_args(["--runs", "3", "--modes", "no_reach,orca", "--out", "x"])
    assert a.modes == ["no_reach", "orca"] and a.jobs == 2
    for bad in (["--modes", "full,bogus"], ["--jobs", "3"], ["--runs", "0"]):
        with pytest.raises(SystemExit):
            parse_args([*bad, "--out", "x"])


def test_resume_reads_complete_lines_only(tmp_path):
    f = tmp_path / "runs.jsonl"
    f.write_text(json.dumps(row("full", 0)) + "\n" + '{"seed": 1, "ind')
    assert [r["index"] for r in _read_rows(f)] == [0]
    assert _read_rows(tmp_path / "missing.jsonl") == []
