"""The launcher's progress line states the report's coverage: the monitor fed the states of a run ends at the
`coverage.final_fraction` that the report computes from the recording of the same run (one definition)."""

from __future__ import annotations

import pytest
from unit.uas_bringup.test_report import scene_messages

from uas_bringup.launcher import _progress_line
from uas_bringup.monitor import RunMonitor
from uas_bringup.report import ReportOptions, compute_report, extract
from uas_bringup.scenario import load_scenario


@pytest.fixture
def monitor():
    mon = RunMonitor(load_scenario("airport"))
    yield mon
    mon.close()


def test_progress_coverage_is_the_reports_final_fraction(monitor):
    msgs = sorted(scene_messages(), key=lambda m: m[1])
    assert monitor.coverage == 0.0   # no map yet
    for topic, _, msg in msgs:
        if topic == "/planner/corridors":
            monitor._on_map(msg)
        elif topic.endswith("/state"):
            monitor._on_state(msg)
    report, *_ = compute_report(extract([(t, ns * 1e-9, m) for t, ns, m in msgs]), options=ReportOptions())
    final = report["coverage"]["final_fraction"]
    assert 0.2 < final < 1.0   # the scene covers a real part of the area, not all of it
    assert monitor.coverage == pytest.approx(final, abs=1e-12)
    assert f"coverage {100 * final:5.1f} %" in _progress_line(monitor, 10.0)


def test_progress_closest_approaches_come_from_truth_when_it_covers_the_run(monitor):
    """With /sim/truth the live view uses the report's (the campaign's) definitions and says so; without, estimates."""
    from unit.uas_bringup.test_report import truth_messages

    scenario_agents = sorted(monitor._agent_ids)
    msgs = sorted(scene_messages() + truth_messages(agents=scenario_agents[:3]), key=lambda m: m[1])
    for topic, _, msg in msgs:
        if topic.endswith("/state"):
            monitor._on_state(msg)
        elif topic == "/traffic/tracks":
            monitor._on_tracks(msg)
    assert monitor.summary()["safety_source"] == "estimates"
    for topic, _, msg in msgs:
        if topic == "/sim/truth":
            monitor._on_truth(msg)
    assert monitor.summary()["safety_source"] == "estimates"   # the airport has 5 agents: 2 without truth
    monitor._agent_ids = set(scenario_agents[:3])
    s = monitor.summary()
    report, *_ = compute_report(extract([(t, ns * 1e-9, m) for t, ns, m in msgs]), options=ReportOptions())
    ca = report["closest_approach"]
    assert s["safety_source"] == "truth" and report["safety_source"]["used"] == "truth"
    assert s["min_agent_agent"] == pytest.approx(ca["agent_agent"]["distance"])   # uav2, 8 m up, counts on truth
    # the live view holds the latest aircraft truth (2 Hz) where the report interpolates it: within 0.1 s of motion
    assert s["min_agent_aircraft"] == pytest.approx(ca["agent_aircraft"]["distance"], abs=0.1)
    assert "closest (truth)" in _progress_line(monitor, 10.0)
