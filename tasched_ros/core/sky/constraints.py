"""The predictable constraints at sampled instants, and why a sampled check is exact.

Every constraint is a threshold on a smooth function of time: the sine of the sun's, the
field's and the moon's topocentric altitude, the cosine of the field-moon separation, and the
moon's illuminated fraction. A check at sample instants ``h`` seconds apart can miss what
happens *between* samples; it cannot miss it by more than the linear-interpolation bound

    |f(t) - interpolant(t)| <= max|f''| * h**2 / 8,

so tightening every threshold by that :func:`margin` makes "all samples pass" imply "every
instant passes". The curvatures, per second squared (omega = Earth's rotation rate,
7.29e-5 rad/s; a rigorous bound for each, then one constant that covers them all):

* sin(altitude) of a field fixed in CIRS: sin(phi) sin(dec) + cos(phi) cos(dec) cos(H) with
  dH/dt = omega, so |f''| <= omega**2 (the daily interpolated CIRS vectors add nothing: their
  second derivative is zero between nodes). Near upper culmination the interior extremum is a
  maximum (harmless for "above the limit"), near lower culmination a minimum -- the margin
  covers it.
* sin(altitude) of the sun: hour-angle rate omega minus ~1 deg/day of its own motion, the same
  bound within 0.3 %; interior extremum a minimum at midnight (harmless for "below twilight"),
  a maximum at noon (polar nights near twilight: covered).
* sin(altitude) of the moon: hour-angle rate below omega, topocentric parallax (<= 1.03 deg,
  turning at omega) adds <= 1.8 % of omega**2, its declination drift (<= 7 deg/day) far less.
* cos(field-moon separation) = v . m(t) with |m''| <= |m'|**2 + |parallax acceleration|
  <= (4.6e-6)**2 + 0.018 omega**2 = 1.2e-10 /s**2: 2 % of omega**2. Over a whole 5-minute
  slot the separation's cosine then leaves its chord by at most 1.2e-10 * 300**2 / 8 = 1.4e-6,
  0.6 arcsec at 30 deg (``test_constraints`` measures the curvatures against these bounds).
* the illuminated fraction (1 + cos i) / 2, phase angle rate <= 3.3e-6 rad/s: |f''| < 1e-11.

:data:`CURVATURE` = 1.25 omega**2 bounds all of them (the illumination has its own, tiny
bound). At the planning grid (edges and middle of 5-minute slots, h = 150 s) the margin is
1.9e-5 in sine or cosine: 4.5 arcsec of altitude at 30 deg, 7.7 arcsec of separation at
30 deg. Between exposure-cycle samples (h = 40 s) it is 1.3e-6.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntFlag
from typing import TYPE_CHECKING

import numpy as np

from ..model import Site
from . import astro
from .ephemeris import sky_state

if TYPE_CHECKING:
    from .visibility import VisibilityConfig

ROTATION_RAD_S = 7.2921159e-5
#: Bound on |d^2/dt^2| of sin(altitude) (field, sun, moon) and of cos(moon separation), 1/s^2.
CURVATURE = 1.25 * ROTATION_RAD_S**2
#: Bound on |d^2/dt^2| of the moon's illuminated fraction, 1/s^2.
ILLUMINATION_CURVATURE = 1e-11


def margin(spacing_s: float, curvature: float = CURVATURE) -> float:
    """How far a smooth function can stray between samples ``spacing_s`` apart."""
    return curvature * spacing_s**2 / 8.0


class Broken(IntFlag):
    """Which constraints a sample breaks (0: none)."""

    NONE = 0
    SUN = 1
    ALTITUDE = 2
    MOON_SEPARATION = 4
    MOON_PHASE = 8
    MOON_POSITION = 16


@dataclass(frozen=True)
class Limits:
    """A config's thresholds as sines/cosines, tightened for samples ``spacing_s`` apart.

    With ``spacing_s = 0`` they are the raw thresholds (an audit of the samples themselves).
    The trivial illumination bounds 0 and 1 are not tightened: they exclude nothing. The
    config's astroplan entries that the core vectorises count (``config.resolved``).
    """

    sin_sun_max: float
    sin_alt_min: float
    cos_sep_max: float  # +inf: no separation limit
    illumination_lo: float
    illumination_hi: float
    moon_up: str
    sin_moon_edge: float  # "up" needs sin(moon alt) >= +edge, "down" <= -edge

    @classmethod
    def of(cls, config: VisibilityConfig, spacing_s: float = 0.0) -> Limits:
        config = config.resolved
        m, mi = margin(spacing_s), margin(spacing_s, ILLUMINATION_CURVATURE)
        sep = config.min_moon_separation_deg
        return cls(
            sin_sun_max=math.sin(math.radians(config.twilight_deg)) - m,
            sin_alt_min=math.sin(math.radians(config.altitude_limit_deg)) + m,
            cos_sep_max=math.cos(math.radians(sep)) - m if sep > 0.0 else math.inf,
            illumination_lo=(config.moon_illumination_min + mi
                             if config.moon_illumination_min > 0.0 else -math.inf),
            illumination_hi=(config.moon_illumination_max - mi
                             if config.moon_illumination_max < 1.0 else math.inf),
            moon_up=config.moon_up, sin_moon_edge=m)

    def dark(self, sin_sun: np.ndarray) -> np.ndarray:
        return sin_sun <= self.sin_sun_max

    def moon_phase(self, illumination: np.ndarray) -> np.ndarray:
        return (illumination >= self.illumination_lo) & (illumination <= self.illumination_hi)

    def moon_position(self, sin_moon: np.ndarray) -> np.ndarray:
        if self.moon_up == "up":
            return sin_moon >= self.sin_moon_edge
        if self.moon_up == "down":
            return sin_moon < -self.sin_moon_edge
        return np.ones(np.shape(sin_moon), dtype=bool)

    def altitude(self, sin_alt: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        return np.greater_equal(sin_alt, self.sin_alt_min, out=out)

    def separation(self, cos_sep: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        return np.less_equal(cos_sep, self.cos_sep_max, out=out)


@dataclass(frozen=True)
class SkySamples:
    """What the constraints read at each sample (one site; a field and an instant each)."""

    t_unix: np.ndarray
    sin_sun: np.ndarray
    sin_field: np.ndarray
    cos_moon_sep: np.ndarray
    sin_moon: np.ndarray
    moon_illumination: np.ndarray

    def broken(self, limits: Limits) -> np.ndarray:
        """Per sample, the :class:`Broken` flags (as ints)."""
        flags = np.zeros(self.t_unix.shape, dtype=np.int64)
        for ok, flag in ((limits.dark(self.sin_sun), Broken.SUN),
                         (limits.altitude(self.sin_field), Broken.ALTITUDE),
                         (limits.separation(self.cos_moon_sep), Broken.MOON_SEPARATION),
                         (limits.moon_phase(self.moon_illumination), Broken.MOON_PHASE),
                         (limits.moon_position(self.sin_moon), Broken.MOON_POSITION)):
            flags |= np.where(ok, 0, int(flag))
        return flags

    def describe(self, i: int, flags: int, config: VisibilityConfig) -> str:
        """Why sample ``i`` fails, in degrees and UTC, e.g. for a record's reason."""
        config = config.resolved
        deg = math.degrees
        parts = []
        if flags & Broken.SUN:
            parts.append(f"sun at {deg(math.asin(self.sin_sun[i])):.3f} deg "
                         f"(twilight {config.twilight_deg:g})")
        if flags & Broken.ALTITUDE:
            parts.append(f"field at {deg(math.asin(self.sin_field[i])):.3f} deg "
                         f"(limit {config.altitude_limit_deg:.2f})")
        if flags & Broken.MOON_SEPARATION:
            sep = deg(math.acos(np.clip(self.cos_moon_sep[i], -1.0, 1.0)))
            parts.append(f"moon {sep:.3f} deg away (limit {config.min_moon_separation_deg:g})")
        if flags & Broken.MOON_PHASE:
            parts.append(f"moon illumination {self.moon_illumination[i]:.3f} outside "
                         f"[{config.moon_illumination_min:g}, {config.moon_illumination_max:g}]")
        if flags & Broken.MOON_POSITION:
            parts.append(f"moon at {deg(math.asin(self.sin_moon[i])):.3f} deg "
                         f"(wanted {config.moon_up})")
        when = np.datetime64(int(round(self.t_unix[i])), "s")
        return f"{', '.join(parts)} at {when}Z"


def sample_sky(site: Site, ra_deg, dec_deg, t_unix) -> SkySamples:
    """Sun, moon and field seen from ``site``: ``ra/dec`` (ICRS) broadcast against ``t_unix``.

    The same chain as the planning grid (:mod:`.ephemeris`, :mod:`.visibility`): geocentric
    CIRS field vectors, topocentric sun and moon, one horizon matrix per instant.
    """
    ra, dec, t = (a.ravel() for a in np.broadcast_arrays(
        np.asarray(ra_deg, np.float64), np.asarray(dec_deg, np.float64),
        np.asarray(t_unix, np.float64)))
    if t.size == 0:
        return SkySamples(t, t, t, t, t, t)
    sky = sky_state([site], t)
    field = astro.cirs_vectors_at(ra, dec, t)  # [n, 3]
    h = np.einsum("tij,tj->ti", sky.horizon_matrix[0], field)
    h[:, 1] += sky.diurab[0]
    moon = astro.unit_vectors(np.radians(sky.moon_ra_deg[0]), np.radians(sky.moon_dec_deg[0]))
    return SkySamples(
        t_unix=t, sin_sun=np.sin(np.radians(sky.sun_alt_deg[0])),
        sin_field=h[:, 2] / np.linalg.norm(h, axis=1),
        cos_moon_sep=np.einsum("ti,ti->t", field, moon),
        sin_moon=np.sin(np.radians(sky.moon_alt_deg[0])),
        moon_illumination=np.asarray(sky.moon_illumination))
