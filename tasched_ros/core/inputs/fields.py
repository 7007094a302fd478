"""Field catalogs: the shipped CSV sets and the reference implementation's text tables."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..model import FieldCatalog, Site
from .paths import config_dir
from .sites import parse_site

CSV_COLUMNS = ("id", "ra_deg", "dec_deg", "priority")
SURVEYPLAN_COLUMNS = ("obs_id", "RA", "DEC", "filter", "user_prior", "obs_time", "total_time")
RESOURCE_COLUMNS = ("res_id", "res_name", "RA", "DEC", "elevation")


def load_fields(path: str | Path) -> FieldCatalog:
    """A catalog from ``id,ra_deg,dec_deg,priority`` CSV or a refimpl ``surveyplan`` table."""
    source = str(path)
    lines = read_lines(path)
    first_line, header_text = lines[0]
    comma = "," in header_text
    header = tuple(cells(header_text, comma))
    if comma:
        order = match_header(header, CSV_COLUMNS, source, first_line)
    else:
        order = match_header(header, SURVEYPLAN_COLUMNS, source, first_line)
        order = {"id": order["obs_id"], "ra_deg": order["RA"], "dec_deg": order["DEC"],
                 "priority": order["user_prior"]}
    if len(lines) < 2:
        raise InputError("no fields", source=source)
    ids, ra, dec, priority = [], [], [], []
    for line, text in lines[1:]:
        r = split_row(text, comma, len(header), source, line)
        ids.append(parse_int(r[order["id"]], source, line, "id"))
        for column, values in (("ra_deg", ra), ("dec_deg", dec), ("priority", priority)):
            values.append(parse_float(r[order[column]], source, line, column))
    ids = np.array(ids, np.int64)
    ra, dec, priority = np.array(ra), np.array(dec), np.array(priority)
    check_range(ra, (ra >= 0) & (ra < 360), "RA outside [0, 360)", source, lines)
    check_range(dec, np.abs(dec) <= 90, "Dec outside [-90, 90]", source, lines)
    check_range(priority, priority >= 0, "negative priority", source, lines)
    _, first, counts = np.unique(ids, return_index=True, return_counts=True)
    if (counts > 1).any():
        dup = int(ids[first[counts > 1][0]])
        line = lines[1 + int(np.flatnonzero(ids == dup)[1])][0]
        raise InputError(f"duplicate field id {dup}", source=source, row=line, value=dup)
    return FieldCatalog(ids, ra, dec, priority)


def field_set(n: int) -> FieldCatalog:
    """The shipped set of ``n`` fields (see ``scripts/make_field_sets.py``)."""
    path = config_dir() / "fields" / f"fields_{n}.csv"
    if not path.is_file():
        shipped = sorted(p.stem for p in (config_dir() / "fields").glob("fields_*.csv"))
        raise InputError(f"no shipped field set of {n}; shipped: {', '.join(shipped)}",
                         source=str(path), value=n)
    return load_fields(path)


def load_refimpl_resources(path: str | Path) -> tuple[Site, ...]:
    """Sites of a refimpl ``resources`` table (RA/DEC there are lon/lat), one telescope each."""
    source = str(path)
    lines = read_lines(path)
    order = match_header(tuple(lines[0][1].split()), RESOURCE_COLUMNS, source, lines[0][0])
    sites = []
    for line, text in lines[1:]:
        r = split_row(text, False, len(RESOURCE_COLUMNS), source, line)
        entry = {"name": r[order["res_name"]], "label": r[order["res_name"]],
                 "lon_deg": parse_float(r[order["RA"]], source, line, "RA"),
                 "lat_deg": parse_float(r[order["DEC"]], source, line, "DEC"),
                 "height_m": parse_float(r[order["elevation"]], source, line, "elevation"),
                 "telescopes": 1}
        sites.append(parse_site(entry, source, line, 1, {}))
    names = [s.name for s in sites]
    for i, name in enumerate(names):
        if name in names[:i]:
            raise InputError(f"duplicate site name {name!r}", source=source, row=lines[1 + i][0],
                             value=name)
    return tuple(sites)


def read_lines(path: str | Path) -> list[tuple[int, str]]:
    """Non-blank lines with their 1-based line numbers; the first is the header."""
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", source=str(path)) from exc
    lines = [(i + 1, t) for i, t in enumerate(text.splitlines()) if t.strip()]
    if not lines:
        raise InputError("empty file", source=str(path))
    return lines


def match_header(header: tuple[str, ...], expected: tuple[str, ...], source: str,
                 line: int) -> dict[str, int]:
    """Column positions by name; any order, but exactly the expected names."""
    unknown = [c for c in header if c not in expected]
    missing = [c for c in expected if c not in header]
    if unknown or missing or len(set(header)) != len(header):
        what = (f"unknown column {unknown[0]!r}" if unknown else
                f"missing column {missing[0]!r}" if missing else "repeated column")
        raise InputError(f"{what}; expected columns {' '.join(expected)}", source=source,
                         row=line, value=" ".join(header))
    return {name: header.index(name) for name in expected}


def split_row(text: str, comma: bool, width: int, source: str, line: int) -> list[str]:
    row = cells(text, comma)
    if len(row) != width:
        raise InputError(f"expected {width} columns, got {len(row)}", source=source, row=line,
                         value=text)
    return row


def cells(text: str, comma: bool) -> list[str]:
    return [c.strip() for c in text.split(",")] if comma else text.split()


def parse_float(cell: str, source: str, line: int, column: str) -> float:
    try:
        value = float(cell)
    except ValueError:
        raise InputError(f"{column}: not a number: {cell!r}", source=source, row=line,
                         value=cell) from None
    if not math.isfinite(value):
        raise InputError(f"{column}: not finite: {cell!r}", source=source, row=line, value=cell)
    return value


def parse_int(cell: str, source: str, line: int, column: str) -> int:
    try:
        return int(cell)
    except ValueError:
        raise InputError(f"{column}: not an integer: {cell!r}", source=source, row=line,
                         value=cell) from None


def check_range(values: np.ndarray, ok: np.ndarray, message: str, source: str,
                lines: list[tuple[int, str]]) -> None:
    bad = np.flatnonzero(~ok)
    if bad.size:
        i = int(bad[0])
        raise InputError(f"{message}: {float(values[i])!r}", source=source, row=lines[1 + i][0],
                         value=float(values[i]))
