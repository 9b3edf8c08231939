"""Specifications over a reachable tube: halfspace constraints ``a·x <= b`` that must hold over a time window.

Examples (ARCH-COMP NLN): "always y < 2.75" is ``Requirement(Halfspace([0, 1], 2.75))``; "x3 > 0.9 for t >= 1" is
``Requirement(Halfspace(-e3, -0.9), t_from=1)``; "x3(5) ∈ [0.98, 1.02]" is two requirements with
``t_from=t_to=5``.

The verdict is proven either way or ``unknown``:

* **verified** — every set of the tube that covers a time of the window lies inside the halfspace
  (support function ``h(a) <= b``); margin ``b - max h(a)`` > 0 is the proven slack;
* **violated** — some time-interval set lying wholly within the window lies wholly *outside* (``-h(-a) > b``):
  every trajectory violates there (reachable sets are non-empty); margin < 0 is the proven violation depth;
* **unknown** — neither (the tube is too coarse, or it does not cover the window); margin is ``b - max h(a)``.

Strict and non-strict inequalities are treated alike: the verdict "verified" uses ``h(a) < b`` strictly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from uas_reach.tube import ReachTube
from uas_reach.zonotope import Zonotope

Verdict = Literal["verified", "violated", "unknown"]


@dataclass(frozen=True)
class Halfspace:
    """``{x : a·x <= b}``."""

    a: tuple[float, ...]
    b: float

    def __init__(self, a, b: float) -> None:
        a_t = tuple(float(v) for v in np.asarray(a, dtype=float).reshape(-1))
        if not all(math.isfinite(v) for v in a_t) or not any(a_t) or not math.isfinite(b):
            raise ValueError("halfspace: a must be finite and non-zero, b finite")
        object.__setattr__(self, "a", a_t)
        object.__setattr__(self, "b", float(b))

    @classmethod
    def upper(cls, n: int, i: int, bound: float) -> Halfspace:
        """``x_i <= bound``."""
        a = np.zeros(n)
        a[i] = 1.0
        return cls(a, bound)

    @classmethod
    def lower(cls, n: int, i: int, bound: float) -> Halfspace:
        """``x_i >= bound``."""
        a = np.zeros(n)
        a[i] = -1.0
        return cls(a, -bound)


@dataclass(frozen=True)
class Requirement:
    """``constraint`` must hold for every ``t`` in ``[t_from, t_to]`` (default: the whole tube)."""

    constraint: Halfspace
    t_from: float = -math.inf
    t_to: float = math.inf
    name: str = ""

    def __post_init__(self) -> None:
        if not self.t_from <= self.t_to:
            raise ValueError(f"requirement.t_from: must be <= t_to, got [{self.t_from}, {self.t_to}]")


@dataclass(frozen=True)
class Result:
    requirement: Requirement
    verdict: Verdict
    margin: float  # b - max over the window of the support; > 0 verified slack, < 0 worst excess
    worst_time: float  # start of the time interval where the margin is smallest


def _sets_in_window(tube: ReachTube, t_from: float, t_to: float) -> list[tuple[Zonotope, float, bool]]:
    """(set, start time, lies wholly within the window) for every set covering a time of ``[t_from, t_to]``.

    Time-interval sets that overlap the window in more than a point are used; where the window only touches an
    interval's end (e.g. a single time ``t_from == t_to``), the time-point set at that end is used if present.
    """
    out = []
    lo, hi = tube.times[:, 0], tube.times[:, 1]
    for k in range(len(tube)):
        overlap = min(hi[k], t_to) - max(lo[k], t_from)
        if overlap > 0 or (t_from == t_to and lo[k] < t_from < hi[k]):
            out.append((tube.sets[k], float(lo[k]), bool(t_from <= lo[k] and hi[k] <= t_to)))
        elif tube.points is not None and t_from <= hi[k] <= t_to:
            out.append((tube.points[k], float(hi[k]), True))
    return out


def check(tube: ReachTube, requirement: Requirement, t_end: float | None = None) -> Result:
    """Verdict of one requirement over ``tube``; an unbounded window ends at ``t_end`` (the horizon the property is
    about; default ``tube.t_end``): a partial tube that stops earlier cannot verify it."""
    a = np.array(requirement.constraint.a)
    b = requirement.constraint.b
    if a.size != tube.dim:
        raise ValueError(f"requirement: constraint of dimension {a.size} for a tube of dimension {tube.dim}")
    w_lo = max(requirement.t_from, tube.t_start)
    w_hi = min(requirement.t_to, tube.t_end if t_end is None else t_end)
    starts = math.isinf(requirement.t_from) or requirement.t_from >= tube.t_start - 1e-12
    covered = starts and tube.t_end >= w_hi - 1e-9 * max(1.0, abs(w_hi))
    items = _sets_in_window(tube, w_lo, w_hi)
    if not items:
        return Result(requirement, "unknown", -math.inf, math.nan)
    margins = np.array([b - float(z.support(a)) for z, _, _ in items])
    worst = int(np.argmin(margins))
    margin, worst_t = float(margins[worst]), items[worst][1]
    for z, t, inside in items:
        if inside and -float(z.support(-a)) > b:
            return Result(requirement, "violated", b + float(z.support(-a)), t)
    if margin > 0 and covered:
        return Result(requirement, "verified", margin, worst_t)
    return Result(requirement, "unknown", margin, worst_t)


class Monitor:
    """Progress callback for :func:`uas_reach.reach_nonlinear.reach_nonlinear` that checks requirements on every
    piece's sets as they are computed (tighter than the tube's union enclosure when the set is split).

    ``result(t_end)`` gives the verdicts; a run that stopped early (``ReachError``) is ``unknown`` beyond its time.
    """

    def __init__(self, requirements: list[Requirement], t0: float = 0.0) -> None:
        self.requirements = list(requirements)
        self.t0 = t0
        self.t_reached = t0
        self._worst = [(math.inf, math.nan)] * len(self.requirements)
        self._violated: list[Result | None] = [None] * len(self.requirements)
        self._seen = [False] * len(self.requirements)

    def __call__(self, progress) -> None:
        t_lo, t_hi = progress.time - progress.time_step, progress.time
        self.t_reached = t_hi
        for i, req in enumerate(self.requirements):
            a, b = np.array(req.constraint.a), req.constraint.b
            items = []
            overlap = min(t_hi, req.t_to) - max(t_lo, req.t_from)
            if overlap > 0 or (req.t_from == req.t_to and t_lo < req.t_from < t_hi):
                inside = req.t_from <= t_lo and t_hi <= req.t_to
                items += [(z, inside) for z in progress.interval_sets]
            elif req.t_from <= t_hi <= req.t_to:
                items += [(z, True) for z in progress.point_sets]
            if not items:
                continue
            self._seen[i] = True
            for z, inside in items:
                m = b - float(z.support(a))
                if m < self._worst[i][0]:
                    self._worst[i] = (m, t_lo)
                if inside and -float(z.support(-a)) > b and len(items) == 1 and self._violated[i] is None:
                    self._violated[i] = Result(req, "violated", b + float(z.support(-a)), t_lo)

    def result(self, t_end: float) -> tuple[Verdict, list[Result]]:
        """Verdicts for the property over ``[t0, t_end]``; each piece's set is checked on its own.

        "violated" needs one piece (the only one at that time) wholly outside: with several pieces a piece
        outside does not prove that a reachable state is there (pieces over-approximate, they may be empty).
        """
        results = []
        for i, req in enumerate(self.requirements):
            w_hi = min(req.t_to, t_end)
            covered = self.t_reached >= w_hi - 1e-9 * max(1.0, abs(w_hi))
            margin, worst_t = self._worst[i]
            if self._violated[i] is not None:
                results.append(self._violated[i])
            elif self._seen[i] and covered and margin > 0:
                results.append(Result(req, "verified", margin, worst_t))
            else:
                results.append(Result(req, "unknown", margin if self._seen[i] else -math.inf, worst_t))
        return _overall(results), results


def check_all(
    tube: ReachTube, requirements: list[Requirement], t_end: float | None = None
) -> tuple[Verdict, list[Result]]:
    """All requirements: verified if every one is, violated if one is, else unknown."""
    results = [check(tube, r, t_end) for r in requirements]
    return _overall(results), results


def _overall(results: list[Result]) -> Verdict:
    verdicts = {r.verdict for r in results}
    return "violated" if "violated" in verdicts else "verified" if verdicts == {"verified"} else "unknown"
