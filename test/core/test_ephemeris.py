"""Sun, moon and point astrometry against astropy/astroplan with the same bundled IERS."""

import warnings

import astropy.units as u
import numpy as np
from astroplan import moon_illumination
from astropy.coordinates import AltAz, EarthLocation, SkyCoord, get_body, get_sun
from astropy.time import Time

from tasched_ros.core.inputs.sites import site_set
from tasched_ros.core.model import Horizon, Site, Telescope
from tasched_ros.core.sky.astro import altaz_deg
from tasched_ros.core.sky.ephemeris import compute_ephemeris, moon_state, sample_times
from tasched_ros.core.sky.sphere import angular_separation_deg

START = 1774008000.0  # 2026-03-20T12:00Z: the 24 h horizon crosses UTC midnight
ARCSEC = 1 / 3600


def site(name, lon, lat, height=1000.0):
    return Site(name, name, lon, lat, height, (Telescope("t1"),))


def altaz_frame(s, t):
    loc = EarthLocation.from_geodetic(s.lon_deg * u.deg, s.lat_deg * u.deg, s.height_m * u.m)
    return loc, AltAz(obstime=Time(t, format="unix"), location=loc, pressure=0 * u.hPa)


def test_sun_and_moon_match_astropy_at_all_longitudes():
    sites = (*site_set(20), site("east150", 150.0, -33.0), site("west155", -155.0, 20.0))
    horizon = Horizon(START)
    eph = compute_ephemeris(sites, horizon)
    t = sample_times(horizon)  # slot edges and middles
    assert eph.sun_alt_deg.shape == eph.moon_alt_deg.shape == (len(sites), 2 * horizon.n_slots + 1)
    np.testing.assert_array_equal(t[1::2], horizon.slot_mids())
    every = slice(None, None, 9)  # astropy is slow: every 22.5 min, edges and middles
    grid = np.broadcast_to(t[every], (len(sites), t[every].size))
    loc, frame = altaz_frame(BatchSite(sites), grid)  # one astropy call for all sites
    sun = get_sun(frame.obstime).transform_to(frame).alt.deg
    moon = get_body("moon", frame.obstime, location=loc).transform_to(frame).alt.deg
    assert np.abs(eph.sun_alt_deg[:, every] - sun).max() < ARCSEC
    assert np.abs(eph.moon_alt_deg[:, every] - moon).max() < ARCSEC
    # every site sees day and night, so swapped sunrise/sunset would show as a huge error
    assert (sun.min(axis=1) < -18).all() and (sun.max(axis=1) > 0).all()
    np.testing.assert_allclose(eph.moon_illumination, moon_illumination(Time(t, format="unix")),
                               atol=1e-7)


class BatchSite:
    """Site coordinates as [site, 1] columns, so astropy broadcasts them against times."""

    def __init__(self, sites):
        for key in ("lon_deg", "lat_deg", "height_m"):
            setattr(self, key, np.array([getattr(s, key) for s in sites])[:, None])


def test_moon_state_off_grid_matches_astropy():
    s = site("east150", 150.0, -33.0)
    t = START + np.array([[0.0, 1234.5], [86399.0, 5e5]])
    ra, dec, alt, illum = moon_state(s, t)
    assert ra.shape == t.shape
    loc, frame = altaz_frame(s, t)
    moon = get_body("moon", frame.obstime, location=loc)
    np.testing.assert_allclose(alt, moon.transform_to(frame).alt.deg, atol=ARCSEC)
    np.testing.assert_allclose(illum, moon_illumination(frame.obstime), atol=1e-7)
    topo = moon.transform_to(frame).transform_to("cirs")  # topocentric apparent place
    sep = angular_separation_deg(ra, dec, topo.ra.deg, topo.dec.deg)
    assert sep.max() < 2 * ARCSEC


def test_altaz_point_function_matches_astropy():
    rng = np.random.default_rng(7)
    n = 500
    ra, dec = rng.uniform(0, 360, n), np.degrees(np.arcsin(rng.uniform(-1, 1, n)))
    t = START + rng.uniform(-86400, 86400 * 30, n)
    for s in (site("west155", -155.48, 19.83, 4139.0), site("pole", 10.0, -89.9, 2800.0)):
        alt, az = altaz_deg(s, ra, dec, t)
        _, frame = altaz_frame(s, t)
        ref = SkyCoord(ra * u.deg, dec * u.deg).transform_to(frame)
        assert np.abs(alt - ref.alt.deg).max() < ARCSEC
        daz = (az - ref.az.deg + 180) % 360 - 180
        assert np.abs(daz * np.cos(np.radians(alt))).max() < ARCSEC
    alt, az = altaz_deg(site("x", 0, 0), np.array([[1.0], [2.0]]), 3.0, np.array([START, START]))
    assert alt.shape == az.shape == (2, 2)


def test_angular_separation_matches_astropy_including_antipodes():
    rng = np.random.default_rng(3)
    ra1, ra2 = rng.uniform(0, 360, (2, 1000))
    dec1, dec2 = np.degrees(np.arcsin(rng.uniform(-1, 1, (2, 1000))))
    ref = SkyCoord(ra1 * u.deg, dec1 * u.deg).separation(SkyCoord(ra2 * u.deg, dec2 * u.deg))
    np.testing.assert_allclose(angular_separation_deg(ra1, dec1, ra2, dec2), ref.deg, atol=1e-9)
    assert angular_separation_deg(10, 20, 190, -20) == 180.0
    assert angular_separation_deg(10, 20, 10, 20) == 0.0


def test_beyond_the_iers_table_is_silent_and_sane():
    """2031 is past the bundled IERS-A predictions: values are held, nothing is downloaded."""
    horizon = Horizon(1924991200.0, duration_s=3600.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        eph = compute_ephemeris(site_set(2), horizon)
        alt, _ = altaz_deg(site_set(1)[0], 10.0, 20.0, horizon.start)
    assert np.isfinite(eph.sun_alt_deg).all() and np.isfinite(alt)
