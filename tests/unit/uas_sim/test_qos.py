"""Agent-state streams: the deep profile where every sample counts, and the count of what a subscription lost."""

from __future__ import annotations

from uas_sim import qos


def info(seq: int) -> dict:
    return {"publication_sequence_number": seq, "reception_sequence_number": seq}


def test_states_profile_is_periodic_with_the_deep_queue():
    p, s = qos.periodic(), qos.states()
    assert s.depth == qos.STATE_DEPTH > p.depth
    assert (s.reliability, s.durability, s.deadline, s.liveliness, s.liveliness_lease_duration) == (
        p.reliability, p.durability, p.deadline, p.liveliness, p.liveliness_lease_duration)   # still compatible


def test_sample_loss_counts_sequence_gaps_and_starts_again_with_a_new_publisher():
    loss = qos.SampleLoss()
    gaps = [loss.observe(info(n)) for n in (7, 8, 9, 12, 13, 20)]   # joined late at 7: 1..6 are not losses
    assert gaps == [0, 0, 0, 2, 0, 6] and loss.lost == 8 and loss.received == 6
    assert loss.observe(info(1)) == 0 and loss.observe(info(3)) == 1   # a restarted publisher counts from 1
    assert loss.observe(info(qos.SEQUENCE_UNSUPPORTED)) == 0 and loss.observe({}) == 0   # rmw without numbers
    assert loss.lost == 9
