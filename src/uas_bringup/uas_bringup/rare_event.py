"""Cross-entropy importance sampling for rare events over a mixed scenario space (core: numpy/scipy only).

Why: at 0 NMAC in 200 random runs the full system's per-encounter NMAC probability is below 1.5 % (95 %), and
plain Monte Carlo needs ~3,000 event-free runs per factor of ten below that. The cross-entropy method (Rubinstein
& Kroese, "The Cross-Entropy Method", 2004; the adaptive multilevel form of de Boer et al., "A Tutorial on the
Cross-Entropy Method", Ann. Oper. Res. 134, 2005) moves the sampling distribution toward the scenarios that come
closest to the event, level by level, and the importance weights p/q keep the probability estimate unbiased.

Space: a categorical variable k (K choices, e.g. the aircraft kind) and a vector u ∈ [0, 1]^D; the *nominal*
distribution p is π₀ on k and uniform u (a scenario builder turns u into values by inverse CDFs, so uniform u is
the campaign's own distribution). The *proposal* q_θ: probabilities π on k, independent Beta(α_d, β_d) on u_d.

Event: a score s(x) ≥ 0 (for NMAC: the closest approach in units of the NMAC cylinder), the event is s < 1.

Iteration t (n samples from q_t): level γ_t = max(1, ρ-quantile of s); elites = samples with s ≤ γ_t; weights
w = p/q_t on the elites; π ← weighted frequencies, (α_d, β_d) ← the Beta with the elites' weighted mean and
variance of u_d (moment matching: the Beta MLE has no closed form; any update rule keeps the estimator unbiased,
because the weights use the density actually sampled from); then smoothed with the previous θ (`smoothing`) and
kept away from the support's edges (`floor`, `max_concentration`) so that weights stay bounded.

Estimate: the samples of all stages are pooled with the *deterministic-mixture* (balance heuristic) weights
w_i = p(x_i) / Σ_t (n_t / N) q_t(x_i) (Owen & Zhou, "Safe and effective importance sampling", JASA 95, 2000):
unbiased for the stratified mixture the stages drew from, and, unlike each sample's own p/q_t, never large where
any stage's proposal was broad. P̂ = mean(1{s_i < 1} w_i) over all N samples, with the normal-approximation
interval P̂ ± z σ̂/√N. With few events this interval is approximate (said wherever it is quoted); the number of
events and the effective sample size of the weights are reported beside it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from uas_bringup.campaign_stats import CONFIDENCE


@dataclass(frozen=True)
class CEConfig:
    """Cross-entropy settings. Defaults from the CE tutorial's rare-event examples (ρ = 0.1, smoothing 0.7),
    elites at least `min_elites` so the moment update is defined."""

    samples_per_stage: int = 20
    stages: int = 3                  # adaptation stages before the last (estimation) stage
    final_samples: int = 20
    rho: float = 0.2                 # elite fraction (0.1 in the tutorial; 0.2 with 20 samples per stage: 4 elites)
    min_elites: int = 3
    smoothing: float = 0.7           # θ ← smoothing · θ_new + (1 − smoothing) · θ_old
    floor: float = 0.02              # smallest probability of a category (keeps every kind reachable)
    max_concentration: float = 60.0  # α + β at most this: a Beta no narrower than σ ≈ 0.06 at its centre
    level: float = 1.0               # the event: score < level

    def __post_init__(self) -> None:
        for name in ("samples_per_stage", "final_samples", "min_elites"):
            if getattr(self, name) < 1:
                raise ValueError(f"ce.{name}: must be >= 1, got {getattr(self, name)}")
        if self.stages < 0:
            raise ValueError(f"ce.stages: must be >= 0, got {self.stages}")
        if not 0.0 < self.rho < 1.0 or not 0.0 < self.smoothing <= 1.0 or not 0.0 <= self.floor < 0.5:
            raise ValueError("ce.rho in (0, 1), ce.smoothing in (0, 1], ce.floor in [0, 0.5)")
        if not self.max_concentration > 2.0:
            raise ValueError(f"ce.max_concentration: must be > 2, got {self.max_concentration}")


@dataclass
class Proposal:
    """q_θ: category probabilities `pi` (K,) and Beta parameters `alpha`, `beta` (D,) of u."""

    pi: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray

    @classmethod
    def nominal(cls, pi0: Sequence[float], dims: int) -> Proposal:
        pi = np.asarray(pi0, float)
        if pi.ndim != 1 or pi.size < 1 or np.any(pi < 0) or pi.sum() <= 0:
            raise ValueError(f"proposal: category weights must be >= 0 and not all 0, got {pi0}")
        return cls(pi / pi.sum(), np.ones(dims), np.ones(dims))

    def sample(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
        k = rng.choice(self.pi.size, size=n, p=self.pi)
        u = rng.beta(self.alpha, self.beta, size=(n, self.alpha.size))
        return k, np.clip(u, 1e-12, 1.0 - 1e-12)

    def log_density(self, k: np.ndarray, u: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore"):
            return np.log(self.pi[k]) + stats.beta.logpdf(u, self.alpha, self.beta).sum(axis=1)

    def as_dict(self) -> dict:
        return {"pi": self.pi.tolist(), "alpha": self.alpha.tolist(), "beta": self.beta.tolist()}


@dataclass
class Sample:
    """One evaluated scenario: its category, u, score, the stage it was drawn in and its importance weight;
    `info`: what the evaluator returned besides the score (e.g. the scenario, the run's figures)."""

    k: int
    u: np.ndarray
    score: float
    stage: int
    weight: float
    info: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Estimate:
    """P̂ with its approximate two-sided interval, events, samples and the effective sample size of the weights."""

    estimate: float
    low: float
    high: float
    events: int
    samples: int
    effective_samples: float
    confidence: float

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def mixture_weights(samples: Sequence[Sample], proposals: Sequence[Proposal], nominal: Proposal) -> None:
    """Replace every sample's weight by the deterministic-mixture weight p / Σ_t (n_t / N) q_t (module docstring);
    `samples[i].stage` indexes `proposals`."""
    if not samples:
        return
    k = np.array([s.k for s in samples])
    u = np.array([s.u for s in samples])
    counts = np.bincount([s.stage for s in samples], minlength=len(proposals)) / len(samples)
    logq = np.array([q.log_density(k, u) for q in proposals])            # (stages, N)
    logmix = np.log(np.maximum(counts, 1e-300))[:, None] + logq
    top = logmix.max(axis=0)
    mix = top + np.log(np.exp(logmix - top).sum(axis=0))
    for s, lw in zip(samples, nominal.log_density(k, u) - mix, strict=True):
        s.weight = float(np.exp(lw))


def importance_estimate(samples: Sequence[Sample], level: float = 1.0, confidence: float = CONFIDENCE
                        ) -> Estimate:
    """P̂ = mean(1{s < level} · w) over all samples, normal-approximation interval (clipped at 0)."""
    if not samples:
        raise ValueError("importance_estimate: no samples")
    y = np.array([s.weight if s.score < level else 0.0 for s in samples])
    w = np.array([s.weight for s in samples])
    n = y.size
    mean = float(y.mean())
    se = float(y.std(ddof=1) / math.sqrt(n)) if n > 1 else math.inf
    z = float(stats.norm.ppf(0.5 + confidence / 2))
    ess = float(w.sum() ** 2 / (w ** 2).sum()) if (w ** 2).sum() > 0 else 0.0
    return Estimate(mean, max(0.0, mean - z * se), mean + z * se, int(np.count_nonzero(y > 0) if y.size else 0),
                    n, ess, confidence)


def _beta_from_moments(mean: np.ndarray, var: np.ndarray, max_concentration: float) -> tuple[np.ndarray, np.ndarray]:
    """The Beta with this mean and variance, its concentration α + β clipped to [2, max_concentration]."""
    mean = np.clip(mean, 0.02, 0.98)
    limit = mean * (1.0 - mean)
    conc = np.clip(limit / np.maximum(var, 1e-9) - 1.0, 2.0, max_concentration)
    return mean * conc, (1.0 - mean) * conc


def ce_update(q: Proposal, elites: Sequence[Sample], cfg: CEConfig) -> Proposal:
    """One cross-entropy step from the elites (weights p/q as sampled), smoothed with q."""
    k = np.array([s.k for s in elites])
    u = np.array([s.u for s in elites])
    w = np.array([s.weight for s in elites], float)
    w = w / w.sum() if w.sum() > 0 else np.full(w.size, 1.0 / w.size)
    pi = np.bincount(k, weights=w, minlength=q.pi.size)
    pi = np.maximum(pi, cfg.floor)
    pi /= pi.sum()
    mean = w @ u
    var = w @ (u - mean) ** 2
    alpha, beta = _beta_from_moments(mean, var, cfg.max_concentration)
    a = cfg.smoothing
    pi = a * pi + (1 - a) * q.pi
    return Proposal(pi / pi.sum(), a * alpha + (1 - a) * q.alpha, a * beta + (1 - a) * q.beta)


Evaluator = Callable[[int, np.ndarray], tuple[float, dict]]


def cross_entropy_search(evaluate: Evaluator, pi0: Sequence[float], dims: int, cfg: CEConfig,
                         rng: np.random.Generator, on_sample: Callable[[Sample], None] | None = None
                         ) -> tuple[list[Sample], list[Proposal]]:
    """Run the adaptation stages and the final stage; returns every sample (weights: the deterministic mixture's,
    set at the end; during the search `on_sample` sees each sample's own p/q) and the proposal of each stage."""
    nominal = Proposal.nominal(pi0, dims)
    q, samples, proposals = nominal, [], []
    for stage in range(cfg.stages + 1):
        proposals.append(q)
        n = cfg.final_samples if stage == cfg.stages else cfg.samples_per_stage
        ks, us = q.sample(rng, n)
        logw = nominal.log_density(ks, us) - q.log_density(ks, us)
        drawn = []
        for k, u, lw in zip(ks, us, logw, strict=True):
            score, info = evaluate(int(k), u)
            s = Sample(int(k), u, float(score), stage, float(np.exp(lw)), info)
            drawn.append(s)
            samples.append(s)
            if on_sample is not None:
                on_sample(s)
        if stage == cfg.stages:
            break
        # samples outside the space (score inf, no run) carry no information on where the event is: never elites
        ranked = sorted((s for s in drawn if math.isfinite(s.score)), key=lambda s: s.score)
        if not ranked:
            continue   # nothing in the space this stage: keep q
        gamma = max(cfg.level, float(np.quantile([s.score for s in ranked], cfg.rho)))
        elites = [s for s in ranked if s.score <= gamma]
        q = ce_update(q, elites if len(elites) >= cfg.min_elites else ranked[:cfg.min_elites], cfg)
    mixture_weights(samples, proposals, nominal)
    return samples, proposals


def uniform_search(evaluate: Evaluator, pi0: Sequence[float], dims: int, n: int, rng: np.random.Generator,
                   on_sample: Callable[[Sample], None] | None = None) -> list[Sample]:
    """Plain Monte Carlo from the nominal distribution (weights 1): the baseline the search is compared with."""
    nominal = Proposal.nominal(pi0, dims)
    ks, us = nominal.sample(rng, n)
    out = []
    for k, u in zip(ks, us, strict=True):
        score, info = evaluate(int(k), u)
        s = Sample(int(k), u, float(score), 0, 1.0, info)
        out.append(s)
        if on_sample is not None:
            on_sample(s)
    return out
