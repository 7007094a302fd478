"""Sun and moon over a slot grid, computed once per (site, slot) and shared by all fields.

Sun and moon come from astropy's builtin ephemeris as geocentric GCRS vectors (hourly, splined
to the slots, for all sites), are rotated to CIRS, shifted to each site (parallax: about 1 deg
for the moon) and mapped to the horizon with the same matrices that serve the fields.
Illumination is astroplan's: (1 + cos(phase angle)) / 2 from the geocentric elongation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import astropy.units as u
import erfa
import numpy as np
from astropy.coordinates import get_body
from astropy.time import Time
from scipy.interpolate import CubicSpline

from ..model import Horizon, Site
from . import astro

BODY_NODE_S = 3600.0
DAY_S = 86400.0


@dataclass(eq=False)
class Ephemeris:
    """Per-site sky state at the horizon's samples: every slot's edges and middle.

    Sample ``k`` is at ``horizon.start + k * slot_s / 2`` (:func:`sample_times`): even ``k``
    are slot boundaries, odd ``k`` slot mid-times, so slot ``j`` spans samples ``2j..2j+2``.

    ``horizon_matrix[s, t]`` maps geocentric CIRS unit vectors to site ``s``'s horizon frame
    (ERFA atioq axes) and ``diurab[s]`` is its diurnal aberration: with them a field's altitude
    is one small matrix product. Moon RA/Dec are topocentric CIRS (apparent, CIO-based).
    """

    horizon: Horizon
    site_names: tuple[str, ...]
    t_unix: np.ndarray
    sun_alt_deg: np.ndarray
    moon_alt_deg: np.ndarray
    moon_ra_deg: np.ndarray
    moon_dec_deg: np.ndarray
    moon_illumination: np.ndarray
    horizon_matrix: np.ndarray
    diurab: np.ndarray


@dataclass(frozen=True)
class SkyState:
    """Sun/moon seen from several sites at the same times ([site, time] unless noted)."""

    sun_alt_deg: np.ndarray
    moon_alt_deg: np.ndarray
    moon_ra_deg: np.ndarray
    moon_dec_deg: np.ndarray
    moon_illumination: np.ndarray  # [time]
    horizon_matrix: np.ndarray  # [site, time, 3, 3]
    diurab: np.ndarray  # [site]


def sample_times(horizon: Horizon) -> np.ndarray:
    """The ``2 n_slots + 1`` instants a slot grid is checked at: edges and middles."""
    return horizon.start + 0.5 * horizon.slot_s * np.arange(2 * horizon.n_slots + 1)


def compute_ephemeris(sites: Sequence[Site], horizon: Horizon) -> Ephemeris:
    """Sun and moon for every site at every :func:`sample_times` instant of ``horizon``."""
    t = sample_times(horizon)
    sky = sky_state(sites, t)
    return Ephemeris(horizon, tuple(s.name for s in sites), t, sky.sun_alt_deg,
                     sky.moon_alt_deg, sky.moon_ra_deg, sky.moon_dec_deg, sky.moon_illumination,
                     sky.horizon_matrix, sky.diurab)


def moon_state(site: Site, t_unix) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Topocentric apparent moon RA/Dec (deg), altitude (deg) and illuminated fraction.

    At any times (array of any shape): for drivers and quality estimates off the slot grid.
    """
    t = np.asarray(t_unix, np.float64)
    sky = sky_state([site], t.ravel())
    return tuple(a.reshape(t.shape) for a in (sky.moon_ra_deg[0], sky.moon_dec_deg[0],
                                              sky.moon_alt_deg[0], sky.moon_illumination))


def sky_state(sites: Sequence[Site], t_unix: np.ndarray) -> SkyState:
    scales = astro.time_scales(t_unix)
    sun, moon = geocentric_bodies(t_unix)
    illumination = illuminated_fraction(sun, moon)
    frames = [astro.horizon_frame(s.lon_deg, s.lat_deg, s.height_m, scales) for s in sites]
    matrix = np.stack([f.matrix for f in frames])
    diurab = np.array([f.diurab for f in frames])
    topo_sun = unit(sun[None] - np.stack([f.observer_m for f in frames]))
    topo_moon = unit(moon[None] - np.stack([f.observer_m for f in frames]))
    sun_alt = altitude(matrix, diurab, topo_sun)
    moon_alt = altitude(matrix, diurab, topo_moon)
    moon_ra = np.degrees(np.arctan2(topo_moon[..., 1], topo_moon[..., 0])) % 360.0
    moon_dec = np.degrees(np.arcsin(np.clip(topo_moon[..., 2], -1.0, 1.0)))
    return SkyState(sun_alt, moon_alt, moon_ra, moon_dec, illumination, matrix, diurab)


def geocentric_bodies(t_unix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Geocentric CIRS sun and moon vectors [time, 3] (m).

    astropy's ephemeris and the precession-nutation matrix are evaluated at whole hours and
    interpolated by cubic splines (error < 0.01 arcsec for the moon). The nodes depend only on
    the UTC day, so a planner's slot grid, a simulator's batch of visits and a driver's single
    visit get the same values, and a process pays for astropy once a day.
    """
    t = np.asarray(t_unix, np.float64)
    sun, moon = np.empty((*t.shape, 3)), np.empty((*t.shape, 3))
    days = np.floor(t / DAY_S)
    for day in np.unique(days):
        at = days == day
        sun_spline, moon_spline = _day_bodies(int(day))
        sun[at], moon[at] = sun_spline(t[at]), moon_spline(t[at])
    return sun, moon


@lru_cache(maxsize=8)
def _day_bodies(day: int) -> tuple[CubicSpline, CubicSpline]:
    """Splines of the sun and moon through hourly nodes over UTC day ``day`` (3 h margins)."""
    nodes = day * DAY_S + BODY_NODE_S * np.arange(-3, DAY_S / BODY_NODE_S + 4)
    when = Time(nodes, format="unix", scale="utc")
    with astro.known_leap_seconds():
        gcrs_to_cirs = erfa.c2i06a(when.tt.jd1, when.tt.jd2)
        gcrs = [get_body(b, when).cartesian.xyz.to_value(u.m) for b in ("sun", "moon")]
    sun, moon = (CubicSpline(nodes, np.einsum("tij,jt->ti", gcrs_to_cirs, v), axis=0)
                 for v in gcrs)
    return sun, moon


def altitude(matrix: np.ndarray, diurab: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Altitudes (deg) of unit CIRS vectors ``v[site, time, 3]``."""
    h = np.einsum("stij,stj->sti", matrix, v)
    h[..., 1] += diurab[:, None]
    return astro.altaz_from_horizon(h)[0]


def illuminated_fraction(sun: np.ndarray, moon: np.ndarray) -> np.ndarray:
    """(1 + cos i) / 2 with phase angle i from geocentric sun and moon vectors [time, 3]."""
    d_sun, d_moon = np.linalg.norm(sun, axis=-1), np.linalg.norm(moon, axis=-1)
    cos_e = np.einsum("ti,ti->t", sun, moon) / (d_sun * d_moon)
    elongation = np.arccos(np.clip(cos_e, -1.0, 1.0))
    phase = np.arctan2(d_sun * np.sin(elongation), d_moon - d_sun * np.cos(elongation))
    return (1.0 + np.cos(phase)) / 2.0


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)
