"""Which field is observable from which site in which slot: the predictable constraints.

A slot is usable only if every constraint holds over the *whole* slot, not just at its middle:
each is evaluated at the slot's two edges and its middle (:func:`.ephemeris.sample_times`)
against thresholds tightened by the interpolation margin for samples 150 s apart
(:mod:`.constraints` derives it: 1.9e-5 in sine, 4.5 arcsec of altitude at 30 deg), which
provably covers any extremum between the samples. Per slot and site (shared by all fields): sun
below ``twilight_deg``, moon phase/position window, forecast. Per (site, field, slot): altitude
(and airmass) limit and moon separation, by a vectorised product of each field's apparent
(CIRS) unit vector with the site's per-sample horizon matrix. Field CIRS vectors are computed at
nodes at most a day apart and interpolated linearly: precession, nutation and annual aberration
are that smooth (interpolation error < 0.01 arcsec). ``altitude_deg`` is the slot middle's.

Moon semantics: a slot is usable only if the illuminated fraction is inside
[``moon_illumination_min``, ``moon_illumination_max``] *and* the moon's position satisfies
``moon_up`` ("any"; "up": topocentric altitude >= 0; "down": < 0). The window applies whether
the moon is up or not, so "< 5 % or moon set" is not expressible; the appendix-A scenarios are
(max 0.05, any), (0.05..0.5, up), (0.5..1, up).

``astroplan_constraints`` names astroplan constraint classes (:mod:`.astroplan_constraints`):
those the core vectorises fold into the limits above (:attr:`VisibilityConfig.resolved`), the
others are evaluated by astroplan at the same edge and middle instants and ANDed into the mask.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from ..errors import InputError
from ..inputs.settings import Section, setting
from ..model import FieldCatalog, Horizon, Site, Visibility
from . import astro
from .astroplan_constraints import ConstraintEntry, astroplan_mask
from .constraints import Limits
from .ephemeris import Ephemeris, compute_ephemeris

NODE_SPACING_S = 86400.0


@dataclass(frozen=True)
class VisibilityConfig(Section):
    twilight_deg: float = setting(-18.0, "sun altitude at or below which a slot is dark (deg)",
                                  lo=-90.0, hi=90.0)
    min_altitude_deg: float = setting(30.0, "lowest usable field altitude (deg, inclusive)",
                                      lo=-90.0, hi=90.0)
    max_airmass: float = setting(0.0, "highest usable airmass sec(z); 0 = no airmass limit",
                                 lo=0.0, hi=100.0)
    min_moon_separation_deg: float = setting(30.0, "closest usable field-moon distance (deg); "
                                             "0 = no limit", lo=0.0, hi=180.0)
    moon_illumination_min: float = setting(0.0, "lowest usable moon illuminated fraction",
                                           lo=0.0, hi=1.0)
    moon_illumination_max: float = setting(1.0, "highest usable moon illuminated fraction",
                                           lo=0.0, hi=1.0)
    moon_up: str = setting("any", "moon position required: any, up (alt >= 0) or down",
                           choices=("any", "up", "down"))
    astroplan_constraints: tuple[ConstraintEntry, ...] = setting(
        (), "astroplan constraints ANDed in, a list of {class: AltitudeConstraint, min: 45}: "
        "the core's own fold into the limits above, others astroplan evaluates "
        "(docs/constraints.md)",
        item=ConstraintEntry.parse)

    def __post_init__(self) -> None:
        super().__post_init__()
        if 0.0 < self.max_airmass < 1.0:
            raise InputError("max_airmass must be 0 (off) or >= 1", source="max_airmass",
                             value=self.max_airmass)
        if self.moon_illumination_min > self.moon_illumination_max:
            raise InputError("moon_illumination_min exceeds moon_illumination_max",
                             source="moon_illumination_min", value=self.moon_illumination_min)
        self.resolved  # noqa: B018 -- refuse a bad fold on loading, not at the first plan

    @cached_property
    def resolved(self) -> VisibilityConfig:
        """This config with every entry the core vectorises folded into its own limits.

        Its ``astroplan_constraints`` keeps only the entries astroplan evaluates. Folding takes
        the stricter bound; an entry that cannot fold (a moon-up illumination window while
        ``moon_up`` is down, or windows that do not overlap) is left to astroplan.
        """
        if not self.astroplan_constraints:
            return self
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        rest = []
        for entry in self.astroplan_constraints:
            limits = entry.core_limits()
            folded = None if limits is None else fold(values, limits)
            if folded is None:
                rest.append(entry)
                continue
            try:
                VisibilityConfig(**{**folded, "astroplan_constraints": ()})
            except InputError as exc:
                raise InputError(f"{entry.label()} as the core's limit: {exc}",
                                 source="visibility.astroplan_constraints",
                                 value=entry.label()) from exc
            values = folded
        if len(rest) == len(self.astroplan_constraints):  # nothing folds: already resolved
            return self
        return VisibilityConfig(**{**values, "astroplan_constraints": tuple(rest)})

    @property
    def altitude_limit_deg(self) -> float:
        """The stricter of the altitude limit and the airmass limit (plane-parallel sec z)."""
        if self.max_airmass == 0.0:
            return self.min_altitude_deg
        return max(self.min_altitude_deg, math.degrees(math.asin(1.0 / self.max_airmass)))


def fold(values: dict[str, Any], limits: dict[str, Any]) -> dict[str, Any] | None:
    """``values`` (VisibilityConfig fields) tightened by an entry's ``limits``, or ``None``."""
    out = dict(values)
    for key, value in limits.items():
        if key in ("min_altitude_deg", "min_moon_separation_deg", "moon_illumination_min"):
            out[key] = max(out[key], value)
        elif key in ("twilight_deg", "moon_illumination_max"):
            out[key] = min(out[key], value)
        elif key == "max_airmass":
            out[key] = value if out[key] == 0.0 else min(out[key], value)
        elif key == "moon_up":
            if out[key] not in ("any", value):
                return None
            out[key] = value
    if out["moon_illumination_min"] > out["moon_illumination_max"]:
        return None
    return out


def compute_visibility(sites: Sequence[Site], fields: FieldCatalog, horizon: Horizon,
                       config: VisibilityConfig, *, forecast_open: np.ndarray | None = None,
                       ephemeris: Ephemeris | None = None) -> Visibility:
    """Mask, altitude [site, field, slot] and telescope time [site, slot] over ``horizon``."""
    names = tuple(s.name for s in sites)
    n_slots = horizon.n_slots
    if ephemeris is None:
        ephemeris = compute_ephemeris(sites, horizon)
    elif ephemeris.site_names != names or ephemeris.horizon != horizon:
        raise InputError("ephemeris was computed for other sites or another horizon",
                         source="ephemeris", value=ephemeris.site_names)
    is_open = check_forecast(forecast_open, (len(sites), n_slots))
    limits = Limits.of(config, 0.5 * horizon.slot_s)
    dark = whole_slot(limits.dark(np.sin(np.radians(ephemeris.sun_alt_deg))).T).T
    telescope_time = dark & is_open
    usable = telescope_time & whole_slot(moon_ok(ephemeris, limits).T).T
    cirs = field_vectors(fields, ephemeris.t_unix)  # [sample, 3, field]
    moon = astro.unit_vectors(np.radians(ephemeris.moon_ra_deg),
                              np.radians(ephemeris.moon_dec_deg))  # [site, sample, 3]
    mask = np.empty((len(sites), len(fields), n_slots), dtype=bool)
    altitude = np.empty((len(sites), len(fields), n_slots), dtype=np.float32)
    entries = config.resolved.astroplan_constraints
    for s in range(len(sites)):
        # One product per sample gives the east and up components of the field in the horizon
        # frame and the cosine of its moon separation. The frame is a rotation, so with the
        # diurnal aberration d (< 1.6e-6) added to east, |h| = sqrt(1 + 2 d east + d^2)
        # = 1 + d east to 1e-12, and sin(alt) = up / |h| = up - d up east (no north needed).
        rows = np.concatenate([ephemeris.horizon_matrix[s][:, 1:], moon[s][:, None, :]], axis=1)
        east, up, cos_sep = np.matmul(rows, cirs).transpose(1, 0, 2)  # each [sample, field]
        sin_alt = up * east
        sin_alt *= -ephemeris.diurab[s]
        sin_alt += up
        ok = limits.altitude(sin_alt) & limits.separation(cos_sep)
        altitude[s] = np.degrees(np.arcsin(np.clip(sin_alt[1::2], -1.0, 1.0))).T
        if entries:  # astroplan's verdict at the same instants: [field, sample]
            ok &= astroplan_mask(sites[s], fields, entries, ephemeris.t_unix).T
        mask[s] = (whole_slot(ok) & usable[s][:, None]).T
    return Visibility(horizon, names, fields.ids.copy(), mask, altitude, telescope_time)


def whole_slot(ok: np.ndarray) -> np.ndarray:
    """[sample, ...] -> [slot, ...]: a slot passes when its two edges and its middle pass."""
    return ok[0:-1:2] & ok[1::2] & ok[2::2]


def field_vectors(fields: FieldCatalog, t_unix: np.ndarray) -> np.ndarray:
    """Geocentric CIRS unit vectors [time, 3, field], linear between nodes <= 1 day apart."""
    n_nodes = max(2, math.ceil((t_unix[-1] - t_unix[0]) / NODE_SPACING_S) + 1)
    nodes = np.linspace(t_unix[0], t_unix[-1], n_nodes)
    at_nodes = astro.cirs_vectors(fields.ra_deg[None, :], fields.dec_deg[None, :],
                                  astro.time_scales(nodes[:, None]))  # [node, field, 3]
    at_nodes = np.ascontiguousarray(at_nodes.transpose(0, 2, 1))  # [node, 3, field]
    k = np.clip(np.searchsorted(nodes, t_unix, side="right") - 1, 0, n_nodes - 2)
    w = ((t_unix - nodes[k]) / (nodes[k + 1] - nodes[k]))[:, None, None]
    return at_nodes[k] + w * (at_nodes[k + 1] - at_nodes[k])


def moon_ok(ephemeris: Ephemeris, limits: Limits) -> np.ndarray:
    """[site, sample]: illumination inside the window and the moon where ``moon_up`` wants it."""
    phase = limits.moon_phase(ephemeris.moon_illumination)[None, :]
    return phase & limits.moon_position(np.sin(np.radians(ephemeris.moon_alt_deg)))


def check_forecast(forecast_open: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray:
    if forecast_open is None:
        return np.ones(shape, dtype=bool)
    is_open = np.asarray(forecast_open)
    if is_open.shape != shape or is_open.dtype != bool:
        raise InputError(f"forecast_open must be a bool array of shape {shape}",
                         source="forecast_open", value=f"{is_open.dtype}{list(is_open.shape)}")
    return is_open
