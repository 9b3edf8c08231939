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
    covered = tube.t_end >= w_hi - 1e-9 * max(1.0, abs(w_hi)) and requirement.t_from >= tube.t_start - 1e-12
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


def check_all(
    tube: ReachTube, requirements: list[Requirement], t_end: float | None = None
) -> tuple[Verdict, list[Result]]:
    """All requirements: verified if every one is, violated if one is, else unknown."""
    results = [check(tube, r, t_end) for r in requirements]
    verdicts = {r.verdict for r in results}
    overall: Verdict = "violated" if "violated" in verdicts else "verified" if verdicts == {"verified"} else "unknown"
    return overall, results
