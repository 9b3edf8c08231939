"""Time to first track / first alert per look-ahead encounter (detection_latency.py): known geometry and known
track pictures give known entry times and latencies; late, in time and censored are told apart; tracks are tied
to their aircraft by ICAO, else by the nearest airborne truth within the gate."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from uas_bringup import detection_latency as dl
from uas_bringup.campaign import _detection, detection_deadlines
from uas_controller.modes import Mode

PROBE = dl.Probe(lookahead=40.0, horizontal=250.0, vertical=50.0)
T = np.arange(1, 901) * 0.1   # 90 s at the control rate


def head_on(appear: float) -> np.ndarray:
    """An aircraft at 30 m flying 50 m/s east along y = 0 toward an agent hovering at the origin, 3997.5 m out at
    t = 0 (NaN before `appear`): it enters the 250 m cylinder at t = (3997.5 − 250) / 50 = 74.95 s, so the
    look-ahead (40 s) at the 10 Hz sample t = 35 s."""
    p = np.c_[-3997.5 + 50.0 * T, np.zeros(T.size), np.full(T.size, 30.0)]
    p[np.less(T, appear)] = np.nan
    return p


HOVER = np.tile([0.0, 0.0, 30.0], (T.size, 1))


def run(aircraft: np.ndarray, tracked: np.ndarray, modes: list[Mode] | None = None) -> list[dict]:
    return dl.encounters(T, {0: HOVER}, {0: modes or [Mode.PATROL] * T.size}, {0: np.ones(T.size, bool)},
                         {0: aircraft}, {0: tracked}, {0: False}, PROBE)


def test_entry_is_where_the_probe_first_sees_the_conflict():
    assert T[dl.lookahead_entry(T, HOVER, head_on(0.0), np.ones(T.size, bool), PROBE)] == pytest.approx(35.0)
    # an aircraft that appears already inside the look-ahead enters at its first sample
    assert T[dl.lookahead_entry(T, HOVER, head_on(50.0), np.ones(T.size, bool), PROBE)] == pytest.approx(50.0)
    # 100 m above the agent: never inside the 50 m half-height
    high = head_on(0.0) + np.array([0.0, 0.0, 100.0])
    assert dl.lookahead_entry(T, HOVER, high, np.ones(T.size, bool), PROBE) is None
    # the agent on the ground the whole time (not airborne): no encounter
    assert dl.lookahead_entry(T, HOVER, head_on(0.0), np.zeros(T.size, bool), PROBE) is None


def test_latency_late_and_censored():
    track_deadline, alert_deadline = detection_deadlines()
    assert (track_deadline, alert_deadline) == pytest.approx((19.9, 20.0))
    tracked = T >= 50.0                       # first in the picture 15 s after the entry at 35 s
    modes = [Mode.EMERGENCY_AVOID if t >= 56.0 else Mode.PATROL for t in T]
    (e,) = run(head_on(0.0), tracked, modes)
    assert e["entry_s"] == pytest.approx(35.0) and e["appeared_s"] == pytest.approx(0.1)
    assert dl.latency(e, "first_track_s") == pytest.approx(15.0)
    assert dl.latency(e, "first_alert_s") == pytest.approx(21.0)
    assert dl.is_late(e, "first_track_s", track_deadline) is False
    assert dl.is_late(e, "first_alert_s", alert_deadline) is True
    # an escape before the aircraft is in the picture is not an alert on it
    (e,) = run(head_on(0.0), tracked, [Mode.EMERGENCY_AVOID] * T.size)
    assert dl.latency(e, "first_alert_s") == pytest.approx(15.0)
    # tracked long before the entry: latency 0
    (e,) = run(head_on(0.0), np.ones(T.size, bool))
    assert dl.latency(e, "first_track_s") == pytest.approx(0.0)
    # never tracked, 55 s left in the run: late; appearing at 80 s, never tracked: censored (10 s left)
    (e,) = run(head_on(0.0), np.zeros(T.size, bool))
    assert e["first_track_s"] is None and dl.is_late(e, "first_track_s", track_deadline) is True
    (e,) = run(head_on(80.0) - [1500.0, 0.0, 0.0], np.zeros(T.size, bool))
    assert e["entry_s"] == pytest.approx(80.0) and dl.is_late(e, "first_track_s", track_deadline) is None


def test_tracks_are_tied_to_their_aircraft():
    assoc = dl.TrackAssociation(gate=300.0)
    truth = {0: (0xABC, np.array([0.0, 0.0, 100.0])), 1: (None, np.array([2000.0, 0.0, 50.0])),
             2: (None, None)}   # 2 is on the ground
    adsb = SimpleNamespace(icao=0xABC, pos=[5000.0, 0.0, 0.0])      # by ICAO, wherever it says it is
    radar = SimpleNamespace(icao=None, pos=[2100.0, 80.0, 60.0])    # nearest airborne within 300 m
    stray = SimpleNamespace(icao=None, pos=[9000.0, 0.0, 60.0])     # nothing within the gate
    assert assoc.observe([adsb], truth) == {0}
    assert assoc.observe([radar, stray], truth) == {1}
    assert assoc.observe([], truth) == set()
    with pytest.raises(ValueError, match="gate"):
        dl.TrackAssociation(gate=0.0)


def test_campaign_summary_counts_late_tracks_per_source():
    def enc(coop: bool, track: float | None, alert: float | None = None) -> dict:
        return {"agent": 0, "aircraft": 0, "cooperative": coop, "appeared_s": 10.0, "entry_s": 10.0,
                "first_track_s": track, "first_alert_s": alert, "end_s": 90.0}

    rows = [{"index": 0, "lookahead_encounters": [enc(True, 10.5, 12.0), enc(False, 40.0)]},
            {"index": 1, "lookahead_encounters": [enc(False, 14.0, 15.0), enc(False, None)]}]
    d = _detection(rows)["detection"]
    assert d["adsb"]["encounters"] == 1 and d["adsb"]["late_track"]["k"] == 0
    assert d["radar_only"]["encounters"] == 3 and d["radar_only"]["aircraft"] == 2
    assert (d["radar_only"]["late_track"]["k"], d["radar_only"]["late_track"]["n"]) == (2, 3)   # 30 s and never
    assert d["radar_only"]["track_latency_s"]["median"] == pytest.approx(17.0)
    assert (d["radar_only"]["late_alert"]["k"], d["radar_only"]["late_alert"]["n"]) == (2, 3)
    assert _detection([{"index": 0}])["detection"] is None   # rows written before the field existed

