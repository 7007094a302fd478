"""Observation quality against the published LSST numbers and the models' known behaviour."""

import numpy as np
import pytest

from tasched_ros.core.errors import InputError
from tasched_ros.core.inputs.settings import load_section
from tasched_ros.core.sky import photometry as q

# Ivezic et al. (2019) Table 2, m5 of a 30 s visit, dark sky, zenith, fiducial seeing.
TABLE2_M5 = {"u": 23.78, "g": 24.81, "r": 24.35, "i": 23.92, "z": 23.34, "y": 22.45}


def dark(alt=90.0, seeing=0.7, **kw):
    return q.assess(np.asarray(alt, float), -30.0, 90.0, 0.0, seeing, **kw)


def test_dark_zenith_z_visit_matches_table2():
    a = dark(filter="z", exposure_s=30.0)
    assert abs(float(a.m5) - TABLE2_M5["z"]) < 0.05
    assert abs(float(a.sky_mag_arcsec2) - 19.60) < 0.01
    assert bool(a.ok)


def test_every_filter_matches_table2():
    names = np.array(list(TABLE2_M5))
    m5 = q.dark_zenith_m5(names, 30.0)
    np.testing.assert_allclose(m5, [TABLE2_M5[n] for n in names], atol=0.02)


def test_airmass_kasten_young():
    alt = np.array([30.0, 45.0, 60.0, 90.0])
    secz = 1.0 / np.sin(np.radians(alt))
    np.testing.assert_allclose(q.airmass(alt), secz, rtol=5e-3)
    horizon = q.airmass(np.array([0.0, -1.0]))
    assert 35.0 < horizon[0] < 40.0  # KY89 at the horizon: ~38, where sec z diverges
    assert np.isnan(horizon[1])


def test_seeing_grows_as_airmass_to_the_0_6():
    s = q.seeing_at_airmass(np.array([1.0, 1.0]), np.array([1.0, 2.0]), "r")
    assert s[1] / s[0] == pytest.approx(2.0**0.6)
    assert s[0] == pytest.approx(0.83 / 0.7)  # theta_eff(r) scaled from the 0.7" fiducial


def test_moon_brightens_the_sky_as_ks91_says():
    alt, sep = 60.0, np.array([20.0, 60.0, 120.0])
    full = q.sky_brightness(alt, 40.0, sep, 1.0, "r")
    half = q.sky_brightness(alt, 40.0, sep, 0.5, "r")
    down = q.sky_brightness(alt, -5.0, sep, 1.0, "r")
    darkest = q.sky_brightness(alt, 40.0, sep, 0.0, "r")
    assert np.all(full < half) and np.all(half < darkest)  # brighter = smaller mag
    assert np.all(np.diff(full) > 0)  # farther from the moon is darker
    np.testing.assert_allclose(down, q.sky_brightness(alt, -5.0, sep, 0.0, "r"))
    # Full moon 45 deg away brightens the V-like r sky by 2-4 mag (KS91 fig. 2 regime).
    assert 2.0 < float(darkest[1] - full[1]) < 4.5
    # The moon hurts blue filters more than red ones.
    gain = {f: float(q.sky_brightness(alt, 40.0, 60.0, 0.0, f)
                     - q.sky_brightness(alt, 40.0, 60.0, 1.0, f)) for f in "uz"}
    assert gain["u"] > gain["z"]


def test_dark_sky_brightens_with_airmass():
    sky = q.sky_brightness(np.array([90.0, 45.0, 20.0]), -10.0, 90.0, 0.0, "i")
    assert sky[0] == pytest.approx(20.48)
    assert np.all(np.diff(sky) < 0)


def test_exposure_and_clouds_move_m5():
    base = dark(exposure_s=30.0)
    longer = dark(exposure_s=120.0)
    assert float(longer.m5 - base.m5) == pytest.approx(1.25 * np.log10(4.0))
    cloudy = q.assess(90.0, -30.0, 90.0, 0.0, 0.7, cloud_fraction=np.array([0.5, 1.0]))
    assert cloudy.m5[0] == pytest.approx(float(base.m5) + 2.5 * np.log10(0.5))
    assert cloudy.m5[1] == -np.inf and cloudy.ok.tolist() == [True, False]


def test_thresholds_decide_quality_ok():
    cfg = q.QualityConfig(max_seeing_arcsec=1.5, max_m5_loss_mag=0.8)
    a = q.assess(np.array([80.0, 80.0, 80.0, 45.0]), np.array([-10.0, -10.0, 60.0, -10.0]),
                 np.array([90.0, 90.0, 15.0, 90.0]), np.array([0.0, 0.0, 1.0, 0.0]),
                 np.array([0.8, 1.6, 0.8, 0.8]), config=cfg)
    loss = q.dark_zenith_m5("z", 30.0) - a.m5
    assert a.ok.tolist() == [True, False, False, True]
    assert a.seeing_arcsec[1] > 1.5 and loss[2] > 0.8 and loss[3] < 0.8
    floor = q.assess(80.0, -10.0, 90.0, 0.0, 0.8, config=q.QualityConfig(min_m5_mag=24.0))
    assert not bool(floor.ok)


def test_typical_z_visits_land_in_the_papers_range():
    rng = np.random.default_rng(3)
    n = 2000
    a = q.assess(rng.uniform(30.0, 90.0, n), rng.uniform(-60.0, 60.0, n),
                 rng.uniform(10.0, 180.0, n), rng.uniform(0.0, 1.0, n),
                 rng.lognormal(np.log(1.0), 0.2, n))
    assert 22.6 <= float(np.median(a.m5)) <= 23.8


def test_bad_filter_and_config_are_named():
    with pytest.raises(InputError, match="unknown filter 'V'") as err:
        q.assess(60.0, -10.0, 90.0, 0.0, 1.0, filter=np.array(["z", "V"]))
    assert err.value.source == "filter"
    with pytest.raises(InputError, match="filter"):
        load_section(q.QualityConfig, {"filter": "V"}, "quality.yaml")


def test_the_planners_tabulated_cut_is_assess_s_verdict_away_from_the_cut():
    """QualityCut.passes (tables) against assess on random geometry: the same verdict except
    within 1e-3 mag of the cut, never more generous there, and never a pass below the floor.
    Three filters' extinctions and seeings, moon up, any separation (clipped at 10 deg)."""
    rng = np.random.default_rng(11)
    n = 200_000
    for config, seeing in ((q.QualityConfig(), 1.0), (q.QualityConfig(filter="u"), 0.8),
                           (q.QualityConfig(filter="r", max_m5_loss_mag=0.6), 0.6)):
        cut = q.QualityCut(config, seeing)
        alt = rng.uniform(cut.floor_deg - 5.0, 90.0, n)  # below the floor too
        moon_alt = rng.uniform(0.01, 90.0, n)
        sep = rng.uniform(0.0, 180.0, n)
        illum = rng.uniform(0.0, 1.0, n)
        truth = q.assess(alt, moon_alt, sep, illum, seeing, config=config)
        fast = cut.passes(np.sin(np.radians(alt)), np.cos(np.radians(sep)),
                          cut.moon_light(moon_alt, illum))
        near = np.abs(truth.m5 - cut.threshold_m5) < 1e-3
        assert (fast == truth.ok)[~near].all(), config
        assert not (fast & ~truth.ok).any(), config
        assert 1000 < truth.ok.sum() < n - 1000  # both verdicts are exercised
    down = cut.moon_light(np.array([-0.01, -45.0]), np.array([1.0, 1.0]))
    assert down.tolist() == [0.0, 0.0]  # a set moon adds no light: only the floor decides
