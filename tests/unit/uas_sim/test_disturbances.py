"""disturbances.py: seeded wind gusts and state noise; samples never leave their declared bounds."""

import math

import numpy as np
import pytest

from uas_sim.disturbances import Disturbances

WIND = {"steady": [0.3, -0.2, 0.0], "gust_sigma": 0.5, "gust_time_constant": 0.5, "gust_bound": 1.0}
NOISE = {"pos_sigma": 0.05, "vel_sigma": 0.1, "att_sigma": 0.01, "rate_sigma": 0.02, "clip_sigmas": 2.0}


def wind_series(d, n=4000, dt=0.01):
    return np.array([d.wind.sample(dt) for _ in range(n)])


def test_same_seed_same_sequence_and_streams_are_independent():
    a = wind_series(Disturbances.from_config({"wind": WIND}, seed=1))
    b = wind_series(Disturbances.from_config({"wind": WIND, "noise": NOISE}, seed=1))  # noise on: wind unchanged
    c = wind_series(Disturbances.from_config({"wind": WIND}, seed=2))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    x = np.zeros(12)
    n1 = Disturbances.from_config({"noise": NOISE}, seed=9).noise.apply(x)
    n2 = Disturbances.from_config({"noise": NOISE, "wind": WIND}, seed=9).noise.apply(x)
    np.testing.assert_array_equal(n1, n2)


def test_wind_never_exceeds_its_bound():
    d = Disturbances.from_config({"wind": {**WIND, "gust_sigma": 2.0}}, seed=3)  # sigma > bound: clipping active
    w = wind_series(d, 20000)
    np.testing.assert_allclose(d.wind_bound, np.abs(WIND["steady"]) + WIND["gust_bound"])
    assert np.all(np.abs(w) <= d.wind_bound + 1e-12)
    assert np.any(np.isclose(np.abs(w - WIND["steady"]), WIND["gust_bound"]))  # the bound is reached


def test_gust_is_first_order_gauss_markov():
    """Unclipped (bound 10 sigma): stationary std ~ sigma, autocorrelation at lag tau ~ 1/e."""
    cfg = {"gust_sigma": 0.5, "gust_time_constant": 0.5, "gust_bound": 5.0}
    dt = 0.05
    g = wind_series(Disturbances.from_config({"wind": cfg}, seed=4), 40000, dt)
    assert g.std(axis=0) == pytest.approx([0.5] * 3, rel=0.08)
    lag = round(0.5 / dt)
    rho = [np.corrcoef(g[:-lag, i], g[lag:, i])[0, 1] for i in range(3)]
    assert rho == pytest.approx([math.exp(-1)] * 3, abs=0.05)


def test_steady_wind_only_is_constant():
    d = Disturbances.from_config({"wind": {"steady": [1.0, 0.0, -0.5]}}, seed=0)
    np.testing.assert_array_equal(wind_series(d, 10), np.tile([1.0, 0.0, -0.5], (10, 1)))


def test_state_noise_is_bounded_and_has_the_stated_spread():
    d = Disturbances.from_config({"noise": NOISE}, seed=5)
    x = np.arange(12.0)
    e = np.array([d.noise.apply(x) - x for _ in range(5000)])
    bound = d.noise_bound
    np.testing.assert_allclose(bound, 2.0 * np.repeat([0.05, 0.1, 0.01, 0.02], 3))
    assert np.all(np.abs(e) <= bound + 1e-12)
    # a Gaussian clipped (not truncated) at 2 sigma: var = P(|z|<2) - 4 phi(2) + 4 P(|z|>2) = 0.9205, std 0.959 sigma
    np.testing.assert_allclose(e.std(axis=0) / (bound / 2.0), 0.959, atol=0.05)


def test_absent_disturbances_have_zero_bounds():
    d = Disturbances.from_config(None, seed=0)
    assert d.wind is None and d.noise is None
    np.testing.assert_array_equal(d.wind_bound, np.zeros(3))
    np.testing.assert_array_equal(d.noise_bound, np.zeros(12))


@pytest.mark.parametrize(
    ("cfg", "message"),
    [
        ({"wind": {"gust_sigma": -1.0}}, r"^wind\.gust_sigma: must be"),
        ({"wind": {"gust_sigma": 0.5}}, r"^wind\.gust_bound: must be > 0 when gust_sigma > 0"),
        ({"wind": {"steady": [1.0, 2.0]}}, r"^wind\.steady: must be 3"),
        ({"wind": {"gust_time_constant": 0.0}}, r"^wind\.gust_time_constant: must be > 0"),
        ({"wind": {"gusts": 1.0}}, r"^wind\.gusts: unknown key"),
        ({"noise": {"pos_sigma": math.nan}}, r"^noise\.pos_sigma: must be"),
        ({"noise": {"clip_sigmas": 0.0}}, r"^noise\.clip_sigmas: must be > 0"),
        ({"rain": {}}, r"^disturbances\.rain: unknown key"),
        ({"wind": 3.0}, r"^wind: must be a mapping"),
    ],
)
def test_bad_config_names_the_key(cfg, message):
    with pytest.raises(ValueError, match=message):
        Disturbances.from_config(cfg, seed=0)
