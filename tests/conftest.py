"""Shared fixtures: ROS isolation (LOCALHOST discovery, a per-run domain id), in-process harness, process groups.

Every test process gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (DDS must never leave loopback on these machines)
and one ROS_DOMAIN_ID per test run, chosen from the pid unless the caller (e.g. .ci/run) set one.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from uas_sim.ros_env import ros_environment

REPO = Path(__file__).resolve().parents[1]

_domain = int(os.environ.get("ROS_DOMAIN_ID") or (20 + os.getpid() % 200))
os.environ.update(ros_environment(_domain))


@pytest.fixture
def ros_env() -> dict[str, str]:
    """Environment for child processes: same isolation as this test process."""
    return ros_environment(_domain)


@pytest.fixture
def ros():
    """An in-process RosHarness (private context, nodes on one executor, test-owned /clock)."""
    from ros_harness import RosHarness

    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.close()


@pytest.fixture
def processes(ros_env, tmp_path, request):
    """A ProcessGroup whose processes are always stopped; their logs are printed when the test fails."""
    from ros_harness import ProcessGroup

    group = ProcessGroup(env=ros_env, log_dir=tmp_path)
    try:
        yield group
    finally:
        group.close()
        rep = getattr(request.node, "rep_call", None)
        if rep is not None and rep.failed:
            sys.stderr.write(group.logs() + "\n")


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_runtest_makereport(item, call):
    rep = yield
    setattr(item, f"rep_{rep.when}", rep)
    return rep
