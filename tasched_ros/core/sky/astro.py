"""Offline astropy setup and fast CIRS-based point astrometry.

The scheduler must run on machines without network, so IERS data come only from the bundled
``astropy-iers-data`` tables and never trigger a download or a staleness warning. Times beyond
the table are evaluated with the table's last values (astropy's clipped interpolation): for
UT1-UTC that is off by well under a second over a year, which moves altitudes by a few arcsec
at most -- far below what a 5-minute slot grid resolves.

Positions follow the IAU 2006/2000A CIO-based chain that astropy's ``AltAz`` uses (ERFA
``atciqz`` + ``atioq`` with no refraction), but split so that everything star-independent is
computed once per time: a geocentric CIRS unit vector of a field is mapped to the topocentric
horizon frame by one 3x3 matrix per (site, time) plus the diurnal-aberration offset.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache

import erfa
import numpy as np
from astropy.coordinates import solar_system_ephemeris
from astropy.utils import iers

from .eop import earth_orientation

ARCSEC = np.pi / (180.0 * 3600.0)
UNIX_EPOCH_JD = 2440587.5


def configure_offline() -> None:
    """Never download, never warn about table age; use astropy's builtin solar-system ephemeris."""
    iers.conf.auto_download = False
    iers.conf.auto_max_age = None
    iers.conf.iers_degraded_accuracy = "ignore"
    solar_system_ephemeris.set("builtin")


configure_offline()


@contextmanager
def known_leap_seconds() -> Iterator[None]:
    """Silence ERFA's 'dubious year' for UTC past the leap-second table's reach.

    That is ~5 years after the ERFA release: no future leap second is known, so UTC-TAI is
    held -- the right answer until one is announced.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*dubious year", category=erfa.ErfaWarning)
        yield


@dataclass(frozen=True)
class TimeScales:
    """Two-part Julian dates of the same instants in TT and UT1, plus polar motion (radians)."""

    tt1: np.ndarray
    tt2: np.ndarray
    ut11: np.ndarray
    ut12: np.ndarray
    xp: np.ndarray
    yp: np.ndarray


def time_scales(t_unix: np.ndarray) -> TimeScales:
    """TT, UT1 and polar motion for UTC POSIX seconds (IERS clipped to the bundled table).

    The same ERFA chain as astropy's ``Time(..., format="unix").tt / .ut1`` with the IERS-A
    table, without astropy ``Time`` objects: this runs per visit in every driver.
    """
    t = np.asarray(t_unix, dtype=np.float64)
    days = np.floor(t / 86400.0)
    utc1, utc2 = UNIX_EPOCH_JD + days, (t - days * 86400.0) / 86400.0
    dut1, pm_x, pm_y = earth_orientation().at(utc1, utc2)
    with known_leap_seconds():
        tt1, tt2 = erfa.taitt(*erfa.utctai(utc1, utc2))
        ut11, ut12 = erfa.utcut1(utc1, utc2, dut1)
    return TimeScales(tt1, tt2, ut11, ut12, pm_x * ARCSEC, pm_y * ARCSEC)


def unit_vectors(ra_rad: np.ndarray, dec_rad: np.ndarray) -> np.ndarray:
    """Cartesian unit vectors, last axis (x, y, z)."""
    cd = np.cos(dec_rad)
    return np.stack([cd * np.cos(ra_rad), cd * np.sin(ra_rad), np.sin(dec_rad)], axis=-1)


def cirs_vectors(ra_deg: np.ndarray, dec_deg: np.ndarray, scales: TimeScales) -> np.ndarray:
    """Geocentric apparent (CIRS) unit vectors of ICRS directions.

    Light deflection, aberration, precession-nutation; ``ra/dec`` broadcast against the times
    of ``scales``.
    """
    astrom, _ = erfa.apci13(scales.tt1, scales.tt2)
    ri, di = erfa.atciqz(np.radians(ra_deg), np.radians(dec_deg), astrom)
    return unit_vectors(ri, di)


def cirs_vectors_at(ra_deg, dec_deg, t_unix) -> np.ndarray:
    """:func:`cirs_vectors` at UTC POSIX times, linear between whole UTC days (last axis x, y, z).

    The star-independent astrometry (``apci13``: precession-nutation, the Earth's position and
    velocity) is computed once per UTC day and cached: per instant it costs 0.5 ms, per visit of
    a telescope tens of them. Over a day precession, nutation (shortest term of note: 0.2
    arcsec, 13.7 days) and annual aberration are smooth to < 0.01 arcsec of a straight line.
    """
    ra, dec, t = np.broadcast_arrays(np.asarray(ra_deg, np.float64),
                                     np.asarray(dec_deg, np.float64),
                                     np.asarray(t_unix, np.float64))
    day = np.floor(t / 86400.0)
    w = (t / 86400.0 - day)[..., None]
    days, inverse = np.unique(np.concatenate([day.ravel(), day.ravel() + 1.0]),
                              return_inverse=True)
    astrom = np.stack([_day_astrom(int(d)) for d in days.tolist()])[inverse]
    r2, d2 = np.concatenate([ra.ravel()] * 2), np.concatenate([dec.ravel()] * 2)
    v = unit_vectors(*erfa.atciqz(np.radians(r2), np.radians(d2), astrom))
    lo, hi = v[: t.size].reshape(*t.shape, 3), v[t.size:].reshape(*t.shape, 3)
    return lo + w * (hi - lo)


@lru_cache(maxsize=16)
def _day_astrom(day: int) -> np.ndarray:
    """ERFA's star-independent astrometry parameters at 00:00 UTC of UTC day ``day``."""
    scales = time_scales(np.array(day * 86400.0))
    return erfa.apci13(scales.tt1, scales.tt2)[0]


@dataclass(frozen=True)
class HorizonFrame:
    """CIRS -> topocentric horizon mapping for one site at a series of times.

    ``matrix[..., 3, 3]`` rotates a geocentric CIRS vector to (x south-ish, y east, z up) of
    ERFA's ``atioq`` after Earth rotation and polar motion; ``diurab`` is the diurnal aberration
    (added to y). ``observer_m[..., 3]`` is the site's geocentric CIRS position for parallax.
    """

    matrix: np.ndarray
    diurab: float
    observer_m: np.ndarray


def horizon_frame(lon_deg: float, lat_deg: float, height_m: float,
                  scales: TimeScales) -> HorizonFrame:
    """Star-independent observed-place parameters (ERFA ``apio``) as matrices, one per time."""
    sp = erfa.sp00(scales.tt1, scales.tt2)
    era = erfa.era00(scales.ut11, scales.ut12)
    elong, phi = np.radians(lon_deg), np.radians(lat_deg)
    astrom = erfa.apio(sp, era, elong, phi, height_m, scales.xp, scales.yp, 0.0, 0.0)
    ce, se = np.cos(astrom["eral"]), np.sin(astrom["eral"])
    xpl, ypl = astrom["xpl"], astrom["ypl"]
    sphi, cphi = np.sin(phi), np.cos(phi)
    zero, one = np.zeros_like(ce), np.ones_like(ce)
    rot = np.stack([np.stack([ce, se, zero], -1), np.stack([-se, ce, zero], -1),
                    np.stack([zero, zero, one], -1)], -2)
    polar = np.stack([np.stack([one, zero, xpl], -1), np.stack([zero, one, -ypl], -1),
                      np.stack([-xpl, ypl, one], -1)], -2)
    local = np.array([[sphi, 0.0, -cphi], [0.0, 1.0, 0.0], [cphi, 0.0, sphi]])
    pv = erfa.pvtob(elong, phi, height_m, scales.xp, scales.yp, sp, era)
    return HorizonFrame(local @ polar @ rot, float(np.ravel(astrom["diurab"])[0]), pv["p"])


def altaz_from_horizon(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Altitude and azimuth (degrees, N=0 E=90) from atioq horizon vectors (last axis x, y, z).

    ``v`` must already include the diurnal-aberration offset; its length does not matter.
    """
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    alt = np.degrees(np.arctan2(z, np.hypot(x, y)))
    az = np.degrees(np.arctan2(y, -x)) % 360.0
    return alt, az


def altaz_deg(site, ra_deg, dec_deg, t_unix) -> tuple[np.ndarray, np.ndarray]:
    """Topocentric altitude/azimuth (deg, no refraction) of ICRS directions; arrays broadcast.

    Star-independent work is done once per distinct time, so batches sharing times are cheap.
    """
    ra, dec, t = np.broadcast_arrays(np.asarray(ra_deg, np.float64),
                                     np.asarray(dec_deg, np.float64),
                                     np.asarray(t_unix, np.float64))
    t_u, inverse = np.unique(t, return_inverse=True)
    scales = time_scales(t_u)
    frame = horizon_frame(site.lon_deg, site.lat_deg, site.height_m, scales)
    astrom, _ = erfa.apci13(scales.tt1, scales.tt2)
    inverse = inverse.reshape(t.shape)
    ri, di = erfa.atciqz(np.radians(ra), np.radians(dec), astrom[inverse])
    v = np.einsum("...ij,...j->...i", frame.matrix[inverse], unit_vectors(ri, di))
    v[..., 1] += frame.diurab
    return altaz_from_horizon(v)
