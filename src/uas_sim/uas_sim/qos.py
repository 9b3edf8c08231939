"""QoS profiles of the system, defined once and injected into nodes (see the QoS table in README.md).

- latched map and assignments: reliable + transient_local, so a late joiner (a restarted agent) gets the last one;
- periodic streams (agent states, traffic tracks): reliable, keep-last, with a deadline and an AUTOMATIC liveliness
  lease so a dead agent or a dead traffic feed is noticed within about a second;
- alerts and commands: reliable, volatile, a deeper queue (none may be dropped under a burst);
- tubes and markers: reliable, keep-last 1 (only the newest matters);
- agent states where every sample counts (the agent's publisher, the reach and planner subscriptions): the periodic
  profile with a deep queue (`states()`), and `SampleLoss` counts what a subscription still lost.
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
PERIODIC_DEPTH = 5
# /uavN/state where every sample counts: 10 s of 10 Hz states (4 s of wall time at RTF 2.5), so a subscriber whose
# executor stalls (a loaded host) or a writer whose reader's DDS thread is starved drops none; sized by the soak
# (bench/soak.py, docs/faults-and-multihost.md "Soak"): the depth 5 of `periodic()` lost samples there
STATE_DEPTH = 100


def latched() -> QoSProfile:
    """Maps and assignments: the last message is kept for late joiners."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def periodic(depth: int = PERIODIC_DEPTH) -> QoSProfile:
    """A fixed-rate stream (>= 2 Hz): missing for DEADLINE_S or its publisher dead for the lease is noticed.

    One deadline for every periodic stream keeps publishers and subscribers compatible whatever their rates
    (a subscriber may not request a shorter deadline than the publisher offers); the depth does not matter for
    compatibility.
    """
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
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


def states() -> QoSProfile:
    """/uavN/state where no sample may be lost (the agent's publisher, the reach and planner subscriptions)."""
    return periodic(STATE_DEPTH)


SEQUENCE_UNSUPPORTED = 2**64 - 1  # rmw's "no publication sequence number" (RMW_MESSAGE_INFO_SEQUENCE_NUMBER_...)


class SampleLoss:
    """Samples of one topic's publisher that a subscription never got: gaps in the publication sequence numbers of
    the MessageInfo (a subscription callback taking (msg, info)). A restarted publisher starts again at 1: counted
    from there. Samples published before the subscription matched are not losses (the first one seen starts it)."""

    def __init__(self) -> None:
        self.lost = 0
        self.received = 0
        self._last: int | None = None

    def observe(self, info: dict) -> int:
        """Take one sample's MessageInfo; returns the samples lost just before it."""
        self.received += 1
        seq = int(info.get("publication_sequence_number") or 0)
        if seq <= 0 or seq >= SEQUENCE_UNSUPPORTED:
            return 0
        gap = 0 if self._last is None or seq <= self._last else seq - self._last - 1
        self._last = seq
        self.lost += gap
        return gap
