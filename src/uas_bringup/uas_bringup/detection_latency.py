"""Time to first track and first alert per agent–aircraft encounter, on the simulated truth (core: numpy only).

Why: the detection DTMCs (uas_controller/detection_model.py, docs/model-checking.md) give the probability that an
aircraft inside an agent's look-ahead has no confirmed track by a deadline; this module measures the same thing in
the batch simulation so that the two can be compared.

* **Association** (`TrackAssociation`): every traffic picture's tracks are tied to the scripted aircraft they
  describe: by ICAO address when the track has one, else (radar-only) to the nearest airborne truth aircraft
  within `ASSOCIATION_GATE`. An aircraft is *tracked* at a picture when one of its tracks is in it.
* **Look-ahead entry**: the first sample at which the aircraft, airborne, is inside the agent's look-ahead: the
  agents' own predicted-conflict probe (uas_controller.conflict.conflict_entry, the shipped `modes.conflict_*`)
  applied to the *truth* (positions and finite-difference velocities of agent and aircraft) finds a conflict.
  An aircraft that appears (lifts off, enters the scenario) already in conflict enters at its first sample.
* **First track**: the first picture at or after the entry that holds a track of it (an aircraft tracked before
  its entry — an approach seen far out, an ADS-B departure on the ground — has latency 0).
* **First alert**: the first control step at or after the entry at which the agent is in EMERGENCY_AVOID with the
  aircraft in its picture. The attribution is to "an escape that knows of this aircraft", not to a rule naming
  it: in EMERGENCY_AVOID the escape search weighs every aircraft the probe flags (docs/controller.md), and which
  one caused the entry is not recorded by the Agent.

An encounter is *censored* when the run ends before the deadline and the aircraft was not tracked by then.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uas_controller.conflict import conflict_entry
from uas_controller.modes import Mode

# [m] a radar-only track is tied to the nearest airborne aircraft within this distance: radar errors at the
# campaign's ranges (≤ 3 km: 30 m range σ, 0.25° azimuth ≈ 13 m, 3.5 σ bounds) are below 150 m; 300 m leaves room
# for a coasted track and is still below the closest two randomized aircraft come to each other in practice.
ASSOCIATION_GATE = 300.0


@dataclass(frozen=True)
class Probe:
    """The look-ahead: a cylinder (radius, half-height) [m] around the agent, probed `lookahead` s ahead."""

    lookahead: float
    horizontal: float
    vertical: float


class TrackAssociation:
    """Which scripted aircraft each picture's tracks describe. `observe(t, tracks, truth)` with truth = per
    aircraft index its (icao, airborne truth position or None); returns the set of tracked aircraft indices."""

    def __init__(self, gate: float = ASSOCIATION_GATE) -> None:
        if not gate > 0:
            raise ValueError(f"association gate: must be > 0, got {gate!r}")
        self.gate = gate

    def observe(self, tracks: Sequence, truth: dict[int, tuple[int | None, np.ndarray | None]]) -> set[int]:
        by_icao = {icao: c for c, (icao, _) in truth.items() if icao is not None}
        flying = [(c, p) for c, (_, p) in truth.items() if p is not None]
        out = set()
        for tr in tracks:
            if tr.icao is not None and tr.icao in by_icao:
                out.add(by_icao[tr.icao])
            elif flying:
                d = [float(np.linalg.norm(np.asarray(tr.pos, float) - p)) for _, p in flying]
                k = int(np.argmin(d))
                if d[k] < self.gate:
                    out.add(flying[k][0])
        return out


def _velocity(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Finite-difference velocity of a sampled path: backward, forward at a path's first sample (NaN where the
    path is absent)."""
    nan = np.full((1, p.shape[1]), np.nan)
    if t.size < 2:
        return np.zeros_like(p)
    d = np.diff(p, axis=0) / np.diff(t)[:, None]
    back, fwd = np.vstack([nan, d]), np.vstack([d, nan])
    return np.where(np.isfinite(back), back, fwd)


def lookahead_entry(t: np.ndarray, agent: np.ndarray, aircraft: np.ndarray, valid: np.ndarray, probe: Probe
                    ) -> int | None:
    """Index of the first sample where `aircraft` is inside `agent`'s look-ahead (both valid), or None."""
    va, vc = _velocity(t, agent), _velocity(t, aircraft)
    ok = valid & np.isfinite(aircraft[:, 0]) & np.isfinite(vc[:, 0])
    if not ok.any():
        return None
    # the probe looks at the relative geometry only: every sample is one row against an agent at rest at 0
    e = conflict_entry(np.zeros(3), np.zeros(3), (aircraft - agent)[ok], (vc - va)[ok], probe.horizontal,
                       probe.vertical, probe.lookahead)
    hit = np.isfinite(e)
    return int(np.flatnonzero(ok)[int(np.argmax(hit))]) if hit.any() else None


def encounters(t: np.ndarray, agent_pos: dict[int, np.ndarray], agent_mode: dict[int, Sequence[Mode]],
               agent_airborne: dict[int, np.ndarray], aircraft_pos: dict[int, np.ndarray],
               tracked: dict[int, np.ndarray], cooperative: dict[int, bool], probe: Probe) -> list[dict]:
    """Every agent–aircraft pair whose aircraft entered the agent's look-ahead: its entry time, the aircraft's
    first airborne sample, first track and first alert at or after the entry (None: never in the run), JSON-ready.
    `tracked[c]` (n,) bool: the aircraft was in the picture the agents held at each sample."""
    out = []
    for a in sorted(agent_pos):
        emergency = np.array([m is Mode.EMERGENCY_AVOID for m in agent_mode[a]], bool)
        for c in sorted(aircraft_pos):
            pc = aircraft_pos[c]
            k = lookahead_entry(t, agent_pos[a], pc, agent_airborne[a], probe)
            if k is None:
                continue
            seen = np.isfinite(pc[:, 0])
            tr = np.asarray(tracked[c], bool)
            first_track = k + int(np.argmax(tr[k:])) if tr[k:].any() else None
            alerted = tr[k:] & emergency[k:]
            first_alert = k + int(np.argmax(alerted)) if alerted.any() else None
            out.append({"agent": a, "aircraft": c, "cooperative": bool(cooperative[c]),
                        "appeared_s": float(t[int(np.argmax(seen))]), "entry_s": float(t[k]),
                        "first_track_s": None if first_track is None else float(t[first_track]),
                        "first_alert_s": None if first_alert is None else float(t[first_alert]),
                        "end_s": float(t[-1])})
    return out


def latency(e: dict, key: str) -> float | None:
    """Seconds from an encounter's look-ahead entry to its first track / alert (`key` "first_track_s" or
    "first_alert_s"), None when it never came."""
    return None if e[key] is None else e[key] - e["entry_s"]


def is_late(e: dict, key: str, deadline: float) -> bool | None:
    """True: no track / alert within `deadline` s of the entry; None: censored (the run ended before the deadline
    without one), so the encounter says nothing either way."""
    lat = latency(e, key)
    if lat is not None:
        return lat > deadline
    return None if e["end_s"] - e["entry_s"] < deadline else True
