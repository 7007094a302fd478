"""Observatory tables: YAML with a ``defaults:`` block, per-site telescope overrides and sets."""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import yaml

from ..errors import InputError
from ..model import Site, Telescope
from . import yaml_text
from .paths import config_dir
from .settings import load_section, setting

NAME = re.compile(r"[a-z][a-z0-9_]*\Z")
SHIPPED = "sites/table1.yaml"


@dataclass(frozen=True)
class TelescopeSpec:
    fov_deg: float = setting(3.0, "field of view diameter (deg)", lo=1e-3, hi=180.0)
    filters: tuple[str, ...] = setting(("g", "r", "i", "z"), "filters the camera carries")
    slew_rate_deg_s: float = setting(2.0, "slew rate (deg/s)", lo=1e-6, hi=100.0)
    readout_s: float = setting(10.0, "readout time per exposure (s)", lo=0.0, hi=3600.0)
    settle_s: float = setting(5.0, "settling time after a slew (s)", lo=0.0, hi=3600.0)
    mtbf_h: float | None = setting(None, "this telescope's mean time between failures (h); "
                                   "unset: the run config's faults.mtbf_h; 0: never fails",
                                   lo=0.0, hi=1e6)
    mttr_h: float | None = setting(None, "this telescope's mean time to repair (h); unset: "
                                   "the run config's faults.mttr_h", lo=1e-3, hi=1e4)


@dataclass(frozen=True)
class SitePlace:
    label: str = setting("", "human-readable name")
    lon_deg: float = setting(0.0, "geodetic longitude, east positive, [-180, 360)",
                             lo=-180.0, hi=360.0)
    lat_deg: float = setting(0.0, "geodetic latitude", lo=-90.0, hi=90.0)
    height_m: float = setting(0.0, "height above the ellipsoid", lo=-500.0, hi=9000.0)


@dataclass(frozen=True)
class SiteDefaults:
    n_telescopes: int = setting(2, "telescopes per site when a site lists none", lo=1, hi=64)


def load_sites(path: str | Path, *, set_name: str | None = None) -> tuple[Site, ...]:
    """Sites of a YAML table, all of them or the named set in the file's ``sets:`` order.

    Read once per version of the file (its modification time and size): every node of a
    process asks for the table, and a supervisor's forked children inherit it; a table edited
    on disk is read again.
    """
    source = str(path)
    try:
        stat = Path(path).stat()
    except OSError as exc:
        raise InputError(f"cannot read site table: {exc}", source=source) from exc
    return _load_sites(source, set_name, stat.st_mtime_ns, stat.st_size)


@lru_cache(maxsize=32)
def _load_sites(source: str, set_name: str | None, mtime_ns: int,
                size: int) -> tuple[Site, ...]:
    """:func:`load_sites` of one version of the file (``mtime_ns``, ``size`` key the cache)."""
    try:
        doc = yaml_text.safe_load(Path(source).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise InputError(f"cannot read site table: {exc}", source=source) from exc
    doc = expect_mapping(doc, source)
    check_keys(doc, {"defaults", "sites", "sets"}, source)
    defaults = expect_mapping(doc.get("defaults") or {}, f"{source}: defaults")
    base = load_section(SiteDefaults, {k: v for k, v in defaults.items() if k != "telescope"},
                        f"{source}: defaults")
    at = f"{source}: defaults.telescope"
    base_telescope = expect_mapping(defaults.get("telescope") or {}, at)
    load_section(TelescopeSpec, base_telescope, at)
    rows = doc.get("sites")
    if not isinstance(rows, list) or not rows:
        raise InputError("needs a non-empty 'sites' list", source=source, value=rows)
    sites: dict[str, Site] = {}
    for row, entry in enumerate(rows):
        site = parse_site(entry, source, row, base.n_telescopes, base_telescope)
        if site.name in sites:
            raise InputError(f"duplicate site name {site.name!r}", source=source, row=row,
                             value=site.name)
        sites[site.name] = site
    if set_name is None:
        return tuple(sites.values())
    return select_set(doc.get("sets") or {}, set_name, sites, source)


def site_set(n: int) -> tuple[Site, ...]:
    """The shipped Table-1 set of ``n`` sites (1, 2, 5, 10 or 20)."""
    return load_sites(config_dir() / SHIPPED, set_name=f"n{n}")


def parse_site(entry: Any, source: str, row: int, n_default: int,
               base_telescope: Mapping[str, Any]) -> Site:
    where = f"{source}: sites[{row}]"
    entry = expect_mapping(entry, where)
    check_keys(entry, {"name", "label", "lon_deg", "lat_deg", "height_m", "telescopes"}, where)
    name = entry.get("name")
    if not isinstance(name, str) or not NAME.match(name):
        raise InputError(f"site name must match [a-z][a-z0-9_]*, got {name!r}", source=source,
                         row=row, value=name)
    where = f"{where} ({name})"
    missing = [k for k in ("lon_deg", "lat_deg", "height_m") if k not in entry]
    if missing:
        raise InputError(f"missing key {missing[0]!r}", source=where, value=missing[0])
    place = load_section(SitePlace, {k: v for k, v in entry.items()
                                     if k not in ("name", "telescopes")}, where)
    if place.lon_deg >= 360.0:
        raise InputError(f"lon_deg {place.lon_deg!r} is outside [-180, 360)", source=where,
                         value=place.lon_deg)
    telescopes = parse_telescopes(entry.get("telescopes", n_default), where, base_telescope)
    return Site(name, place.label or name, place.lon_deg, place.lat_deg, place.height_m,
                telescopes)


def parse_telescopes(spec: Any, where: str, base: Mapping[str, Any]) -> tuple[Telescope, ...]:
    """``telescopes:`` is a count (all default) or a list of overrides of the defaults."""
    if isinstance(spec, bool) or not isinstance(spec, (int, list)):
        raise InputError(f"telescopes must be a count or a list, got {spec!r}", source=where,
                         value=spec)
    entries = [{}] * spec if isinstance(spec, int) else spec
    if not entries:
        raise InputError("a site needs at least one telescope", source=where, value=spec)
    telescopes = []
    for i, entry in enumerate(entries):
        at = f"{where}: telescopes[{i}]"
        entry = dict(expect_mapping(entry, at))
        name = entry.pop("name", f"t{i + 1}")
        if not isinstance(name, str) or not NAME.match(name):
            raise InputError(f"telescope name must match [a-z][a-z0-9_]*, got {name!r}",
                             source=at, value=name)
        values = load_section(TelescopeSpec, {**base, **entry}, at)
        telescopes.append(Telescope(name, **asdict(values)))
    names = [t.name for t in telescopes]
    if len(set(names)) != len(names):
        raise InputError(f"duplicate telescope names {names}", source=where, value=names)
    return tuple(telescopes)


def select_set(sets: Any, set_name: str, sites: Mapping[str, Site],
               source: str) -> tuple[Site, ...]:
    sets = expect_mapping(sets, f"{source}: sets")
    if set_name not in sets:
        raise InputError(f"unknown site set {set_name!r}; sets: {', '.join(map(str, sets))}",
                         source=source, value=set_name)
    names = sets[set_name]
    if not isinstance(names, list) or not names:
        raise InputError(f"set {set_name!r} must be a non-empty list of names",
                         source=f"{source}: sets", value=names)
    unknown = [n for n in names if n not in sites]
    if unknown:
        raise InputError(f"set {set_name!r} names unknown site {unknown[0]!r}",
                         source=f"{source}: sets", value=unknown[0])
    if len(set(names)) != len(names):
        raise InputError(f"set {set_name!r} repeats a site", source=f"{source}: sets", value=names)
    return tuple(sites[n] for n in names)


def expect_mapping(value: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise InputError(f"expected a mapping, got {value!r}", source=where, value=value)
    return value


def check_keys(mapping: Mapping[str, Any], known: set[str], where: str) -> None:
    unknown = sorted(set(map(str, mapping)) - known)
    if unknown:
        raise InputError(f"unknown key {unknown[0]!r}; known keys: {', '.join(sorted(known))}",
                         source=where, value=unknown[0])
