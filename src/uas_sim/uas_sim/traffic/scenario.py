"""Scripted traffic: the aircraft of a scenario (identity + truth trajectory) built from FlightSpecs.

The sensor models (adsb_model.py, radar_model.py) look at these aircraft; the node never sees the truth unless
the `truth` source is chosen (Source.SIM, for tests).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from uas_sim.traffic.flights import FlightSpec, Runway, build_flights
from uas_sim.traffic.track import EmitterCategory
from uas_sim.traffic.trajectory import Trajectory, TruthState


@dataclass(frozen=True)
class Aircraft:
    """One scripted aircraft: identity (icao may be None for non-cooperative), category, truth trajectory."""

    icao: int | None
    callsign: str
    category: EmitterCategory
    cooperative: bool
    trajectory: Trajectory

    def state(self, t: float) -> TruthState | None:
        return self.trajectory.state(t)


def build_aircraft(specs: Sequence[FlightSpec], runways: dict[str, Runway]) -> list[Aircraft]:
    """Build every flight; a cooperative (ADS-B) aircraft must have an ICAO address, and addresses are unique."""
    seen: set[int] = set()
    for i, s in enumerate(specs):
        if s.cooperative and s.icao is None:
            raise ValueError(f"flights[{i}].icao: a cooperative aircraft needs an ICAO address")
        if s.icao is not None and s.icao in seen:
            raise ValueError(f"flights[{i}].icao: duplicate address {s.icao:06x}")
        if s.icao is not None:
            seen.add(s.icao)
    return [
        Aircraft(s.icao, s.callsign, s.category, s.cooperative, tr)
        for s, tr in zip(specs, build_flights(specs, runways), strict=True)
    ]
