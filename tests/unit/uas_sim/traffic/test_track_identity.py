"""One aircraft, one track id: the shipped scenarios' traffic picture, built with the parameters the launcher gives
the traffic node (uas_bringup.batch_sim.traffic_service) and ticked at its rate in sim time.

The regression this guards: with the airport scenario's 1 s radar, a track refused a plot that came 0.9999 s
after its last one (the helicopter's azimuth moves against the beam) started a second track, and the two then
took the plots in turn: one helicopter, two tracks 2-20 m apart in 2 of 3 pictures.
"""

import dataclasses

import numpy as np
import pytest

from uas_bringup.batch_sim import traffic_service
from uas_bringup.scenario import load_scenario, packaged_scenarios


def _owner(track, states):
    """Index of the aircraft a track follows: its ICAO, or (radar-only) the truth inside its hard bound."""
    if track.icao is not None:
        return next(i for i, (a, _) in enumerate(states) if a.cooperative and a.icao == track.icao)
    inside = [i for i, (a, s) in enumerate(states)
              if s is not None and not a.cooperative and np.all(np.abs(track.pos - s.pos) <= track.pos_bound)]
    assert len(inside) == 1, f"radar-only track {track.track_id} at {track.pos} follows {inside}"
    return inside[0]


def _picture(scenario):
    """(ids per aircraft index, pictures with each aircraft tracked, pictures it was airborne and seen by a sensor)."""
    svc = traffic_service(scenario)
    radar = svc.sources.get("scripted_radar")
    ids: dict[int, set[int]] = {i: set() for i in range(len(svc.aircraft))}
    tracked, visible = np.zeros(len(ids), int), np.zeros(len(ids), int)
    period = 1.0 / svc.config.publish_rate
    for k in range(1, round(scenario.duration / period) + 1):
        t = k * period
        tracks = svc.tick(t)
        states = [(a, a.state(t)) for a in svc.aircraft]
        # a track coasts on for a while after its aircraft landed and left the simulation: parked at its end
        parked = [(a, a.state(min(t, a.trajectory.end))) for a in svc.aircraft]
        owners = [_owner(tr, parked) for tr in tracks]
        assert len(owners) == len(set(owners)), f"t={t}: two tracks on one aircraft: {owners}"
        for tr, i in zip(tracks, owners, strict=True):
            ids[i].add(tr.track_id)
            tracked[i] += 1
        for i, (a, s) in enumerate(states):
            seen = a.cooperative or (radar is not None and radar.in_coverage(s.pos)) if s is not None else False
            visible[i] += bool(seen and not s.on_ground)
    # simulated sensors report inside their bounds: the data-quality checks must never fire on them
    assert not svc.tracker.corrected and not svc.tracker.rejected, (svc.tracker.corrected, svc.tracker.rejected)
    return ids, tracked, visible


@pytest.mark.parametrize("name", sorted(packaged_scenarios()))
def test_every_scripted_aircraft_keeps_one_track_id_for_its_whole_flight(name):
    scenario = load_scenario(name)
    ids, tracked, visible = _picture(scenario)
    assert all(len(v) == 1 for v in ids.values()), ids
    assert len({i for v in ids.values() for i in v}) == len(ids)  # and no id is shared by two aircraft
    # tracked (the same id) through the flight: at least the pictures in which it was airborne and seen, less the
    # first second (two radar plots to confirm) - tracks also coast on through short gaps, hence >=
    period = 1.0 / traffic_service(scenario).config.publish_rate
    assert np.all(tracked >= visible - 2.0 / period), (tracked, visible)


@pytest.mark.parametrize("seed", [2, 3])
def test_the_default_scenarios_helicopter_is_one_track_under_other_seeds(seed):
    scenario = load_scenario("airport")
    scenario = dataclasses.replace(scenario, seed=seed)
    ids, _, _ = _picture(scenario)
    assert all(len(v) == 1 for v in ids.values()), ids


def test_a_revisit_longer_than_half_the_radar_scan_is_refused_at_start():
    from uas_sim.traffic.config import DEFAULT_PARAMETERS, config_from_parameters

    params = {**DEFAULT_PARAMETERS, "radar_yaml": "{scan_period: 1.0}", "tracker_yaml": "{radar_revisit: 1.0}"}
    with pytest.raises(ValueError, match=r"tracker_yaml\.radar_revisit"):
        config_from_parameters(params)
    derived = config_from_parameters({**DEFAULT_PARAMETERS, "radar_yaml": "{scan_period: 1.0}"})
    assert derived.tracker.radar_revisit == 0.5
