#!/usr/bin/env python3
"""Independent constraint audit of a run folder's executed exposures, computed with astropy.

Nothing of tasched_ros is imported: the observations come from ``RUN_DIR/ledger.sqlite``
through ``sqlite3``, the limits from ``RUN_DIR/config.json``, the site coordinates from the site
YAML and the field coordinates from the field CSV the config names (read with yaml/csv), and
the sky from astropy's own ``AltAz`` chain. A bug in the project's ephemeris, visibility mask
or execution therefore cannot hide itself here, as it did from the project's mask-based audit.

Every observation that used telescope time (any outcome but SKIPPED) is sampled at its start,
its end and at most every 30 s in between, and each sample must satisfy:

* ``twilight``: sun altitude <= ``visibility.twilight_deg``;
* ``altitude``: field altitude >= ``visibility.min_altitude_deg``;
* ``airmass``: plane-parallel sec z <= ``visibility.max_airmass`` (when > 0), reported as the
  altitude shortfall below asin(1 / max_airmass);
* ``moon_separation``: field-moon distance >= ``visibility.min_moon_separation_deg`` (when > 0),
  both topocentric in the same AltAz frame (the moon's parallax is ~1 deg);
* ``moon_illumination``: astroplan's illuminated fraction inside
  [``moon_illumination_min``, ``moon_illumination_max``] (excess as a fraction, not deg);
* ``moon_altitude``: ``moon_up`` = up needs moon altitude >= 0, down needs < 0;

plus two bookkeeping checks: ``outside_horizon`` (not inside any planned horizon of the
ledger's ``plans`` table) and ``overlap`` (starts before the previous exposure of the same
telescope ended; excess in seconds). Altitudes are geometric: the core uses no refraction
(ERFA ``atioq`` with zero pressure), so ``AltAz`` gets ``pressure=0`` likewise. A sample counts
as a violation when it is beyond the limit by more than ``--tolerance-arcsec`` (default 1"),
which absorbs astropy-vs-ERFA-chain differences (milliarcseconds) and an exposure trimmed
exactly at a constraint's crossing; the worst excess is reported whatever the tolerance, and
``closest`` is the largest excess of any audited observation (negative: the least margin).

astropy runs offline: no IERS download, the bundled tables (clipped beyond their end), the
builtin solar-system ephemeris. Exit status 0 when nothing is violated, 1 when something is,
2 when the run folder cannot be read.

Usage: audit_exposures.py RUN_DIR [--json] [--tolerance-arcsec 1.0]
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sqlite3
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import astropy.units as u
import numpy as np
import yaml
from astropy.coordinates import (
    AltAz,
    EarthLocation,
    SkyCoord,
    get_body,
    get_sun,
    solar_system_ephemeris,
)
from astropy.coordinates.erfa_astrom import ErfaAstromInterpolator, erfa_astrom
from astropy.time import Time
from astropy.utils import iers

SHIPPED_CONFIG = Path(__file__).resolve().parents[1] / "config"
MAX_STEP_S = 30.0
SKIPPED = 3
OUTCOMES = {0: "COMPLETED", 1: "FAILED", 2: "ABORTED", 3: "SKIPPED"}
N_EXAMPLES = 3
EPS_S = 1e-6  # bookkeeping checks: instants within a microsecond coincide


class AuditInputError(Exception):
    """The run folder cannot be audited; the message names the file and the value."""


@dataclass(frozen=True)
class Limits:
    """The ``visibility`` section of the run config, with the core's defaults."""

    twilight_deg: float = -18.0
    min_altitude_deg: float = 30.0
    max_airmass: float = 0.0
    min_moon_separation_deg: float = 30.0
    moon_illumination_min: float = 0.0
    moon_illumination_max: float = 1.0
    moon_up: str = "any"


@dataclass(frozen=True)
class Exposures:
    """Non-skipped observations of the ledger, one entry per row."""

    task_id: np.ndarray
    field_id: np.ndarray
    site: np.ndarray
    telescope: np.ndarray
    start: np.ndarray
    end: np.ndarray
    outcome: np.ndarray


@dataclass
class Finding:
    """One constraint's violations: per offending observation, its worst excess."""

    limit: str
    unit: str
    rows: list[int] = field(default_factory=list)
    excess: list[float] = field(default_factory=list)
    closest: float | None = None  # largest excess of any observation (< 0: the least margin)

    def add(self, rows: np.ndarray, excess: np.ndarray) -> None:
        self.rows.extend(int(r) for r in rows)
        self.excess.extend(float(e) for e in excess)

    def saw(self, worst: np.ndarray) -> None:
        if worst.size:
            top = float(worst.max())
            self.closest = top if self.closest is None else max(self.closest, top)


# -- inputs ----------------------------------------------------------------------------------

def configure_offline() -> None:
    """Never download IERS tables, accept the bundled ones past their end, builtin ephemeris."""
    iers.conf.auto_download = False
    iers.conf.auto_max_age = None
    iers.conf.iers_degraded_accuracy = "ignore"
    solar_system_ephemeris.set("builtin")


def read_config(run_dir: Path) -> dict:
    path = run_dir / "config.json"
    try:
        config = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise AuditInputError(f"{path}: cannot read the run config: {exc}") from exc
    if not isinstance(config, dict):
        raise AuditInputError(f"{path}: expected a JSON object")
    return config


def limits_of(config: dict) -> Limits:
    section = dict(config.get("visibility") or {})
    if section.pop("astroplan_constraints", None):
        raise AuditInputError("config.json: visibility.astroplan_constraints: astroplan "
                              "constraints this audit does not check (only the limits below)")
    known = Limits.__dataclass_fields__
    unknown = sorted(set(section) - set(known))
    if unknown:
        raise AuditInputError(f"config.json: visibility: unknown key {unknown[0]!r} (a limit "
                              "this audit does not check: teach it before trusting a pass)")
    limits = Limits(**section)
    if limits.moon_up not in ("any", "up", "down"):
        raise AuditInputError(f"config.json: visibility.moon_up: {limits.moon_up!r}")
    return limits


def resolve(spec: str) -> Path:
    """A path as given when it exists, else relative to the shipped ``config/`` folder."""
    path = Path(spec).expanduser()
    return path if path.exists() or path.is_absolute() else SHIPPED_CONFIG / path


def read_sites(config: dict) -> dict[str, tuple[float, float, float]]:
    """(lon, lat, height) of every site of the configured site table, by name."""
    spec = (config.get("inputs") or {}).get("sites", "sites/table1.yaml")
    path = resolve(str(spec))
    try:
        doc = yaml.safe_load(path.read_text())
        rows = doc["sites"]
        return {str(r["name"]): (float(r["lon_deg"]), float(r["lat_deg"]),
                                 float(r.get("height_m", 0.0))) for r in rows}
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise AuditInputError(f"{path}: cannot read the site table: {exc!r}") from exc


def read_fields(config: dict) -> dict[int, tuple[float, float]]:
    """(RA, Dec) of every field of the configured catalog, by id.

    A shipped set size (``"1000"``) or a path: ``id,ra_deg,dec_deg,...`` CSV, or the reference
    implementation's whitespace ``surveyplan`` table (``obs_id RA DEC ...``).
    """
    spec = str((config.get("inputs") or {}).get("fields", "1000"))
    path = SHIPPED_CONFIG / "fields" / f"fields_{spec}.csv" if spec.isdigit() else resolve(spec)
    try:
        lines = [line for line in path.read_text().splitlines() if line.strip()]
        if "," in lines[0]:
            rows = csv.DictReader(lines)
            return {int(r["id"]): (float(r["ra_deg"]), float(r["dec_deg"])) for r in rows}
        header = lines[0].split()
        i, ra, dec = (header.index(c) for c in ("obs_id", "RA", "DEC"))
        cells = [line.split() for line in lines[1:]]
        return {int(c[i]): (float(c[ra]), float(c[dec])) for c in cells}
    except (OSError, IndexError, KeyError, ValueError) as exc:
        raise AuditInputError(f"{path}: cannot read the field catalog: {exc!r}") from exc


def connect(run_dir: Path) -> sqlite3.Connection:
    path = run_dir / "ledger.sqlite"
    if not path.is_file():
        raise AuditInputError(f"{path}: no ledger")
    return sqlite3.connect(f"file:{path}?mode=ro", uri=True)


def read_exposures(db: sqlite3.Connection) -> Exposures:
    rows = db.execute('SELECT task_id, field_id, site, telescope, start, "end", outcome '
                      "FROM observations WHERE outcome != ? ORDER BY site, start, task_id",
                      (SKIPPED,)).fetchall()
    columns = list(zip(*rows)) if rows else [()] * 7
    task, fid, site, tel, start, end, outcome = columns
    return Exposures(np.array(task, dtype=object), np.array(fid, dtype=np.int64),
                     np.array(site, dtype=object), np.array(tel, dtype=object),
                     np.array(start, dtype=np.float64), np.array(end, dtype=np.float64),
                     np.array(outcome, dtype=np.int64))


def read_horizons(db: sqlite3.Connection) -> np.ndarray:
    """[n, 2] (start, end) of every planned horizon."""
    rows = db.execute("SELECT horizon_start, horizon_start + duration_s FROM plans").fetchall()
    return np.array(rows, dtype=np.float64).reshape(-1, 2)


# -- the sky ---------------------------------------------------------------------------------

def samples(start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sample times (start, end, <= 30 s apart between) and the first sample of each row."""
    n = np.maximum(np.ceil((end - start) / MAX_STEP_S).astype(np.int64), 1) + 1
    first = np.concatenate([[0], np.cumsum(n)[:-1]])
    row = np.repeat(np.arange(len(n)), n)
    k = np.arange(row.size) - first[row]
    t = start[row] + (end - start)[row] * k / (n[row] - 1)
    return t, first


def sky_at(site: tuple[float, float, float], t_unix: np.ndarray, ra_deg: np.ndarray,
           dec_deg: np.ndarray) -> dict[str, np.ndarray]:
    """Sun/field/moon altitude, field-moon separation and moon illumination at each sample.

    The geocentric moon (with its distance) transformed to ``AltAz`` is topocentric, parallax
    included (0.3" from ``get_body(location=...)``, at half the cost). Illumination is
    astroplan's ``moon_illumination`` formula, (1 + cos i) / 2 with the phase angle i from the
    geocentric sun-moon elongation, evaluated on the same sun and moon instead of fetching
    both again. ``ErfaAstromInterpolator`` (300 s) shares astropy's star-independent
    astrometry between nearby samples: 0.03" at most here, against exact per-sample ``apco``.
    """
    lon, lat, height = site
    location = EarthLocation.from_geodetic(lon * u.deg, lat * u.deg, height * u.m)
    when = Time(t_unix, format="unix", scale="utc")
    frame = AltAz(obstime=when, location=location, pressure=0.0 * u.hPa)
    with warnings.catch_warnings(), erfa_astrom.set(ErfaAstromInterpolator(300.0 * u.s)):
        warnings.simplefilter("ignore")  # ERFA's "dubious year" past the leap-second table
        sun, moon = get_sun(when), get_body("moon", when)
        elongation = sun.separation(moon).rad
        d_sun, d_moon = sun.distance.to_value(u.m), moon.distance.to_value(u.m)
        phase = np.arctan2(d_sun * np.sin(elongation), d_moon - d_sun * np.cos(elongation))
        moon = moon.transform_to(frame)
        target = SkyCoord(ra=ra_deg * u.deg, dec=dec_deg * u.deg, frame="icrs").transform_to(frame)
        sun_alt = sun.transform_to(frame).alt.deg
    return {"sun_alt": sun_alt, "field_alt": target.alt.deg, "moon_alt": moon.alt.deg,
            "moon_sep": target.separation(moon).deg, "illumination": (1.0 + np.cos(phase)) / 2.0}


def sky_excess(sky: dict[str, np.ndarray], limits: Limits) -> dict[str, np.ndarray]:
    """Per sample and constraint: how far beyond the limit (> 0 violates)."""
    excess = {"twilight": sky["sun_alt"] - limits.twilight_deg,
              "altitude": limits.min_altitude_deg - sky["field_alt"]}
    if limits.max_airmass > 0.0:
        floor = math.degrees(math.asin(min(1.0, 1.0 / limits.max_airmass)))
        excess["airmass"] = floor - sky["field_alt"]
    if limits.min_moon_separation_deg > 0.0:
        excess["moon_separation"] = limits.min_moon_separation_deg - sky["moon_sep"]
    excess["moon_illumination"] = np.maximum(limits.moon_illumination_min - sky["illumination"],
                                             sky["illumination"] - limits.moon_illumination_max)
    if limits.moon_up == "up":
        excess["moon_altitude"] = -sky["moon_alt"]
    elif limits.moon_up == "down":
        excess["moon_altitude"] = sky["moon_alt"]
    return excess


def limit_texts(limits: Limits) -> dict[str, tuple[str, str]]:
    airmass = (f"sec z <= {limits.max_airmass:g}" if limits.max_airmass > 0.0 else "off")
    moon_alt = {"any": "off", "up": "moon alt >= 0", "down": "moon alt < 0"}[limits.moon_up]
    return {
        "twilight": (f"sun alt <= {limits.twilight_deg:g}", "deg"),
        "altitude": (f"field alt >= {limits.min_altitude_deg:g}", "deg"),
        "airmass": (airmass, "deg"),
        "moon_separation": (f"moon sep >= {limits.min_moon_separation_deg:g}"
                            if limits.min_moon_separation_deg > 0.0 else "off", "deg"),
        "moon_illumination": (f"{limits.moon_illumination_min:g} <= illum <= "
                              f"{limits.moon_illumination_max:g}", "frac"),
        "moon_altitude": (moon_alt, "deg"),
        "outside_horizon": ("inside a planned horizon", "s"),
        "overlap": ("one exposure per telescope", "s"),
    }


# -- the audit -------------------------------------------------------------------------------

def audit_sky(exposures: Exposures, sites: dict, fields: dict, limits: Limits,
              findings: dict[str, Finding], tolerance_deg: float) -> int:
    """Add every sky violation to ``findings``; returns the number of samples evaluated."""
    n_samples = 0
    for name in sorted(set(exposures.site)):
        if name not in sites:
            raise AuditInputError(f"ledger: site {name!r} is not in the site table")
        rows = np.flatnonzero(exposures.site == name)
        missing = [int(f) for f in exposures.field_id[rows] if int(f) not in fields]
        if missing:
            raise AuditInputError(f"ledger: field {missing[0]} is not in the field catalog")
        t, first = samples(exposures.start[rows], exposures.end[rows])
        row_of_sample = np.repeat(rows, np.diff(np.append(first, t.size)))
        coords = np.array([fields[int(f)] for f in exposures.field_id[row_of_sample]])
        sky = sky_at(sites[name], t, coords[:, 0], coords[:, 1])
        n_samples += t.size
        for constraint, excess in sky_excess(sky, limits).items():
            worst = np.maximum.reduceat(excess, first)
            findings[constraint].saw(worst)
            bad = worst > (1e-6 if constraint == "moon_illumination" else tolerance_deg)
            findings[constraint].add(rows[bad], worst[bad])
    return n_samples


def audit_bookkeeping(exposures: Exposures, horizons: np.ndarray,
                      findings: dict[str, Finding]) -> None:
    inside = ((exposures.start[:, None] >= horizons[None, :, 0] - EPS_S)
              & (exposures.end[:, None] <= horizons[None, :, 1] + EPS_S)).any(axis=1)
    outside = np.flatnonzero(~inside)
    if horizons.size:
        lo = np.maximum(horizons[:, 0].min() - exposures.start[outside], 0.0)
        hi = np.maximum(exposures.end[outside] - horizons[:, 1].max(), 0.0)
        spill = np.maximum(lo, hi)
    else:
        spill = exposures.end[outside] - exposures.start[outside]
    findings["outside_horizon"].add(outside, spill)
    for name in sorted({f"{s}/{t}" for s, t in zip(exposures.site, exposures.telescope)}):
        site, telescope = name.split("/", 1)
        rows = np.flatnonzero((exposures.site == site) & (exposures.telescope == telescope))
        rows = rows[np.argsort(exposures.start[rows], kind="stable")]
        busy_until = np.maximum.accumulate(exposures.end[rows])[:-1]  # latest end so far
        over = exposures.start[rows[1:]] < busy_until - EPS_S
        findings["overlap"].add(rows[1:][over], (busy_until - exposures.start[rows[1:]])[over])


def run_audit(run_dir: Path, tolerance_arcsec: float) -> dict:
    configure_offline()
    config = read_config(run_dir)
    limits = limits_of(config)
    sites, fields = read_sites(config), read_fields(config)
    db = connect(run_dir)
    try:
        exposures, horizons = read_exposures(db), read_horizons(db)
    except sqlite3.Error as exc:
        raise AuditInputError(f"{run_dir / 'ledger.sqlite'}: {exc}") from exc
    finally:
        db.close()
    texts = limit_texts(limits)
    findings = {name: Finding(*texts[name]) for name in texts}
    n_samples = audit_sky(exposures, sites, fields, limits, findings, tolerance_arcsec / 3600.0)
    audit_bookkeeping(exposures, horizons, findings)
    return report(exposures, findings, n_samples, tolerance_arcsec)


def report(exposures: Exposures, findings: dict[str, Finding], n_samples: int,
           tolerance_arcsec: float) -> dict:
    bad = sorted({r for f in findings.values() for r in f.rows})
    audited = {OUTCOMES[o]: int(n) for o, n in zip(*np.unique(exposures.outcome,
                                                               return_counts=True))}
    violating = {OUTCOMES[o]: int(n) for o, n in zip(*np.unique(exposures.outcome[bad],
                                                                 return_counts=True))}
    constraints = {}
    for name, f in findings.items():
        order = np.argsort(f.excess)[::-1]
        constraints[name] = {
            "limit": f.limit, "unit": f.unit, "count": len(set(f.rows)),
            "worst_excess": max(f.excess) if f.excess else 0.0, "closest": f.closest,
            "examples": [str(exposures.task_id[f.rows[i]]) for i in order[:N_EXAMPLES]],
        }
    return {"audited": len(exposures.start), "audited_by_outcome": audited,
            "samples": n_samples, "max_step_s": MAX_STEP_S, "refraction": False,
            "tolerance_arcsec": tolerance_arcsec, "constraints": constraints,
            "violating_observations": len(bad), "violating_by_outcome": violating}


def print_table(result: dict) -> None:
    print(f"audited {result['audited']} observations {result['audited_by_outcome']} at "
          f"{result['samples']} samples (<= {result['max_step_s']:g} s apart, no refraction, "
          f"tolerance {result['tolerance_arcsec']:g} arcsec)")
    print(f"{'constraint':<18} {'limit':<26} {'count':>6} {'worst excess':>14} "
          f"{'closest':>10}  examples")
    for name, c in result["constraints"].items():
        worst = f"{c['worst_excess']:.4f} {c['unit']}" if c["count"] else "-"
        closest = "-" if c["closest"] is None else f"{c['closest']:.4f}"
        print(f"{name:<18} {c['limit']:<26} {c['count']:>6} {worst:>14} {closest:>10}  "
              f"{' '.join(c['examples'])}")
    print(f"total: {result['violating_observations']} of {result['audited']} observations "
          f"violate a constraint {result['violating_by_outcome']}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, help="run folder with ledger.sqlite, config.json")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("--tolerance-arcsec", type=float, default=1.0,
                        help="excess ignored as numerical noise (default 1 arcsec)")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.tolerance_arcsec) and args.tolerance_arcsec >= 0.0):
        parser.error(f"--tolerance-arcsec must be a finite number >= 0, got "
                     f"{args.tolerance_arcsec}")
    try:
        result = run_audit(args.run_dir, args.tolerance_arcsec)
    except AuditInputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        print_table(result)
    return 1 if result["violating_observations"] else 0


if __name__ == "__main__":
    sys.exit(main())
