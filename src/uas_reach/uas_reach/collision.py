"""Tube-collision checks between position tubes (seed paper: "checking that the sets are not colliding in any instant").

For a pair of position tubes A, B on the same time grid and a protected volume V (a vertical cylinder of radius ρ and
half-height h centred on the agent), a conflict is possible during interval k iff ``(A_k ⊕ V) ∩ B_k ≠ ∅``. V is
enclosed by a circumscribed prism over a regular 2s-gon (a zonotope with s horizontal generators and one vertical),
so the test can only raise extra alerts, never miss one. Volumes (DESIGN.md, ASTM F3442):

* agent vs piloted aircraft: well clear 610 m / 76 m, NMAC 152 m / 30 m (severity = the smallest volume entered);
* agent vs agent: the project's separation parameter (``CollisionConfig``).

Pipeline: broad phase on whole-tube bounding boxes (sort-and-sweep along x), then per-step box overlap (vectorised),
then the exact zonotope test (:meth:`Zonotope.intersects`, closed form in 3-D) on the remaining steps only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from uas_reach.tube import ReachTube
from uas_reach.zonotope import Zonotope


class Severity(IntEnum):
    """Matches uas_msgs/TubeAlert SEVERITY_*."""

    CLEAR = 0
    SEPARATION = 1
    WELL_CLEAR = 2
    NMAC = 3


class OtherKind(IntEnum):
    """Matches uas_msgs/TubeAlert OTHER_*."""

    AGENT = 0
    AIRCRAFT = 1


@dataclass(frozen=True)
class Cylinder:
    """Protected volume: |Δxy| < radius [m] and |Δz| < half_height [m]."""

    radius: float
    half_height: float

    def __post_init__(self) -> None:
        for name in ("radius", "half_height"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"cylinder.{name}: must be > 0, got {v}")

    def zonotope(self, sides_half: int) -> Zonotope:
        """Circumscribed prism over a regular ``2 sides_half``-gon: generators of length ρ tan(π / 2s)."""
        ang = np.pi * np.arange(sides_half) / sides_half
        rho = self.radius * math.tan(math.pi / (2 * sides_half)) * (1 + 1e-12)
        g = np.zeros((3, sides_half + 1))
        g[0, :-1], g[1, :-1] = rho * np.cos(ang), rho * np.sin(ang)
        g[2, -1] = self.half_height * (1 + 1e-12)
        return Zonotope(np.zeros(3), g)

    @property
    def half_widths(self) -> np.ndarray:
        return np.array([self.radius, self.radius, self.half_height])


WELL_CLEAR = Cylinder(610.0, 76.0)
NMAC = Cylinder(152.0, 30.0)


@dataclass(frozen=True)
class CollisionConfig:
    """agent_separation: agent-agent volume; polygon_half_sides s: prism over a 2s-gon (over-approx 1/cos(π/2s))."""

    agent_separation: Cylinder = Cylinder(5.0, 2.0)
    well_clear: Cylinder = WELL_CLEAR
    nmac: Cylinder = NMAC
    polygon_half_sides: int = 6
    agent_steps: int | None = None  # agent-agent pairs: only the first N sets (None: all); see ReachConfig

    def __post_init__(self) -> None:
        if self.polygon_half_sides < 2:
            raise ValueError(f"collision.polygon_half_sides: must be >= 2, got {self.polygon_half_sides}")


@dataclass(frozen=True)
class Conflict:
    """A possible loss of separation between ``agent_id`` and ``other_id`` (seen from the agent)."""

    agent_id: int
    other_id: int
    other_kind: OtherKind
    severity: Severity
    time_to_intersection: float  # earliest start of an intersecting interval, relative to the tubes' start [s]
    separation_lower_bound: float  # lower bound of the distance between the (uninflated) sets over the horizon [m]
    escape_direction: np.ndarray  # unit vector (3,) ENU: the direction of least overlap, away from the other


_FAN = np.array(
    [[x, y, z] for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if (x, y, z) != (0, 0, 0)], dtype=float
)
_FAN /= np.linalg.norm(_FAN, axis=1, keepdims=True)


def _tube_boxes(tube: ReachTube) -> tuple[np.ndarray, np.ndarray]:
    """Interval hulls (K, 3) of the sets, widened by a relative 1e-12 (covers the rounding of the sums)."""
    c, g = tube.arrays
    r = np.abs(g).sum(axis=2)
    r = r * (1 + 1e-12) + 1e-12 * np.abs(c)
    return c - r, c + r


def sweep_candidates(
    lo_a: np.ndarray, hi_a: np.ndarray, lo_b: np.ndarray, hi_b: np.ndarray, same: bool
) -> list[tuple[int, int]]:
    """Sort-and-sweep along x: index pairs (i, j) whose boxes (N, 3) overlap; ``same``: one set, pairs i < j."""
    if len(lo_a) == 0 or len(lo_b) == 0:
        return []
    order = np.argsort(lo_b[:, 0], kind="stable")
    lo_sorted = lo_b[order, 0]
    out = []
    for i in range(len(lo_a)):
        stop = np.searchsorted(lo_sorted, hi_a[i, 0], side="right")
        js = order[:stop]
        js = js[(hi_b[js] >= lo_a[i]).all(axis=1) & (lo_b[js] <= hi_a[i]).all(axis=1)]
        out += [(i, int(j)) for j in js if not same or j > i]
    return out


def _first_step(
    a: ReachTube, b: ReachTube, volume: Zonotope, half_widths: np.ndarray, n_steps: int, boxes_a, boxes_b
) -> int | None:
    """The first step k < n_steps with ``(A_k ⊕ V) ∩ B_k ≠ ∅`` (None: none): the box pre-filter, then the exact
    zonotope test in time order, stopping at the first hit — the earliest step is all a conflict reports."""
    (alo, ahi), (blo, bhi) = boxes_a, boxes_b
    box_hit = ((alo[:n_steps] - half_widths <= bhi[:n_steps]) & (blo[:n_steps] <= ahi[:n_steps] + half_widths)).all(
        axis=1)
    for k in np.flatnonzero(box_hit):
        if (a.sets[k] + volume).intersects(b.sets[k]):
            return int(k)
    return None


def _gaps(a: ReachTube, b: ReachTube, dirs: np.ndarray, per_step: bool = False) -> np.ndarray:
    """``min_{y in B_k} d.y - max_{x in A_k} d.x``: (K, D) for directions (D, 3), or (K,) for one direction per
    step (``per_step``: dirs (K, 3))."""
    (ca, ga), (cb, gb) = a.arrays, b.arrays
    if not per_step:
        return (cb - ca) @ dirs.T - np.abs(dirs @ gb).sum(axis=2) - np.abs(dirs @ ga).sum(axis=2)
    return (np.einsum("ki,ki->k", cb - ca, dirs) - np.abs(np.einsum("ki,kig->kg", dirs, gb)).sum(axis=1)
            - np.abs(np.einsum("ki,kig->kg", dirs, ga)).sum(axis=1))


def _gaps_and_escape(a: ReachTube, b: ReachTube, first: int) -> tuple[float, np.ndarray]:
    """Lower bound of the distance between the (uninflated) sets over the horizon — the best separating gap per step
    over the fan and the centre direction, at least 0 — and the agent's escape direction at step ``first`` (the
    direction of the best gap, away from the other); vectorised over the steps."""
    d = b.arrays[0] - a.arrays[0]
    norm = np.linalg.norm(d, axis=1)
    centre = d / np.where(norm > 0, norm, 1.0)[:, None]
    gaps = np.concatenate([_gaps(a, b, _FAN), _gaps(a, b, centre, per_step=True)[:, None]], axis=1)
    gaps[norm == 0, -1] = -np.inf   # no centre direction where the centres coincide
    best = int(np.argmax(gaps[first]))
    return float(max(gaps.max(axis=1).min(), 0.0)), -(_FAN[best] if best < len(_FAN) else centre[first])


def _conflict(agent_id: int, other_id: int, kind: OtherKind, sev: Severity, a: ReachTube, b: ReachTube,
              first: int) -> Conflict:
    lb, escape = _gaps_and_escape(a, b, first)
    return Conflict(agent_id, other_id, kind, sev, float(a.times[first, 0] - a.times[0, 0]), lb, escape)


def _check_grid(tubes: list[ReachTube]) -> None:
    for t in tubes[1:]:
        if len(t) != len(tubes[0]) or not np.allclose(t.times, tubes[0].times):
            raise ValueError("collision: all tubes must share one time grid (same start, step and length)")


def check_all(
    agents: Mapping[int, ReachTube], aircraft: Mapping[int, ReachTube], config: CollisionConfig | None = None
) -> list[Conflict]:
    """All agent-agent and agent-aircraft conflicts (one ``Conflict`` per agent and other; both sides for agents).

    Tubes are 3-D position tubes ``(x, y, z)`` [m ENU] on a common time grid.
    """
    cfg = config or CollisionConfig()
    a_ids, c_ids = list(agents), list(aircraft)
    a_tubes, c_tubes = [agents[i] for i in a_ids], [aircraft[i] for i in c_ids]
    _check_grid(a_tubes + c_tubes)
    if not a_tubes:
        return []
    s = cfg.polygon_half_sides
    step_a = [_tube_boxes(t) for t in a_tubes]
    lo_a, hi_a = np.array([b[0].min(axis=0) for b in step_a]), np.array([b[1].max(axis=0) for b in step_a])
    conflicts: list[Conflict] = []

    sep = cfg.agent_separation
    sep_z = sep.zonotope(s)
    k = len(a_tubes[0]) if cfg.agent_steps is None else max(1, min(cfg.agent_steps, len(a_tubes[0])))
    lo_k, hi_k = np.array([b[0][:k].min(axis=0) for b in step_a]), np.array([b[1][:k].max(axis=0) for b in step_a])
    for i, j in sweep_candidates(lo_k - sep.half_widths, hi_k + sep.half_widths, lo_k, hi_k, same=True):
        first = _first_step(a_tubes[i], a_tubes[j], sep_z, sep.half_widths, k, step_a[i], step_a[j])
        if first is not None:
            ai, aj = a_ids[i], a_ids[j]
            conflicts.append(_conflict(ai, aj, OtherKind.AGENT, Severity.SEPARATION, a_tubes[i], a_tubes[j], first))
            conflicts.append(_conflict(aj, ai, OtherKind.AGENT, Severity.SEPARATION, a_tubes[j], a_tubes[i], first))

    if c_tubes:
        step_c = [_tube_boxes(t) for t in c_tubes]
        lo_c, hi_c = np.array([b[0].min(axis=0) for b in step_c]), np.array([b[1].max(axis=0) for b in step_c])
        wc, nm = cfg.well_clear, cfg.nmac
        wc_z, nm_z = wc.zonotope(s), nm.zonotope(s)
        n = len(a_tubes[0])
        for i, j in sweep_candidates(lo_a - wc.half_widths, hi_a + wc.half_widths, lo_c, hi_c, same=False):
            first = _first_step(a_tubes[i], c_tubes[j], wc_z, wc.half_widths, n, step_a[i], step_c[j])
            if first is None:
                continue
            # NMAC ⊂ well clear, so an NMAC step is a well-clear step: no need to list every well-clear step
            nmac = _first_step(a_tubes[i], c_tubes[j], nm_z, nm.half_widths, n, step_a[i], step_c[j])
            sev = Severity.NMAC if nmac is not None else Severity.WELL_CLEAR
            # time: the earliest possible well-clear entry; severity: the worst volume possibly entered
            conflicts.append(_conflict(a_ids[i], c_ids[j], OtherKind.AIRCRAFT, sev, a_tubes[i], c_tubes[j], first))
    return conflicts
