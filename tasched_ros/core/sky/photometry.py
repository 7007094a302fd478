"""Observation quality: airmass, delivered seeing, sky brightness and 5-sigma depth.

Every function broadcasts over numpy arrays so a whole night of visits is assessed at once.
Constants and their sources (see also ``docs/metrics.md``):

* Airmass: Kasten & Young (1989, Appl. Opt. 28, 4735). Chosen over plane-parallel sec z because
  it stays finite and accurate down to the horizon: the paper's "alt > 0" runs reach airmass
  4 (its Table 6), where sec z overestimates by > 10 %.
* Seeing: delivered FWHM grows as X^0.6 (Kolmogorov turbulence; Roddier 1981). The site seeing is
  the zenith atmospheric FWHM at 500 nm; the LSST fiducial 0.7" yields the per-filter
  effective FWHM theta_eff of Ivezic et al. (2019, ApJ 873, 111, Table 2), which we scale.
* Dark sky: zenith m_sky of Ivezic et al. (2019) Table 2, brightened with airmass and by the moon
  with Krisciunas & Schaefer (1991, PASP 103, 1033), eqs. 1-3, 8, 15, 20-21, using each
  filter's extinction k_m from that Table 2 in place of k_V.
* Depth: Ivezic et al. (2019) eq. 6 with C_m, k_m of Table 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import InputError
from ..inputs.settings import Section, setting

FILTERS = ("u", "g", "r", "i", "z", "y")
# Ivezic et al. (2019), Table 2, per filter u g r i z y.
DARK_SKY_MAG = np.array([22.99, 22.26, 21.20, 20.48, 19.60, 18.61])  # m_sky, mag/arcsec^2
THETA_EFF_ARCSEC = np.array([0.92, 0.87, 0.83, 0.80, 0.78, 0.76])  # at 0.7" zenith seeing
EXTINCTION_MAG = np.array([0.491, 0.213, 0.126, 0.096, 0.069, 0.170])  # k_m, mag/airmass
C_M = np.array([23.09, 24.42, 24.44, 24.32, 24.16, 23.73])
FIDUCIAL_SEEING_ARCSEC = 0.7
FIDUCIAL_VISIT_S = 30.0


@dataclass(frozen=True)
class QualityConfig(Section):
    """What an observation is taken with and when it counts as good (``quality_ok``)."""

    filter: str = setting("z", "survey filter (the paper evaluates m5 in z)", choices=FILTERS)
    exposure_s: float = setting(30.0, "visit exposure time, seconds", lo=0.1, hi=3600.0)
    max_seeing_arcsec: float = setting(2.0, "worst delivered FWHM (at the target's airmass) "
                                            "that is still good", lo=0.1, hi=10.0)
    max_m5_loss_mag: float = setting(1.5, "largest m5 loss relative to a dark, zenith, "
                                          "0.7-arcsec visit of the same filter and exposure",
                                     lo=0.0, hi=10.0)
    min_m5_mag: float = setting(0.0, "absolute m5 floor (0 disables it)", lo=0.0, hi=30.0)


DEFAULT_QUALITY = QualityConfig()


@dataclass(eq=False)
class QualityArrays:
    """Per-visit quality columns, broadcast to the inputs' common shape."""

    airmass: np.ndarray
    seeing_arcsec: np.ndarray
    sky_mag_arcsec2: np.ndarray
    m5: np.ndarray
    ok: np.ndarray


def filter_index(filters: str | np.ndarray, source: str = "filter") -> np.ndarray:
    """Map filter names to rows of the constant tables; an unknown name is an InputError."""
    names = np.asarray(filters, dtype=str)
    unique, inverse = np.unique(names, return_inverse=True)  # loop over distinct names only
    unknown = [name for name in unique.tolist() if name not in FILTERS]
    if unknown:
        raise InputError(f"unknown filter {unknown[0]!r}; known: {', '.join(FILTERS)}",
                         source=source, value=unknown[0])
    rows = np.array([FILTERS.index(name) for name in unique.tolist()], dtype=np.intp)
    return rows[inverse].reshape(names.shape)


def airmass(alt_deg: np.ndarray) -> np.ndarray:
    """Kasten & Young (1989) relative air mass; NaN below the horizon."""
    alt = np.asarray(alt_deg, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        x = 1.0 / (np.sin(np.radians(alt)) + 0.50572 * (alt + 6.07995) ** -1.6364)
    return np.where(alt >= 0.0, x, np.nan)


def seeing_at_airmass(zenith_seeing_arcsec: np.ndarray, x: np.ndarray,
                      filters: str | np.ndarray = "z") -> np.ndarray:
    """Delivered effective FWHM in ``filters`` at airmass ``x`` for a zenith 500-nm seeing."""
    theta = THETA_EFF_ARCSEC[filter_index(filters)]
    scale = np.asarray(zenith_seeing_arcsec, dtype=np.float64) / FIDUCIAL_SEEING_ARCSEC
    return theta * scale * np.asarray(x, dtype=np.float64) ** 0.6


def _ks_airmass(alt_deg: np.ndarray) -> np.ndarray:
    """KS91 eq. 3: the airmass of the scattering layer, finite (5) at the horizon."""
    zenith = np.radians(90.0 - np.clip(alt_deg, 0.0, 90.0))
    return (1.0 - 0.96 * np.sin(zenith) ** 2) ** -0.5


def _mag_to_nanolambert(mag: np.ndarray) -> np.ndarray:
    return 34.08 * np.exp(20.7233 - 0.92104 * mag)  # KS91 eq. 1


def _nanolambert_to_mag(b: np.ndarray) -> np.ndarray:
    return (20.7233 - np.log(b / 34.08)) / 0.92104


def _moon_flux(moon_illumination: np.ndarray) -> np.ndarray:
    """KS91 eq. 20: the moon's illuminance for its illuminated fraction (phase 0 = full)."""
    illum = np.clip(np.asarray(moon_illumination, dtype=np.float64), 0.0, 1.0)
    phase = np.degrees(np.arccos(2.0 * illum - 1.0))
    return 10.0 ** (-0.4 * (3.84 + 0.026 * phase + 4e-9 * phase**4))


def _scattering(moon_sep_deg: np.ndarray) -> np.ndarray:
    """KS91 eq. 21, separations clipped to [10, 180] deg (the model's validity limit)."""
    rho = np.clip(np.asarray(moon_sep_deg, dtype=np.float64), 10.0, 180.0)
    return 10.0**5.36 * (1.06 + np.cos(np.radians(rho)) ** 2) + 10.0 ** (6.15 - rho / 40.0)


def _dark_sky(rows: np.ndarray, x: np.ndarray) -> np.ndarray:
    """KS91 eq. 2: the dark sky (nanolamberts) at scattering airmass ``x``."""
    k = EXTINCTION_MAG[rows]
    return _mag_to_nanolambert(DARK_SKY_MAG[rows]) * x * 10.0 ** (-0.4 * k * (x - 1.0))


def sky_brightness(alt_deg: np.ndarray, moon_alt_deg: np.ndarray, moon_sep_deg: np.ndarray,
                   moon_illumination: np.ndarray, filters: str | np.ndarray = "z") -> np.ndarray:
    """Sky surface brightness (mag/arcsec^2): dark sky at the target's airmass plus moonlight.

    The moon term follows KS91 with the filter's k_m; the moon only counts when above the
    horizon. Separations under 10 deg are clipped to 10 deg, the model's stated validity limit.
    """
    rows = filter_index(filters)
    k = EXTINCTION_MAG[rows]
    x = _ks_airmass(np.asarray(alt_deg, dtype=np.float64))
    moon_alt = np.asarray(moon_alt_deg, dtype=np.float64)
    x_moon = _ks_airmass(moon_alt)
    moon = (_scattering(moon_sep_deg) * _moon_flux(moon_illumination)
            * 10.0 ** (-0.4 * k * x_moon) * (1.0 - 10.0 ** (-0.4 * k * x)))
    moon = np.where(moon_alt > 0.0, moon, 0.0)  # eq. 15
    return _nanolambert_to_mag(_dark_sky(rows, x) + moon)


def limiting_magnitude(sky_mag: np.ndarray, seeing_eff_arcsec: np.ndarray, x: np.ndarray,
                       exposure_s: float | np.ndarray, filters: str | np.ndarray = "z",
                       cloud_fraction: float | np.ndarray = 0.0) -> np.ndarray:
    """5-sigma point-source depth, Ivezic et al. (2019) eq. 6.

    ``cloud_fraction`` acts as grey extinction of the source, -2.5 log10(1 - c), as OpSim
    applies cloud extinction; c >= 1 (fully overcast) gives -inf.
    """
    rows = filter_index(filters)
    with np.errstate(divide="ignore"):
        clouds = -2.5 * np.log10(1.0 - np.clip(cloud_fraction, 0.0, 1.0))
    return (C_M[rows] + 0.50 * (np.asarray(sky_mag) - 21.0)
            + 2.5 * np.log10(0.7 / np.asarray(seeing_eff_arcsec))
            + 1.25 * np.log10(np.asarray(exposure_s, dtype=np.float64) / FIDUCIAL_VISIT_S)
            - EXTINCTION_MAG[rows] * (np.asarray(x) - 1.0) - clouds)


def dark_zenith_m5(filters: str | np.ndarray, exposure_s: float | np.ndarray) -> np.ndarray:
    """Depth of a dark, zenith, fiducial-seeing visit: the reference for ``max_m5_loss_mag``."""
    rows = filter_index(filters)
    return limiting_magnitude(DARK_SKY_MAG[rows], THETA_EFF_ARCSEC[rows], 1.0, exposure_s,
                              filters)


def assess(alt_deg: np.ndarray, moon_alt_deg: np.ndarray, moon_sep_deg: np.ndarray,
           moon_illumination: np.ndarray, zenith_seeing_arcsec: np.ndarray,
           filter: str | np.ndarray | None = None, exposure_s: float | np.ndarray | None = None,
           cloud_fraction: float | np.ndarray = 0.0, *,
           config: QualityConfig = DEFAULT_QUALITY) -> QualityArrays:
    """Quality of visits; filter and exposure default to the config's survey values."""
    filters = config.filter if filter is None else filter
    exposure = config.exposure_s if exposure_s is None else exposure_s
    x = airmass(alt_deg)
    seeing = seeing_at_airmass(zenith_seeing_arcsec, x, filters)
    sky = sky_brightness(alt_deg, moon_alt_deg, moon_sep_deg, moon_illumination, filters)
    m5 = limiting_magnitude(sky, seeing, x, exposure, filters, cloud_fraction)
    with np.errstate(invalid="ignore"):
        ok = (seeing <= config.max_seeing_arcsec) & (m5 >= lowest_m5(config, filters, exposure))
    return QualityArrays(x, seeing, sky, m5, ok)


def lowest_m5(config: QualityConfig, filters: str | np.ndarray,
              exposure_s: float | np.ndarray) -> np.ndarray:
    """The lowest m5 that passes ``config``'s cut: the loss limit's or the absolute floor."""
    return np.maximum(dark_zenith_m5(filters, exposure_s) - config.max_m5_loss_mag,
                      config.min_m5_mag)


def good_altitude_deg(config: QualityConfig, zenith_seeing_arcsec: float) -> float:
    """The lowest altitude (deg) at which a moonless visit can pass ``config``'s cut.

    On a 0.01-deg grid, at ``zenith_seeing_arcsec``; ``inf`` if none does, even the zenith.
    On a dark sky quality only worsens with airmass (the seeing grows as X^0.6, extinction and
    the sky brighten), so no visit below this altitude can count: a planner that schedules one
    spends the telescope on an observation that fails the cut (seen at an altitude limit of 0:
    1643 of 3678 visits failed it, and the feedback then planned those fields again).
    """
    alt = np.linspace(0.0, 90.0, 9001)
    q = assess(alt, np.full_like(alt, -90.0), np.full_like(alt, 180.0), np.zeros_like(alt),
               np.full_like(alt, zenith_seeing_arcsec), config=config)
    good = np.flatnonzero(q.ok)
    return float(alt[good[0]]) if good.size else math.inf


@dataclass(frozen=True)
class QualityCut:
    """The part of ``config``'s cut a plan can foresee: at the median seeing, moon included.

    The weather of a visit is not known when it is planned, its geometry is: a visit that
    fails the cut at the median seeing because it is low (:attr:`floor_deg`) or because the
    moon brightens its sky fails it whatever the seeing does, so the planner does not spend a
    telescope on it (at a 0-deg altitude limit 62 of 3678 visits failed on moonlight alone
    with the moonless floor; with the moon up and > 50 % lit, 28 of 4484 at 30 deg).

    The planner asks for millions of (field, slot) cells, so :meth:`passes` does not run
    :func:`assess` per cell. Above the floor the seeing always passes and the cut is on the
    sky: KS91's moonlight is scattering(separation) x :meth:`moon_light` x a factor of the
    target's altitude, so a visit passes when scattering x moon light <= a budget that
    depends on the altitude alone. Both are tabulated once, scattering on a grid of the
    separation's cosine and the budget on a grid of the altitude's sine (taken at the grid
    point below: never more generous). The verdict is :func:`assess`'s except within
    ~1e-4 mag of the cut (test/core/test_quality.py checks it).
    """

    config: QualityConfig
    seeing_arcsec: float

    @cached_property
    def floor_deg(self) -> float:
        """:func:`good_altitude_deg`: below it no visit passes, moon or not."""
        return good_altitude_deg(self.config, self.seeing_arcsec)

    @cached_property
    def threshold_m5(self) -> float:
        """The lowest m5 that passes: the loss limit's and the absolute floor's."""
        return float(lowest_m5(self.config, self.config.filter, self.config.exposure_s))

    @cached_property
    def _k(self) -> float:
        return float(EXTINCTION_MAG[filter_index(self.config.filter)])

    @cached_property
    def _budget(self) -> tuple[float, float, np.ndarray]:
        """Sine grid start and step, and the moonlight budget (scattering units) on it."""
        config, rows = self.config, filter_index(self.config.filter)
        first = math.sin(math.radians(min(self.floor_deg, 90.0)))
        step = 1e-5
        sin_alt = np.arange(first, 1.0 + step, step)
        alt = np.degrees(np.arcsin(np.minimum(sin_alt, 1.0)))
        x = airmass(alt)
        seeing = seeing_at_airmass(self.seeing_arcsec, x, config.filter)
        at_21 = limiting_magnitude(21.0, seeing, x, config.exposure_s, config.filter)
        sky = _mag_to_nanolambert(21.0 + 2.0 * (self.threshold_m5 - at_21))  # brightest sky
        x_sky = _ks_airmass(alt)
        moon = sky - _dark_sky(rows, x_sky)
        return first, step, moon / (1.0 - 10.0 ** (-0.4 * self._k * x_sky))

    @cached_property
    def _scattering(self) -> tuple[float, np.ndarray]:
        """The cosine grid's step and KS91's scattering on it, from -1 to 1."""
        step = 2e-5
        cos_sep = np.linspace(-1.0, 1.0, int(round(2.0 / step)) + 1)
        return step, _scattering(np.degrees(np.arccos(cos_sep)))

    def moon_light(self, moon_alt_deg: np.ndarray, moon_illumination: np.ndarray) -> np.ndarray:
        """The moon's illuminance after extinction for this filter, 0 with the moon down."""
        moon_alt = np.asarray(moon_alt_deg, dtype=np.float64)
        light = _moon_flux(moon_illumination) * 10.0 ** (-0.4 * self._k * _ks_airmass(moon_alt))
        return np.where(moon_alt > 0.0, light, 0.0)

    def passes(self, sin_alt: np.ndarray, cos_sep: np.ndarray,
               moon_light: np.ndarray) -> np.ndarray:
        """Whether visits pass the cut at the median seeing and no clouds.

        ``sin_alt`` the target's sine of altitude (below the floor's: never), ``cos_sep`` the
        cosine of its moon separation, ``moon_light`` :meth:`moon_light` at that instant.
        """
        first, step, budget = self._budget
        sin_alt = np.asarray(sin_alt)
        at = np.clip(((sin_alt - first) / step).astype(np.intp), 0, budget.size - 1)
        c_step, scattering = self._scattering
        near = np.rint((np.clip(cos_sep, -1.0, 1.0) + 1.0) / c_step).astype(np.intp)
        return (scattering[near] * moon_light <= budget[at]) & (sin_alt >= first)
