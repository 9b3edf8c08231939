"""Wind and state-estimate noise: seeded, reproducible, and each with a declared bound the reach layer can read.

Why bounded: uas_reach encloses the effect of disturbances in its tubes (seed, "Formal Safety Verification": the input
set U "also captures the noise and disturbances"), which needs a hard bound, not a variance. So every stochastic
model here is clipped to its `.bound`, and the tests check that no sample ever leaves it.

Wind (`Wind`, config `WindConfig`) is expressed as the acceleration it imparts [m/s^2, ENU] — the seed's model has no
aerodynamic drag term, so force/mass is the natural input (`quadrotor.dynamics(..., wind_accel)`):
    w(t) = steady + g(t),   g_{k+1} = clip(a g_k + sigma sqrt(1 - a^2) n_k, -gust_bound, +gust_bound)
a first-order Gauss-Markov gust per axis (a = exp(-dt / tau), n_k ~ N(0, I)), stationary std sigma before clipping.
    Wind.bound  (3,)  per-axis max |w_i| = |steady_i| + gust_bound        [m/s^2]

State noise (`StateNoise`, config `NoiseConfig`): x_est = x + clip(sigma * n, -k sigma, k sigma), white per sample,
sigma per group (position, velocity, attitude, body rate), k = clip_sigmas.
    StateNoise.bound (12,) per-component max |x_est_i - x_i| = k sigma_i   [m, m/s, rad, rad/s]

`Disturbances.from_config(cfg, seed)` builds both from one seed with independent child generators
(numpy SeedSequence spawning), so enabling noise does not change the wind sequence and vice versa.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from uas_sim.quadrotor import STATE_SIZE


def _nonneg(section: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise ValueError(f"{section}.{key}: must be a finite number >= 0, got {value!r}")
    return float(value)


def _check_keys(section: str, data: Any, cls: type) -> None:
    if not isinstance(data, dict):
        raise ValueError(f"{section}: must be a mapping, got {type(data).__name__}")
    names = list(cls.__dataclass_fields__)
    for key in sorted(set(data) - set(names)):
        raise ValueError(f"{section}.{key}: unknown key (known: {', '.join(names)})")


@dataclass(frozen=True)
class WindConfig:
    """steady (3,) [m/s^2 ENU]; gust_sigma [m/s^2]; gust_time_constant tau [s]; gust_bound [m/s^2] (clip per axis)."""

    steady: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_sigma: float = 0.0
    gust_time_constant: float = 2.0
    gust_bound: float = 0.0

    def __post_init__(self) -> None:
        try:
            steady = tuple(float(c) for c in self.steady)
        except (TypeError, ValueError):
            raise ValueError(f"wind.steady: must be 3 numbers, got {self.steady!r}") from None
        if len(steady) != 3 or not all(math.isfinite(c) for c in steady):
            raise ValueError(f"wind.steady: must be 3 finite numbers, got {self.steady!r}")
        object.__setattr__(self, "steady", steady)
        object.__setattr__(self, "gust_sigma", _nonneg("wind", "gust_sigma", self.gust_sigma))
        object.__setattr__(self, "gust_bound", _nonneg("wind", "gust_bound", self.gust_bound))
        tau = _nonneg("wind", "gust_time_constant", self.gust_time_constant)
        if tau <= 0:
            raise ValueError(f"wind.gust_time_constant: must be > 0, got {self.gust_time_constant!r}")
        object.__setattr__(self, "gust_time_constant", tau)
        if self.gust_sigma > 0 and self.gust_bound == 0:
            raise ValueError("wind.gust_bound: must be > 0 when gust_sigma > 0 (the reach layer needs a bound)")


@dataclass(frozen=True)
class NoiseConfig:
    """Std of the state-estimate error per group: pos [m], vel [m/s], att [rad], rate [rad/s]; clip at clip_sigmas."""

    pos_sigma: float = 0.0
    vel_sigma: float = 0.0
    att_sigma: float = 0.0
    rate_sigma: float = 0.0
    clip_sigmas: float = 3.0

    def __post_init__(self) -> None:
        for key in ("pos_sigma", "vel_sigma", "att_sigma", "rate_sigma", "clip_sigmas"):
            object.__setattr__(self, key, _nonneg("noise", key, getattr(self, key)))
        if self.clip_sigmas <= 0:
            raise ValueError(f"noise.clip_sigmas: must be > 0, got {self.clip_sigmas}")

    @property
    def sigma(self) -> np.ndarray:
        """Per-component std (12,) in state order."""
        return np.repeat([self.pos_sigma, self.vel_sigma, self.att_sigma, self.rate_sigma], 3)


class Wind:
    """Steady wind plus a clipped first-order Gauss-Markov gust (module docstring); one vehicle, stateful."""

    def __init__(self, config: WindConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self._steady = np.array(config.steady)
        self._gust = np.zeros(3)

    @property
    def bound(self) -> np.ndarray:
        """Per-axis max |wind acceleration| (3,) [m/s^2]."""
        return np.abs(self._steady) + self.config.gust_bound

    def sample(self, dt: float) -> np.ndarray:
        """Advance the gust by dt [s] and return the wind acceleration (3,) [m/s^2] to hold over the next step."""
        c = self.config
        if c.gust_sigma > 0.0:
            a = math.exp(-dt / c.gust_time_constant)
            self._gust = a * self._gust + c.gust_sigma * math.sqrt(1.0 - a * a) * self._rng.standard_normal(3)
            np.clip(self._gust, -c.gust_bound, c.gust_bound, out=self._gust)
        return self._steady + self._gust


class StateNoise:
    """Bounded (clipped Gaussian) white noise on the 12-state estimate."""

    def __init__(self, config: NoiseConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self._sigma = config.sigma
        self._bound = config.clip_sigmas * self._sigma

    @property
    def bound(self) -> np.ndarray:
        """Per-component max |estimate - truth| (12,) [m, m/s, rad, rad/s]."""
        return self._bound.copy()

    def apply(self, x: np.ndarray) -> np.ndarray:
        """x (12,) -> a noisy estimate (12,)."""
        n = np.clip(self._sigma * self._rng.standard_normal(STATE_SIZE), -self._bound, self._bound)
        return np.asarray(x, dtype=float) + n


@dataclass
class Disturbances:
    """What a simulated vehicle is subject to; None = absent."""

    wind: Wind | None = None
    noise: StateNoise | None = None

    @classmethod
    def from_config(cls, cfg: dict | None, seed: int | None) -> Disturbances:
        """cfg = {"wind": {...WindConfig}, "noise": {...NoiseConfig}} (either optional); seed for reproducibility."""
        cfg = {} if cfg is None else cfg
        _check_keys("disturbances", cfg, cls)
        wind_rng, noise_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
        wind = noise = None
        if cfg.get("wind") is not None:
            _check_keys("wind", cfg["wind"], WindConfig)
            wind = Wind(WindConfig(**cfg["wind"]), wind_rng)
        if cfg.get("noise") is not None:
            _check_keys("noise", cfg["noise"], NoiseConfig)
            noise = StateNoise(NoiseConfig(**cfg["noise"]), noise_rng)
        return cls(wind=wind, noise=noise)

    @property
    def wind_bound(self) -> np.ndarray:
        """(3,) [m/s^2]; zeros without wind."""
        return np.zeros(3) if self.wind is None else self.wind.bound

    @property
    def noise_bound(self) -> np.ndarray:
        """(12,); zeros without noise."""
        return np.zeros(STATE_SIZE) if self.noise is None else self.noise.bound
