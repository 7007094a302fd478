"""astroplan constraint classes named in a run config: ``visibility.astroplan_constraints``.

The paper lets users supplement and customise the constraint variables. An entry names an
astroplan constraint class and its arguments, e.g. ``{class: MoonSeparationConstraint, min:
40}`` or ``{class: LocalTimeConstraint, min: "22:00", max: "04:00"}``. Entries the core
already vectorises (:meth:`ConstraintEntry.core_limits`) fold into its own exact whole-slot
limits (:mod:`.constraints`), so planning, execution and the violation audit all hold them;
every other entry is evaluated by astroplan itself (:func:`astroplan_mask`) at the slot grid's
instants -- the edges and middle of each slot, as the fast path samples -- and ANDed into the
planning mask: slower (astropy transforms per site, field and instant), and a planning
constraint only (execution and the audit check the core's limits). ``class`` may also be a
dotted path ``package.module.Class`` to a user's own subclass of ``astroplan.Constraint``,
which is given the entry's other keys as keyword arguments, unconverted (numbers, strings,
true/false, null or lists of them).

Arguments of astroplan's own classes are plain numbers (degrees for angles), true/false,
quoted clock times ``"HH:MM[:SS]"`` (:class:`datetime.time`; astroplan 0.10 compares them
with the UTC clock) and ISO instants (:class:`astropy.time.Time`). An unknown class, an unknown
argument or a value astroplan refuses is an :class:`InputError` naming the entry.
"""

from __future__ import annotations

import datetime
import importlib
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError
from ..model import FieldCatalog, Site

DEG, NUMBER, BOOL, CLOCK, INSTANT = "degrees", "number", "true/false", "'HH:MM[:SS]'", "instant"
#: astroplan's constraint classes that take plain arguments, with each argument's kind.
ASTROPLAN_CLASSES: dict[str, dict[str, str]] = {
    "AltitudeConstraint": {"min": DEG, "max": DEG, "boolean_constraint": BOOL},
    "AirmassConstraint": {"max": NUMBER, "min": NUMBER, "boolean_constraint": BOOL},
    "AtNightConstraint": {"max_solar_altitude": DEG, "force_pressure_zero": BOOL},
    "MoonSeparationConstraint": {"min": DEG, "max": DEG},
    "MoonIlluminationConstraint": {"min": NUMBER, "max": NUMBER},
    "SunSeparationConstraint": {"min": DEG, "max": DEG},
    "GalacticLatitudeConstraint": {"min": DEG, "max": DEG},
    "LocalTimeConstraint": {"min": CLOCK, "max": CLOCK},
    "TimeConstraint": {"min": INSTANT, "max": INSTANT},
}
#: Classes that accept neither bound at construction but fail when evaluated without one.
NEEDS_A_BOUND = ("AirmassConstraint", "MoonSeparationConstraint", "MoonIlluminationConstraint",
                 "SunSeparationConstraint", "GalacticLatitudeConstraint")
SCALARS = (bool, int, float, str, type(None))


@dataclass(frozen=True)
class ConstraintEntry:
    """One checked entry: the class name and its arguments as plain (YAML) values."""

    name: str
    args: tuple[tuple[str, Any], ...] = ()

    @classmethod
    def parse(cls, value: Any, where: str) -> ConstraintEntry:
        """A config list element (a mapping with ``class``) checked by building it."""
        if isinstance(value, ConstraintEntry):
            return value
        if not isinstance(value, Mapping) or not isinstance(value.get("class"), str):
            raise InputError("expected a mapping {class: <astroplan constraint>, <arg>: "
                             f"<value>, ...}}, got {value!r}", source=where, value=value)
        name = value["class"]
        given = {str(k): v for k, v in value.items() if k != "class"}
        kinds = ASTROPLAN_CLASSES.get(name)
        if kinds is None and "." not in name:
            raise InputError(f"unknown constraint class {name!r}; astroplan's: "
                             f"{', '.join(ASTROPLAN_CLASSES)}, or a dotted path to your own "
                             "astroplan.Constraint subclass", source=where, value=name)
        if kinds is not None:
            unknown = sorted(set(given) - set(kinds))
            if unknown:
                raise InputError(f"{name} has no argument {unknown[0]!r}; it takes "
                                 f"{', '.join(kinds)}", source=where, value=unknown[0])
            given = {k: _plain_arg(name, k, kinds[k], given[k], where) for k in kinds
                     if k in given}
            if given.get("boolean_constraint") is False:
                raise InputError(f"{name} with boolean_constraint false gives scores, not a "
                                 "mask", source=where, value=False)
            if name in NEEDS_A_BOUND and given.get("min") is None and given.get("max") is None:
                raise InputError(f"{name} needs min or max", source=where, value=name)
        else:
            given = {k: _user_arg(name, k, v, where) for k, v in given.items()}
        entry = cls(name, tuple(given.items()))
        entry.build(where)  # astroplan's own checks (e.g. a LocalTimeConstraint needs a bound)
        return entry

    def to_plain(self) -> dict[str, Any]:
        return {"class": self.name, **{k: _listed(v) for k, v in self.args}}

    def label(self) -> str:
        return f"{self.name}({', '.join(f'{k}={_listed(v)!r}' for k, v in self.args)})"

    def build(self, where: str = "astroplan_constraints") -> Any:
        """The astroplan constraint object."""
        import astroplan

        kinds = ASTROPLAN_CLASSES.get(self.name)
        try:
            if kinds is None:
                klass = _import_class(self.name)
                if not (isinstance(klass, type) and issubclass(klass, astroplan.Constraint)):
                    raise TypeError(f"{self.name} is not an astroplan.Constraint subclass")
                return klass(**{k: _listed(v) for k, v in self.args})
            return getattr(astroplan, self.name)(
                **{k: _astroplan_arg(kinds[k], v) for k, v in self.args})
        except Exception as exc:  # a user's class may raise anything
            raise InputError(f"{self.label()} refused: {exc}", source=where,
                             value=self.label()) from exc

    def core_limits(self) -> dict[str, Any] | None:
        """The core's visibility keys this entry is, or ``None`` (astroplan evaluates it).

        Only where the core's test means exactly astroplan's: an altitude floor, an airmass
        ceiling (astroplan's default ``min=1``: above the horizon), a sun ceiling without
        refraction, a moon-distance floor, and an illumination window with ``min`` (astroplan
        then also wants the moon up). ``max`` bounds of altitude and moon distance, an
        illumination ``max`` alone ("or the moon has set") and every other class go to astroplan.
        """
        a = dict(self.args)
        lo, hi = a.get("min"), a.get("max")
        if self.name == "AltitudeConstraint" and lo is not None and (hi is None or hi >= 90.0):
            return {"min_altitude_deg": lo}
        if self.name == "AirmassConstraint" and hi is not None and a.get("min", 1.0) == 1.0:
            return {"max_airmass": hi} if hi >= 1.0 else None
        if self.name == "AtNightConstraint" and a.get("force_pressure_zero", True):
            sun = a.get("max_solar_altitude")
            return {"twilight_deg": 0.0 if sun is None else sun}
        if self.name == "MoonSeparationConstraint" and lo is not None and (hi is None
                                                                           or hi >= 180.0):
            return {"min_moon_separation_deg": lo}
        if self.name == "MoonIlluminationConstraint" and lo is not None:
            return {"moon_illumination_min": lo,
                    "moon_illumination_max": 1.0 if hi is None else min(hi, 1.0),
                    "moon_up": "up"}
        return None


def astroplan_mask(site: Site, fields: FieldCatalog, entries: tuple[ConstraintEntry, ...],
                   t_unix: np.ndarray) -> np.ndarray:
    """bool[field, instant]: every entry met, by astroplan's own ``__call__`` on the grid."""
    import astropy.units as u
    from astroplan import Observer
    from astropy.coordinates import EarthLocation, SkyCoord
    from astropy.coordinates.errors import NonRotationTransformationWarning
    from astropy.time import Time

    location = EarthLocation.from_geodetic(site.lon_deg * u.deg, site.lat_deg * u.deg,
                                           site.height_m * u.m)
    observer = Observer(location=location, pressure=0 * u.hPa, name=site.name)
    targets = SkyCoord(fields.ra_deg * u.deg, fields.dec_deg * u.deg)
    times = Time(t_unix, format="unix")
    ok = np.ones((len(fields), t_unix.size), dtype=bool)
    with warnings.catch_warnings():  # astroplan's ICRS->GCRS moon separation warns
        warnings.simplefilter("ignore", NonRotationTransformationWarning)
        for entry in entries:
            try:
                met = entry.build()(observer, targets, times=times, grid_times_targets=True)
                ok &= np.broadcast_to(np.asarray(met, dtype=bool), ok.shape)
            except InputError:
                raise
            except Exception as exc:  # a user's class may raise anything
                raise InputError(f"{entry.label()} failed at {site.name}: {exc}",
                                 source="visibility.astroplan_constraints",
                                 value=entry.label()) from exc
    return ok


def _plain_arg(name: str, key: str, kind: str, value: Any, where: str) -> Any:
    """Check one argument of an astroplan class; returns its plain (YAML/JSON) form."""
    def refuse(hint: str = "") -> InputError:
        return InputError(f"{name}.{key} expects {kind}{hint}, got {value!r}", source=where,
                          value=value)

    if value is None:
        return None
    if kind == BOOL:
        if not isinstance(value, bool):
            raise refuse()
        return value
    if kind in (DEG, NUMBER):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise refuse()
        if not math.isfinite(value):
            raise refuse()
        return float(value)
    if kind == CLOCK:
        if isinstance(value, datetime.time):
            return value.isoformat()
        if isinstance(value, int) and not isinstance(value, bool):
            raise refuse(" (quote it: unquoted YAML reads 22:00 as the number 1320)")
        if not isinstance(value, str):
            raise refuse()
        try:
            return datetime.time.fromisoformat(value).isoformat()
        except ValueError:
            raise refuse() from None
    if isinstance(value, datetime.datetime):  # INSTANT: YAML types an unquoted ISO instant
        value = value.isoformat()
    if not isinstance(value, str):
        raise refuse()
    try:
        datetime.datetime.fromisoformat(value.replace("Z", "+00:00"))
    except ValueError:
        raise refuse(" (ISO 8601)") from None
    return value


def _astroplan_arg(kind: str, value: Any) -> Any:
    if value is None:
        return None
    if kind == DEG:
        import astropy.units as u

        return value * u.deg
    if kind == CLOCK:
        return datetime.time.fromisoformat(value)
    if kind == INSTANT:
        from astropy.time import Time

        t = datetime.datetime.fromisoformat(value.replace("Z", "+00:00"))
        return Time(t if t.tzinfo else t.replace(tzinfo=datetime.timezone.utc))
    return value


def _import_class(path: str) -> Any:
    module, _, attr = path.rpartition(".")
    return getattr(importlib.import_module(module), attr)


def _user_arg(name: str, key: str, value: Any, where: str) -> Any:
    """A user's class argument: a scalar, or a list of them as a tuple (stays hashable)."""
    if isinstance(value, SCALARS):
        return value
    if isinstance(value, (list, tuple)) and all(isinstance(v, SCALARS) for v in value):
        return tuple(value)
    raise InputError(f"{name}.{key}: expected a number, string, true/false, null or a list of "
                     f"them, got {value!r}", source=where, value=value)


def _listed(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value
