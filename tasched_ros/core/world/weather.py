"""Seeded stochastic site weather, for simulations (telescope faults: :mod:`.faults`).

Cloud cover switches between a clear and a cloudy regime (a two-state Markov chain, drawn as
geometric run lengths) with AR(1) fluctuations on top; seeing is lognormal around the site
median with AR(1) correlation; wind and humidity are AR(1) around their means. Correlation
times are in seconds, so a trace means the same thing on any slot grid. Each site draws from its
own stream (seed, crc32 of its name): adding a site does not change the others' weather.
"""

from __future__ import annotations

import zlib
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..inputs.settings import Section, setting
from ..model import Horizon


@dataclass(frozen=True)
class WeatherConfig(Section):
    clear_mean_s: float = setting(6 * 3600.0, "mean duration of a clear spell", lo=60.0)
    cloudy_mean_s: float = setting(2 * 3600.0, "mean duration of a cloudy spell", lo=60.0)
    clear_cloud: float = setting(0.1, "mean cloud fraction in the clear regime", lo=0.0, hi=1.0)
    cloudy_cloud: float = setting(0.85, "mean cloud fraction in the cloudy regime", lo=0.0, hi=1.0)
    cloud_sigma: float = setting(0.1, "std of cloud fluctuations around the regime mean", lo=0.0)
    cloud_tau_s: float = setting(1800.0, "correlation time of cloud fluctuations", lo=1.0)
    cloud_close: float = setting(0.7, "dome closes at or above this cloud fraction",
                                 lo=0.0, hi=1.0)
    seeing_median_arcsec: float = setting(1.0, "median seeing (FWHM) at every site", lo=0.1)
    seeing_sigma_ln: float = setting(0.25, "std of ln(seeing)", lo=0.0)
    seeing_tau_s: float = setting(3600.0, "correlation time of seeing", lo=1.0)
    wind_mean_m_s: float = setting(5.0, "mean wind speed", lo=0.0)
    wind_sigma_m_s: float = setting(3.0, "std of wind speed", lo=0.0)
    wind_tau_s: float = setting(3 * 3600.0, "correlation time of wind", lo=1.0)
    wind_close_m_s: float = setting(15.0, "dome closes at or above this wind speed", lo=0.0)
    humidity_mean: float = setting(45.0, "mean relative humidity in the clear regime, percent",
                                   lo=0.0, hi=100.0)
    humidity_cloudy_add: float = setting(30.0, "humidity added at full cloud cover, percent",
                                         lo=0.0, hi=100.0)
    humidity_sigma: float = setting(10.0, "std of humidity, percent", lo=0.0)
    humidity_tau_s: float = setting(6 * 3600.0, "correlation time of humidity", lo=1.0)
    humidity_close: float = setting(90.0, "dome closes at or above this humidity, percent",
                                    lo=0.0, hi=100.0)
    forecast_cloud_sigma: float = setting(0.0, "std of the forecast's cloud error (0: perfect)",
                                          lo=0.0)


@dataclass(eq=False)
class WeatherTrace:
    """Simulated conditions, arrays [site, slot] on ``horizon``'s grid."""

    site_names: tuple[str, ...]
    horizon: Horizon
    cloud_fraction: np.ndarray
    seeing_arcsec: np.ndarray
    wind_speed_m_s: np.ndarray
    humidity_percent: np.ndarray
    dome_open: np.ndarray


def simulate_weather(site_names: Sequence[str], horizon: Horizon,
                     config: WeatherConfig = WeatherConfig(), seed: int = 0, *,
                     seeing_median: Mapping[str, float] | None = None) -> WeatherTrace:
    """Weather of every site over the horizon; the same seed gives the same trace.

    ``seeing_median`` overrides ``config.seeing_median_arcsec`` per site.
    """
    names = tuple(site_names)
    n = horizon.n_slots
    dt = horizon.slot_s
    regime = np.empty((len(names), n), dtype=bool)
    noise = np.empty((len(names), 4, n))
    for i, name in enumerate(names):
        rng = stream_rng(seed, name, 0)
        regime[i] = _regimes(rng, n, dt / config.clear_mean_s, dt / config.cloudy_mean_s)
        noise[i] = rng.standard_normal((4, n))
    cloud_level = np.where(regime, config.cloudy_cloud, config.clear_cloud)
    cloud = np.clip(cloud_level + config.cloud_sigma * _ar1(noise[:, 0], dt / config.cloud_tau_s),
                    0.0, 1.0)
    medians = np.array([(seeing_median or {}).get(s, config.seeing_median_arcsec) for s in names])
    if np.any(~np.isfinite(medians) | (medians <= 0)):
        bad = names[int(np.flatnonzero(~np.isfinite(medians) | (medians <= 0))[0])]
        raise InputError("seeing median must be > 0", source=f"seeing_median: {bad}",
                         value=(seeing_median or {}).get(bad))
    seeing = medians[:, None] * np.exp(config.seeing_sigma_ln
                                       * _ar1(noise[:, 1], dt / config.seeing_tau_s))
    wind = np.maximum(config.wind_mean_m_s
                      + config.wind_sigma_m_s * _ar1(noise[:, 2], dt / config.wind_tau_s), 0.0)
    humidity = np.clip(config.humidity_mean + config.humidity_cloudy_add * cloud
                       + config.humidity_sigma * _ar1(noise[:, 3], dt / config.humidity_tau_s),
                       0.0, 100.0)
    return WeatherTrace(names, horizon, cloud, seeing, wind, humidity,
                        _open(config, cloud, wind, humidity))


@dataclass(frozen=True)
class DomeEvent:
    """A site's dome closing (``closes``) or opening at ``at``, a slot boundary of its trace.

    ``telescopes``: those a SiteReport must list once the dome is open (the site's telescopes
    not out by a modelled fault then); a closing is taken in once it lists none.
    """

    at: float
    site: str
    closes: bool
    telescopes: frozenset[str] = frozenset()

    @property
    def label(self) -> str:
        return f"{self.site} dome {'closing' if self.closes else 'opening'}"

    def taken_in(self, telescopes_available: Collection[str]) -> bool:
        """Whether a SiteReport listing ``telescopes_available`` shows the site reacted."""
        if self.closes:
            return not telescopes_available
        return self.telescopes <= set(telescopes_available)


def dome_events(trace: WeatherTrace) -> list[DomeEvent]:
    """Every dome change of ``trace``, in time order (``telescopes`` left to the caller).

    A dome shut at the horizon start counts as a closing there (the nodes start open).
    """
    horizon = trace.horizon
    closed = ~trace.dome_open
    before = np.zeros_like(closed)
    before[:, 1:] = closed[:, :-1]
    site, slot = np.nonzero(closed != before)
    events = [DomeEvent(horizon.start + int(k) * horizon.slot_s, trace.site_names[int(i)],
                        bool(closed[i, k])) for i, k in zip(site, slot, strict=True)]
    return sorted(events, key=lambda e: (e.at, e.site))


def forecast_open(trace: WeatherTrace, config: WeatherConfig = WeatherConfig(),
                  seed: int = 0) -> np.ndarray:
    """bool[site, slot]: whether a forecast would call the dome open.

    The forecast sees the true wind and humidity, and the true cloud fraction plus an AR(1)
    error of std ``forecast_cloud_sigma`` (zero: the forecast is the trace).
    """
    if config.forecast_cloud_sigma == 0.0:
        return trace.dome_open.copy()
    n = trace.horizon.n_slots
    noise = np.stack([stream_rng(seed, s, 1).standard_normal(n) for s in trace.site_names])
    error = config.forecast_cloud_sigma * _ar1(noise, trace.horizon.slot_s / config.cloud_tau_s)
    cloud = np.clip(trace.cloud_fraction + error, 0.0, 1.0)
    return _open(config, cloud, trace.wind_speed_m_s, trace.humidity_percent)


def stream_rng(seed: int, name: str, stream: int) -> np.random.Generator:
    """The random stream ``stream`` of one site or telescope: independent of every other name."""
    return np.random.default_rng([seed, zlib.crc32(name.encode()), stream])


def _regimes(rng: np.random.Generator, n: int, p_leave_clear: float,
             p_leave_cloudy: float) -> np.ndarray:
    """Cloudy flags of a two-state Markov chain, from alternating geometric run lengths."""
    p_leave_clear, p_leave_cloudy = min(p_leave_clear, 1.0), min(p_leave_cloudy, 1.0)
    cloudy_first = rng.random() < p_leave_clear / (p_leave_clear + p_leave_cloudy)
    pair = [p_leave_cloudy, p_leave_clear]
    p = np.array(pair if cloudy_first else pair[::-1])
    runs = rng.geometric(np.resize(p, n))
    spell = np.searchsorted(np.cumsum(runs), np.arange(n), side="right")
    return (spell % 2 == 0) == cloudy_first


def _ar1(white: np.ndarray, dt_over_tau: float) -> np.ndarray:
    """Unit-variance stationary AR(1) along the last axis, lag-1 correlation exp(-dt/tau)."""
    a = float(np.exp(-dt_over_tau))
    drive = white * np.sqrt(1.0 - a * a)
    drive[..., 0] = white[..., 0]
    # a recurrence, so one step at a time (a few hundred slots, all sites at once); this is
    # scipy.signal.lfilter's arithmetic without importing scipy.signal (0.7 s) in every node
    out = drive
    for k in range(1, out.shape[-1]):
        out[..., k] += a * out[..., k - 1]
    return out


def _open(config: WeatherConfig, cloud: np.ndarray, wind: np.ndarray,
          humidity: np.ndarray) -> np.ndarray:
    return ((cloud < config.cloud_close) & (wind < config.wind_close_m_s)
            & (humidity < config.humidity_close))
