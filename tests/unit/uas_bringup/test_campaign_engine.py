"""A campaign run is a pure function of (seed, index, mode, duration): the same row whatever ran before it in the
process, whichever local worker computes it, and on Ray (bound to loopback, one CPU) as on the process pool."""

from __future__ import annotations

import pytest

from uas_bringup.campaign import run_one
from uas_bringup.campaign_engine import ProcessPoolEngine

TIMING = ("wall_time_s", "cpu_time_s", "timings_s")   # the only fields that depend on the machine
# Two short runs (12 s of sim time: take-off and the first planner assignments) in two modes of two scenarios.
JOBS = [(7, 0, "no_reach", 12.0), (7, 1, "daa", 12.0)]


def outcome(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in TIMING}


def by_job(rows) -> dict:
    return {(r["seed"], r["index"], r["mode"]): outcome(r) for r in rows}


@pytest.fixture(scope="module")
def in_process() -> dict:
    rows = [run_one(JOBS[1]), run_one(JOBS[0])]   # the second job first: history must not matter
    assert all("error" not in r for r in rows), rows
    return by_job(rows)


def test_a_run_is_the_same_after_other_runs_in_the_same_process(in_process):
    again = by_job([run_one(JOBS[1])])
    key = (7, 1, "daa")
    assert again[key] == in_process[key]
    assert in_process[key]["airborne_agent_s"] > 0 and in_process[key]["agents"] >= 3   # the runs flew


def test_local_worker_processes_give_the_same_rows(in_process):
    rows = list(ProcessPoolEngine(2).map(run_one, JOBS))
    assert by_job(rows) == in_process


@pytest.mark.timeout(300)
def test_ray_local_gives_the_same_rows_as_the_process_pool(in_process):
    pytest.importorskip("ray", reason="Ray is an optional extra: .venv/bin/pip install -c requirements/python.txt "
                                      "-r requirements/ray.txt")
    from uas_bringup.campaign_engine import RayEngine

    engine = RayEngine(install=False, num_cpus=1, _node_ip_address="127.0.0.1")
    try:
        assert engine.workers == 1 and "Ray (local" in engine.describe()
        rows = list(engine.map(run_one, JOBS))
    finally:
        engine.shutdown()
    assert by_job(rows) == in_process
