"""What a /uavN/state subscription lost is counted from the middleware's publication sequence numbers
(uas_sim.qos.SampleLoss): a burst larger than a shallow queue loses exactly the overwritten samples; the reach and
planner nodes' deep `qos.states()` queue loses none of the same burst."""

from __future__ import annotations

from rclpy.qos import QoSProfile, ReliabilityPolicy

from uas_msgs.msg import AgentState
from uas_sim import qos

BURST = 60   # 6 s of 10 Hz states published while the subscriber's executor does not run


def _burst_through(ros, depth: int) -> qos.SampleLoss:
    probe = ros.helper_node(f"loss_probe_{depth}")
    loss, got = qos.SampleLoss(), []

    def on_state(msg: AgentState, info: dict) -> None:
        loss.observe(info)
        got.append(msg.plan_revision)
    topic = f"/uav{depth}/state"
    profile = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
    probe.create_subscription(AgentState, topic, on_state, profile)
    pub = probe.create_publisher(AgentState, topic, qos.states())
    ros.spin_until(lambda: pub.get_subscription_count() == 1, what="matching")
    pub.publish(AgentState(plan_revision=0))
    ros.spin_until(lambda: len(got) == 1, what="the first sample")
    for k in range(1, BURST + 1):
        pub.publish(AgentState(plan_revision=k))
    ros.spin_until(lambda: got[-1] == BURST, what="the burst's last sample")
    assert loss.received == len(got) and loss.lost == BURST + 1 - len(got)   # every sample seen or counted lost
    return loss


def test_a_shallow_queue_loses_a_burst_and_the_loss_is_counted(ros):
    loss = _burst_through(ros, qos.PERIODIC_DEPTH)
    assert loss.lost >= BURST - 2 * qos.PERIODIC_DEPTH   # the queue kept its last few (delivery may interleave)


def test_the_states_queue_loses_none_of_it(ros):
    assert _burst_through(ros, qos.STATE_DEPTH).lost == 0
