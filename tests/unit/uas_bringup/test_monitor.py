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
