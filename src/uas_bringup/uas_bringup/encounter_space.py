"""The single-encounter scenario space of the rare-event search: (aircraft kind, u ∈ [0, 1]^D) → a scenario.

Why its own space: "probability per encounter" needs one aircraft per run, and importance sampling needs the
nominal density explicitly. The patrol setup (area, obstacles, agents, patrol altitude, corridors) is one of the
campaign's random scenarios, `randomize.random_scenario_data(base_seed, base_index)`, with its traffic removed;
the search varies only the one aircraft, the wind and the sensors' errors.

Nominal distribution = the campaign's: the kind is drawn with `RandomizeConfig.kind_weights`; everything else is
built by randomize's own flight and wind builders (`_flight`, `_wind`), fed a `ScriptedDraws` stream that answers
each of their `uniform` / `choice` / `random` calls with the inverse CDF of the next component of u. Uniform u
therefore gives exactly the campaign's distribution of a flight, and a proposal that moves u moves the flight's
category, course, appearance lead, helicopter route, timing and geometry. Components of u:

  0, 1   encounter point in the bounding box of the area's interior (the campaign draws it inside that interior:
         a point outside it is *not in the space* — `build` returns None, the sample counts as no event)
  2      encounter height: patrol altitude + `encounter_height`, at least `min_encounter_height`
  3      encounter time in `encounter_window`
  4..8   the flight builder's draws in its order (course; category / cooperative; lead / helicopter distance;
         helicopter route: distance beyond, turn)
  9..12  the wind builder's draws (steady magnitude, direction, gust bound, gust time constant)
  13..15 sensor errors (not varied by the campaign; ranges around the shipped values, an assumption): radar
         detection probability pd 0.8–0.95 (shipped 0.9), radar elevation σ 0.25–1.0° (0.5°), ADS-B message drop
         probability 0.1–0.4 (0.2)

A flight whose ground roll comes within `ground_clearance` of the area is not in the space either (the campaign
re-draws it). The probability per encounter is then P(event and in the space) / P(in the space); the second is a
geometry-only Monte Carlo (`in_space_fraction`, no simulation).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np
import yaml
from shapely.geometry import Point, Polygon

from uas_bringup import randomize as rz
from uas_bringup.scenario import Scenario, parse_scenario

KINDS = rz.AIRCRAFT_KINDS
DIMS = 16
FLIGHT_SLOTS = range(4, 9)
WIND_SLOTS = range(9, 13)
# (low, high) of the sensor-error components 13..15: around the shipped radar_model / adsb_model defaults
RADAR_PD = (0.8, 0.95)
RADAR_SIGMA_ELEVATION_DEG = (0.25, 1.0)
ADSB_DROP = (0.1, 0.4)
ICAO = 0xA5E001   # the one aircraft's address (any valid one: identity does not change the physics)


class ScriptedDraws:
    """A stand-in for numpy's Generator in randomize's builders: every call consumes the next value of `u` and
    returns its inverse CDF (uniform: lo + u (hi − lo); choice: the category whose cumulative weight passes u;
    random: u). Raises when the builder asks for more draws than were given."""

    def __init__(self, u: np.ndarray) -> None:
        self._u = [float(x) for x in u]
        self.used = 0

    def _next(self) -> float:
        if self.used >= len(self._u):
            raise IndexError(f"ScriptedDraws: the builder asked for more than {len(self._u)} draws")
        self.used += 1
        return self._u[self.used - 1]

    def random(self) -> float:
        return self._next()

    def uniform(self, lo: float = 0.0, hi: float = 1.0) -> float:
        return lo + self._next() * (hi - lo)

    def choice(self, options, p=None):
        weights = np.full(len(options), 1.0 / len(options)) if p is None else np.asarray(p, float) / np.sum(p)
        k = int(np.searchsorted(np.cumsum(weights), self._next(), side="right"))
        return options[min(k, len(options) - 1)]


def _scale(u: float, lo_hi: tuple[float, float]) -> float:
    return lo_hi[0] + float(u) * (lo_hi[1] - lo_hi[0])


@dataclass
class EncounterSpace:
    """The patrol setup of (base_seed, base_index) and the builder of its one-encounter scenarios."""

    base_seed: int = 1
    base_index: int = 0
    config: rz.RandomizeConfig = field(default_factory=rz.RandomizeConfig)

    def __post_init__(self) -> None:
        self.base = rz.random_scenario_data(self.base_seed, self.base_index, self.config)
        self.area = Polygon(self.base["area"]["polygon"])
        self.inner = self.area.buffer(-0.1 * math.sqrt(self.area.area))
        self.patrol_altitude = float(self.base["area"]["patrol_altitude"])

    @property
    def kind_weights(self) -> tuple[float, ...]:
        return self.config.kind_weights

    def build(self, kind: int, u: np.ndarray) -> dict | None:
        """The scenario mapping of (kind, u), or None when (kind, u) is not in the space (module docstring)."""
        cfg, u = self.config, np.asarray(u, float)
        if u.shape != (DIMS,) or np.any((u < 0) | (u > 1)):
            raise ValueError(f"encounter space: u must be {DIMS} values in [0, 1], got {u!r}")
        x0, y0, x1, y1 = self.inner.bounds
        target = np.array([x0 + u[0] * (x1 - x0), y0 + u[1] * (y1 - y0)])
        if not self.inner.contains(Point(*target)):
            return None
        height = max(cfg.min_encounter_height, self.patrol_altitude + _scale(u[2], cfg.encounter_height))
        t_enc = _scale(u[3], cfg.encounter_window)
        spec, runway = rz._flight(ScriptedDraws(u[FLIGHT_SLOTS.start:FLIGHT_SLOTS.stop]), cfg, KINDS[kind], 0,
                                  target, height, t_enc, ICAO)
        if not rz._ground_clear(spec, runway, self.area, cfg.ground_clearance):
            return None
        wind = rz._wind(ScriptedDraws(u[WIND_SLOTS.start:WIND_SLOTS.stop]), cfg)
        data = copy.deepcopy(self.base)
        data["name"] = f"encounter-{self.base_seed}-{self.base_index}-{KINDS[kind]}"
        data["description"] = (f"rare-event search, patrol setup of campaign seed {self.base_seed} run "
                               f"{self.base_index}: one {KINDS[kind]} ({spec['category']}), "
                               f"u = {[round(float(x), 6) for x in u]}")
        data["traffic"] = {"runways": [runway] if runway is not None else [], "flights": [spec]}
        data["nodes"] = {**data["nodes"], "agent": {**data["nodes"]["agent"], "wind_yaml": yaml.safe_dump(wind)},
                         "traffic": {"radar_yaml": yaml.safe_dump(
                                         {"pd": round(_scale(u[13], RADAR_PD), 4),
                                          "sigma_elevation_deg": round(_scale(u[14], RADAR_SIGMA_ELEVATION_DEG),
                                                                       4)}),
                                     "adsb_yaml": yaml.safe_dump({"drop_probability":
                                                                  round(_scale(u[15], ADSB_DROP), 4)})}}
        return data

    def scenario(self, kind: int, u: np.ndarray) -> Scenario | None:
        data = self.build(kind, u)
        return None if data is None else parse_scenario(data, source=f"encounter:{kind}")

    def in_space_fraction(self, n: int, rng: np.random.Generator) -> tuple[float, int]:
        """P(in the space) under the nominal distribution, from n geometry-only draws: (fraction, n)."""
        w = np.asarray(self.kind_weights, float) / sum(self.kind_weights)
        ks = rng.choice(len(KINDS), size=n, p=w)
        us = rng.random((n, DIMS))
        return float(np.mean([self.build(int(k), u) is not None for k, u in zip(ks, us, strict=True)])), n
