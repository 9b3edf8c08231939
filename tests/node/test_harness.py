"""The in-process harness steps sim time deterministically: timers fire exactly on their period."""

import itertools

from rclpy.node import Node


def test_sim_time_timer_fires_on_every_period(ros):
    node = ros.add(Node("ticker", **ros.node_kwargs()))
    ticks: list[int] = []
    node.create_timer(0.1, lambda: ticks.append(node.get_clock().now().nanoseconds))
    ros.step(0.0)  # publish the start time; the timer fires once at the jump
    ros.run_for(1.0, dt=0.01)
    assert len(ticks) == 11
    assert {b - a for a, b in itertools.pairwise(ticks)} == {100_000_000}
    assert ticks[-1] == round(ros.now * 1e9)


def test_run_until_raises_on_sim_timeout(ros):
    ros.add(Node("idle", **ros.node_kwargs()))
    try:
        ros.run_until(lambda: False, timeout_sim=0.05, what="never")
    except TimeoutError as exc:
        assert "never" in str(exc)
    else:
        raise AssertionError("run_until must raise when the condition is not reached")
