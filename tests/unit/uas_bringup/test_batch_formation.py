"""A formation transit in the batch simulation (uas_bringup/batch_sim.py) with the reach layer (mode full): every
live agent's tube is checked each reach period during the transit, the formation needs no alert, a killed agent
is noticed by its state timeout and the shape recovers within 20 s, with no separation violation (the one
definition: safety_metrics via RunResult.metrics); the run report draws the formation error (report_figures)."""

from __future__ import annotations

import pytest

from uas_bringup.batch_sim import BatchConfig, BatchRun, reach_layer
from uas_bringup.scenario import parse_scenario

SCENARIO = {
    "schema_version": 1, "name": "formation_small", "duration": 66.0, "seed": 3,
    "origin": {"lat": 52.46, "lon": 5.52, "alt": 0.0},
    "area": {"polygon": [[-300, 130], [300, 130], [300, 400], [-300, 400]], "sensor_range": 50.0,
             "decay_time": 300.0, "patrol_altitude": 30.0},
    "agents": {"count": 3, "start_line": [[-60, 0], [60, 0]]},
    "formation": {"shape": "wedge", "spacing": 60.0, "gate": [0, 130]},
    "faults": [{"at": 36.0, "kill": "agent", "id": 1}],
    "safety": {"uncertified": True},
}


@pytest.fixture(scope="module")
def flown():
    sc = parse_scenario(SCENARIO)
    cfg = BatchConfig(physics_rate=50.0)     # the tracker is stable at 50 Hz; 200 Hz costs 4× the CPU here
    reach = reach_layer(sc, cfg)
    cycles = []
    step = reach.step

    def recording(t, agents, tracks, picture_time):
        checked, alerts = step(t, agents, tracks, picture_time)
        cycles.append((t, set(agents), set(checked)))
        return checked, alerts

    reach.step = recording
    run = BatchRun(sc, "full", cfg, reach=reach)
    result = run.run()
    return result, result.metrics(cfg), cycles, reach


def test_the_reach_layer_checks_every_live_agents_tube_during_the_transit(flown):
    _, m, cycles, reach = flown
    legs = m["formation"]["legs"]["out"]
    during = [c for c in cycles if legs["assembled_s"] <= c[0] <= legs["done_s"]]
    assert len(during) >= 20
    assert all(live and live <= checked for _, live, checked in during)   # (a killed one's last tube is kept)
    assert {1} <= {a for _, live, _ in cycles[:5] for a in live} and all(1 not in live for t, live, _ in cycles
                                                                         if t > 36.0)
    assert dict(reach.onsets) == {} and m["alerts_total"] == 0 and m["emergency_entries"] == {}


def test_a_killed_agent_is_dropped_and_the_shape_recovers_within_twenty_seconds(flown):
    _, m, _, _ = flown
    rec = m["formation"]["reconfigurations"]
    assert [(r["members"], r["leg"]) for r in rec] == [(2, "out")]
    assert 36.0 < rec[0]["t_s"] <= 37.2
    assert rec[0]["recovered_after_s"] is not None and rec[0]["t_s"] + rec[0]["recovered_after_s"] - 36.0 <= 20.0
    assert m["formation"]["legs"]["out"]["done_s"] is not None


def test_no_separation_violation_and_the_killed_agent_leaves_the_metrics(flown):
    _, m, _, _ = flown
    assert m["separation"] == 0 and m["collisions"] == 0
    assert m["closest_agent_agent"]["distance"] > 30.0


def test_the_run_report_draws_the_formation_error(flown, tmp_path):
    from uas_bringup.report_figures import formation_figure

    path = formation_figure(flown[0].formation, 2.0, tmp_path / "formation.png")
    assert path.stat().st_size > 10_000
