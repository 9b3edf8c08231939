"""A publication that stops says why (uas_sim/watchdog.py): once per stall, a log line and a /diagnostics status with
the cause — sim time stuck (no /clock) or sim time running while the publishing callback did not."""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter

from uas_sim import qos
from uas_sim.watchdog import PublicationWatchdog


def test_a_stalled_publication_is_logged_and_in_diagnostics_with_its_cause(ros):
    node = ros.add(Node("talker", namespace="/uav7", context=ros.context,
                        parameter_overrides=[Parameter("use_sim_time", value=True)]))
    diags: list[DiagnosticArray] = []
    probe = ros.helper_node("diag_probe")
    probe.create_subscription(DiagnosticArray, "/diagnostics", diags.append, qos.events())
    dog = PublicationWatchdog(node, "state publication", stall_s=0.3, check_s=0.05)
    try:
        ros.run_for(0.2)
        time.sleep(0.5)                       # not armed yet: nothing was published, so nothing stalled
        ros.spin_until(lambda: True)
        assert dog.stalls == 0
        ros.run_for(0.1)
        dog.beat()
        time.sleep(0.5)                       # neither the clock nor the callback moves: sim time stuck
        ros.spin_until(lambda: bool(diags), what="the stall's diagnostics")
        status = diags[-1].status[0]
        assert dog.stalls == 1 and status.level == DiagnosticStatus.ERROR
        assert status.name == "/uav7/talker: state publication"
        assert status.message.startswith("state publication stalled for") and "sim time stuck" in status.message
        time.sleep(0.3)
        assert dog.stalls == 1                # once per stall
        dog.beat()                            # resumes; now the clock runs but the callback does not
        ros.run_for(1.0)
        ros.spin_until(lambda: len(diags) >= 2 and dog.stalls == 2, what="the second stall")
        assert "executor blocked" in diags[-1].status[0].message
    finally:
        dog.stop()
