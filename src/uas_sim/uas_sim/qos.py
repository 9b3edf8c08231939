"""QoS profiles of the system, defined once and injected into nodes (see the QoS table in README.md).

- latched map and assignments: reliable + transient_local, so a late joiner (a restarted agent) gets the last one;
- periodic streams (agent states, traffic tracks): reliable, keep-last, with a deadline and an AUTOMATIC liveliness
  lease so a dead agent or a dead traffic feed is noticed within about a second;
- alerts and commands: reliable, volatile, a deeper queue (none may be dropped under a burst);
- tubes and markers: reliable, keep-last 1 (only the newest matters).
"""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

LIVELINESS_LEASE_S = 1.0
DEADLINE_S = 1.0


def latched() -> QoSProfile:
    """Maps and assignments: the last message is kept for late joiners."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def periodic() -> QoSProfile:
    """A fixed-rate stream (>= 2 Hz): missing for DEADLINE_S or its publisher dead for the lease is noticed.

    One deadline for every periodic stream keeps publishers and subscribers compatible whatever their rates
    (a subscriber may not request a shorter deadline than the publisher offers).
    """
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=5,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
        deadline=Duration(seconds=DEADLINE_S),
        liveliness=LivelinessPolicy.AUTOMATIC,
        liveliness_lease_duration=Duration(seconds=LIVELINESS_LEASE_S),
    )


def events() -> QoSProfile:
    """Alerts and commands: reliable, nothing dropped under a burst."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=50,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def newest() -> QoSProfile:
    """Tubes, markers, diagnostics: only the newest message matters."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )
