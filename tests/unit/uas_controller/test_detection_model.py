"""The detection DTMCs (Storm) against closed forms: radar confirmation is binomial, ADS-B without outages is
geometric, and outages only make a late track likelier."""

import dataclasses
import math

import pytest

from uas_controller import detection_model as dm
from uas_controller import model_check as mc
from uas_sim.traffic.adsb_model import AdsbConfig
from uas_sim.traffic.radar_model import RadarConfig


@pytest.fixture(scope="module")
def storm():
    return mc.stormpy()


@pytest.mark.parametrize(("pd", "hits", "deadline"), [(0.9, 2, 19.4), (0.9, 2, 8.0), (0.7, 3, 30.0)])
def test_radar_late_track_is_fewer_than_confirm_hits_plots_in_the_looks(storm, pd, hits, deadline):
    cfg = RadarConfig(pd=pd)
    text, looks = dm.radar_dtmc(cfg, hits, deadline)
    assert looks == math.floor(deadline / cfg.scan_period)
    exact = sum(math.comb(looks, k) * pd**k * (1 - pd) ** (looks - k) for k in range(hits))
    assert dm.late_probability(text, looks) == pytest.approx(exact, abs=1e-12)


def test_adsb_without_outages_is_late_only_if_every_squitter_is_lost(storm):
    cfg = dataclasses.replace(AdsbConfig(), outage_rate=0.0, drop_probability=0.5)
    text, n = dm.adsb_dtmc(cfg, 3.0)
    assert n == 6 and dm.late_probability(text, n) == pytest.approx(0.5**6, abs=1e-12)


def test_adsb_outages_make_a_late_track_likelier(storm):
    cfg = AdsbConfig()
    with_outages = dm.late_probability(*dm.adsb_dtmc(cfg, 5.0))
    without = dm.late_probability(*dm.adsb_dtmc(dataclasses.replace(cfg, outage_rate=0.0), 5.0))
    # late with outages needs one to start before the first decoded squitter: Σ_k drop^k × rate × interval
    assert without < with_outages < without + cfg.outage_rate * cfg.interval / (1 - cfg.drop_probability)
