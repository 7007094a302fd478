"""Seeded weather: reproducible, on the slot grid, with the configured statistics."""

from __future__ import annotations

import numpy as np
import pytest

from tasched_ros.core.errors import InputError
from tasched_ros.core.inputs.settings import load_section
from tasched_ros.core.model import Horizon
from tasched_ros.core.world.weather import (
    DomeEvent,
    WeatherConfig,
    dome_events,
    forecast_open,
    simulate_weather,
)

DAY = Horizon(start=1_700_000_000.0)
LONG = Horizon(start=1_700_000_000.0, duration_s=200 * 86400.0)


def test_same_seed_same_trace_and_sites_are_independent():
    a = simulate_weather(["lasilla", "lick"], DAY, seed=4)
    b = simulate_weather(["lasilla", "lick"], DAY, seed=4)
    c = simulate_weather(["lasilla", "lick"], DAY, seed=5)
    d = simulate_weather(["lick", "palomar"], DAY, seed=4)
    for name in ("cloud_fraction", "seeing_arcsec", "wind_speed_m_s", "humidity_percent",
                 "dome_open"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
        assert getattr(a, name).shape == (2, DAY.n_slots)
    assert not np.array_equal(a.cloud_fraction, c.cloud_fraction)
    assert np.array_equal(a.cloud_fraction[1], d.cloud_fraction[0])


def test_values_in_range_and_dome_follows_the_limits():
    cfg = WeatherConfig()
    t = simulate_weather(["s1", "s2", "s3"], LONG, cfg, seed=1)
    assert t.cloud_fraction.min() >= 0 and t.cloud_fraction.max() <= 1
    assert t.seeing_arcsec.min() > 0 and t.wind_speed_m_s.min() >= 0
    assert 0 <= t.humidity_percent.min() and t.humidity_percent.max() <= 100
    closed = ((t.cloud_fraction >= cfg.cloud_close) | (t.wind_speed_m_s >= cfg.wind_close_m_s)
              | (t.humidity_percent >= cfg.humidity_close))
    assert np.array_equal(t.dome_open, ~closed)
    assert 0.2 < (~t.dome_open).mean() < 0.5  # the default climate closes the dome sometimes


def test_long_run_statistics_match_the_config():
    cfg = WeatherConfig(seeing_median_arcsec=0.8)
    t = simulate_weather(["a", "b"], LONG, cfg, seed=2, seeing_median={"b": 1.4})
    cloudy = cfg.clear_mean_s ** -1 / (cfg.clear_mean_s ** -1 + cfg.cloudy_mean_s ** -1)
    expected_cloud = cloudy * cfg.cloudy_cloud + (1 - cloudy) * cfg.clear_cloud
    assert t.cloud_fraction.mean() == pytest.approx(expected_cloud, abs=0.04)
    assert np.median(t.seeing_arcsec, axis=1) == pytest.approx([0.8, 1.4], rel=0.05)
    ln = np.log(t.seeing_arcsec[0])
    assert ln.std() == pytest.approx(cfg.seeing_sigma_ln, rel=0.1)
    lag1 = np.corrcoef(ln[:-1], ln[1:])[0, 1]
    assert lag1 == pytest.approx(np.exp(-LONG.slot_s / cfg.seeing_tau_s), abs=0.02)
    assert t.wind_speed_m_s.mean() == pytest.approx(cfg.wind_mean_m_s, rel=0.1)


def test_dome_events_are_the_trace_changes_slot_by_slot():
    """Checked against a plain walk over the slots (the nodes start with the dome open)."""
    trace = simulate_weather(["lasilla", "lick"], DAY, WeatherConfig(clear_mean_s=3600.0,
                                                                    cloudy_mean_s=1800.0), seed=3)
    expected = []
    for i, site in enumerate(trace.site_names):
        was_open = True
        for k, is_open in enumerate(trace.dome_open[i].tolist()):
            if is_open != was_open:
                expected.append(DomeEvent(DAY.start + k * DAY.slot_s, site, not is_open))
            was_open = is_open
    events = dome_events(trace)
    assert len(events) > 2
    assert events == sorted(expected, key=lambda e: (e.at, e.site))
    closing, opening = (next(e for e in events if e.closes is c) for c in (True, False))
    assert closing.taken_in([]) and not closing.taken_in(["t1"])
    opening = DomeEvent(opening.at, opening.site, False, frozenset({"t1", "t2"}))
    assert opening.taken_in(["t1", "t2"]) and not opening.taken_in(["t1"])
    assert not opening.taken_in([])


def test_forecast_is_the_trace_without_error_and_close_to_it_with_some():
    t = simulate_weather(["a", "b"], LONG, seed=3)
    assert np.array_equal(forecast_open(t), t.dome_open)
    noisy = forecast_open(t, WeatherConfig(forecast_cloud_sigma=0.15), seed=1)
    agree = (noisy == t.dome_open).mean()
    assert 0.8 < agree < 1.0
    assert np.array_equal(noisy, forecast_open(t, WeatherConfig(forecast_cloud_sigma=0.15), 1))


def test_bad_config_and_seeing_are_refused():
    with pytest.raises(InputError, match="cloud_close"):
        load_section(WeatherConfig, {"cloud_close": 1.5}, "sim.yaml")
    with pytest.raises(InputError, match="seeing_median: a"):
        simulate_weather(["a"], DAY, seeing_median={"a": -1.0})
