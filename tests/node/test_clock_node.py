"""Clock node: holds time until the named nodes are up, exits at stop_time, takes a new real-time factor live, and
lags (never jumps) after a stall of the host.

These are what let `ros2 launch` (every process started at once, the launch ends when the clock exits) run the
same experiment as `uas-launch` (clock started last, run stopped at the duration).
"""

from __future__ import annotations

import itertools
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from uas_sim.clock_node import ClockNode


def test_time_is_held_until_every_named_node_is_in_the_graph(ros):
    clock = ClockNode(context=ros.context, parameter_overrides=[
        Parameter("wait_for_nodes", value="/probe/waiter /recorder")])   # not spun: ticks are called by hand
    try:
        published = []
        clock._pub.publish = published.append
        clock._tick()
        assert clock.waiting == {"/probe/waiter", "/recorder"} and published == []
        ros.add(Node("waiter", namespace="/probe", context=ros.context))
        ros.add(Node("recorder", context=ros.context))
        ros.spin_until(lambda: {("waiter", "/probe"), ("recorder", "/")} <= set(
            clock.get_node_names_and_namespaces()), timeout=10.0, what="the nodes in the graph")
        clock._tick()
        assert clock.waiting == set() and len(published) == 1
        assert published[0].clock.sec == 0 and published[0].clock.nanosec < 50_000_000   # time starts now, at 0
    finally:
        clock.destroy_node()


def test_real_time_factor_changes_live_without_a_jump_and_bad_values_are_refused(ros):
    clock = ClockNode(context=ros.context, parameter_overrides=[Parameter("real_time_factor", value=2.0)])
    try:
        bad = clock.set_parameters([Parameter("real_time_factor", value=0.0)])[0]
        assert not bad.successful and "real_time_factor: must be > 0" in bad.reason
        assert clock.rtf == 2.0
        before = clock.sim_now_ns()
        assert clock.set_parameters([Parameter("real_time_factor", value=50)])[0].successful   # int accepted
        after = clock.sim_now_ns()
        assert clock.rtf == 50.0 and 0 <= after - before < 0.5e9    # no jump when the rate changes
        t0, w0 = clock.sim_now_ns(), time.monotonic()
        time.sleep(0.1)
        assert (clock.sim_now_ns() - t0) * 1e-9 / (time.monotonic() - w0) > 25.0
        refused = clock.set_parameters([Parameter("tick_rate", value=10.0)])[0]
        assert not refused.successful and "read-only" in refused.reason
    finally:
        clock.destroy_node()


def test_the_clock_process_exits_cleanly_at_stop_time(ros_env):
    exe = Path(sys.executable).parent / "uas-clock"
    done = subprocess.run([str(exe), "--ros-args", "-p", "real_time_factor:=20.0", "-p", "stop_time:=2.0"],
                          env=ros_env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "stop_time 2.0 s reached" in done.stderr and "Traceback" not in done.stderr


def test_a_stalled_host_makes_time_lag_instead_of_jump(ros, monkeypatch):
    wall = [1000.0]
    monkeypatch.setattr("uas_sim.clock_node.time.monotonic", lambda: wall[0])
    clock = ClockNode(context=ros.context, parameter_overrides=[Parameter("real_time_factor", value=2.5)])
    try:
        published = []
        clock._pub.publish = published.append
        ticks = [0.01] * 10 + [3.0] + [0.01] * 10      # a 3 s stall between two ticks of 10 ms
        for dt in ticks:
            wall[0] += dt
            clock._tick()
        sim = [m.clock.sec + m.clock.nanosec * 1e-9 for m in published]
        steps = [b - a for a, b in itertools.pairwise(sim)]
        assert max(steps) <= 2.5 * clock.max_tick_gap + 1e-9       # the stall is one tick of max_tick_gap, not 7.5 s
        assert min(steps) > 0                                        # time never stops or goes back
        assert abs(sum(ticks) - clock.dropped_wall_s - sim[-1] / 2.5) < 1e-6   # every other wall second is sim time
        assert abs(clock.dropped_wall_s - (3.0 - 0.2)) < 1e-9
        with pytest.raises(ValueError, match=r"clock\.max_tick_gap: must be > 0"):
            ClockNode(context=ros.context, parameter_overrides=[Parameter("max_tick_gap", value=0.0)])
    finally:
        clock.destroy_node()
