"""The independent checkers of issue #8: scripts/audit_exposures.py and scripts/uc_from_ledger.py.

Both scripts read only the run folder (sqlite3, yaml, csv, astropy), so they are run here as a
user runs them, in a subprocess. Synthetic ledgers keep the real schema: a tiny simulation
writes the run folder, then rows are deleted and inserted with sqlite3. The ground truth of
the injected edge cases is computed here with astroplan (twilight) and astropy (placing a
field at a chosen altitude), not with the scripts' code.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import astropy.units as u
import numpy as np
import pytest
from astroplan import Observer
from astropy.coordinates import ICRS, AltAz, EarthLocation, SkyCoord
from astropy.time import Time
from astropy.utils import iers

ROOT = Path(__file__).resolve().parents[2]
AUDIT = ROOT / "scripts" / "audit_exposures.py"
UC = ROOT / "scripts" / "uc_from_ledger.py"
SIMULATE = Path(sys.executable).parent / "tasched-simulate"
SUBARU = EarthLocation.from_geodetic(-155.48 * u.deg, 19.83 * u.deg, 4139.0 * u.m)
HORIZON_START = Time("2026-03-20T12:00:00", scale="utc")  # the shipped config's first horizon
DEEP_NIGHT = Time("2026-03-21T09:00:00", scale="utc")  # 23:00 HST, sun ~ -60 deg, moon set

iers.conf.auto_download = False


def simulate(out: Path, *args: str) -> None:
    """A run folder from ``tasched-simulate`` (no report: the checkers read the ledger and
    config.json only)."""
    proc = subprocess.run([str(SIMULATE), "--out", str(out), "--no-report", *args],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, f"tasched-simulate failed:\n{proc.stdout}\n{proc.stderr}"


def run_script(script: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True,
                          check=False)


def audit(run: Path) -> tuple[int, dict]:
    proc = run_script(AUDIT, str(run), "--json")
    assert proc.returncode in (0, 1), f"audit refused {run}:\n{proc.stderr}"
    return proc.returncode, json.loads(proc.stdout)


def uc_of(run: Path, *args: str) -> dict:
    proc = run_script(UC, str(run), *args)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    """A real run folder (1 site, 50 fields, 1 day) whose ledger serves as the schema."""
    out = tmp_path_factory.mktemp("tiny") / "run"
    simulate(out, "--days", "1", "--set", "inputs.site_set=n1", "--set", "inputs.fields=50")
    return out


def synthetic_run(template: Path, folder: Path, rows: list[dict],
                  fields: dict[int, tuple[float, float]] | None = None,
                  visibility: dict | None = None) -> Path:
    """A copy of ``template`` whose observations are ``rows`` (other columns as a real row).

    ``fields`` replaces the field catalog (config.json points at a CSV of them), ``visibility``
    overrides limits of the run config.
    """
    run = folder / "run"
    shutil.copytree(template, run)
    config = json.loads((run / "config.json").read_text())
    if fields is not None:
        catalog = folder / "fields.csv"
        with catalog.open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["id", "ra_deg", "dec_deg", "priority"])
            writer.writerows([fid, f"{ra:.8f}", f"{dec:.8f}", 1]
                             for fid, (ra, dec) in fields.items())
        config["inputs"]["fields"] = str(catalog)
    config["visibility"].update(visibility or {})
    (run / "config.json").write_text(json.dumps(config))
    db = sqlite3.connect(run / "ledger.sqlite")
    db.row_factory = sqlite3.Row
    template_row = dict(db.execute("SELECT * FROM observations LIMIT 1").fetchone())
    db.execute("DELETE FROM observations")
    for row in rows:
        values = {**template_row, **row}
        columns = ", ".join(f'"{c}"' for c in values)
        db.execute(f"INSERT INTO observations ({columns}) VALUES "
                   f"({', '.join('?' * len(values))})", tuple(values.values()))
    db.commit()
    db.close()
    return run


def observation(task: str, field_id: int, start: float, end: float, *, telescope: str = "t1",
                outcome: int = 0, quality_ok: int = 1) -> dict:
    return {"task_id": task, "block_id": task, "field_id": field_id, "site": "subaru",
            "telescope": telescope, "start": start, "end": end, "outcome": outcome,
            "quality_ok": quality_ok}


def icrs_at(alt_deg: float, az_deg: float, when: Time) -> tuple[float, float]:
    """RA/Dec of the direction at (alt, az) seen from Subaru at ``when`` (no refraction)."""
    frame = AltAz(obstime=when, location=SUBARU, pressure=0.0 * u.hPa)
    c = SkyCoord(alt=alt_deg * u.deg, az=az_deg * u.deg, frame=frame).transform_to(ICRS())
    return float(c.ra.deg), float(c.dec.deg)


def twilight_end() -> Time:
    """End of the evening astronomical twilight at Subaru inside the first horizon."""
    return Observer(location=SUBARU).twilight_evening_astronomical(HORIZON_START, which="next",
                                                                   n_grid_points=1000)


# -- (a) the audit: an injected edge violation is caught, a clean ledger passes ---------------

@pytest.fixture(scope="module")
def sky_cases():
    """Fields and observations: two clean, one 2 min into twilight, one at 29 deg altitude."""
    dark = twilight_end()
    t_dark, t_deep = dark.unix, DEEP_NIGHT.unix
    fields = {1: icrs_at(89.0, 0.0, DEEP_NIGHT + 15 * u.min),
              2: icrs_at(88.0, 0.0, dark + 5 * u.min),
              3: icrs_at(29.0, 0.0, DEEP_NIGHT + 2 * u.hour)}
    clean = [observation("clean/zenith", 1, t_deep, t_deep + 1800.0),
             observation("clean/after-twilight", 2, t_dark + 60.0, t_dark + 660.0,
                         telescope="t2")]
    edge = [observation("bad/twilight", 2, t_dark - 120.0, t_dark + 480.0),
            observation("bad/29deg", 3, t_deep + 7170.0, t_deep + 7230.0)]
    return fields, clean, edge


def test_audit_passes_a_clean_ledger(tiny_run, sky_cases, tmp_path):
    fields, clean, _ = sky_cases
    code, result = audit(synthetic_run(tiny_run, tmp_path, clean, fields))
    assert code == 0, result
    assert result["audited"] == 2 and result["violating_observations"] == 0
    assert all(c["count"] == 0 for c in result["constraints"].values())
    # one exposure starts a minute after twilight: its margin, ~0.2 deg, is the least
    assert -0.4 < result["constraints"]["twilight"]["closest"] < -0.1


def test_audit_catches_injected_edge_violations(tiny_run, sky_cases, tmp_path):
    fields, clean, edge = sky_cases
    code, result = audit(synthetic_run(tiny_run, tmp_path, clean + edge, fields))
    assert code == 1
    constraints = result["constraints"]
    assert constraints["twilight"]["count"] == 1
    assert constraints["twilight"]["examples"] == ["bad/twilight"]
    # the sun sinks ~0.22 deg/min at 20 deg latitude in March: 2 minutes is ~0.4-0.5 deg
    assert 0.25 < constraints["twilight"]["worst_excess"] < 0.7
    assert constraints["altitude"]["count"] == 1
    assert constraints["altitude"]["examples"] == ["bad/29deg"]
    assert constraints["altitude"]["worst_excess"] == pytest.approx(1.0, abs=0.02)
    assert result["violating_observations"] == 2
    assert sum(c["count"] for c in constraints.values()) == 2


def test_audit_reads_the_moon_window_and_overlaps(tiny_run, sky_cases, tmp_path):
    """The run config's limits are the ones audited; two exposures of one telescope overlap."""
    fields, clean, _ = sky_cases
    t = clean[0]["start"]
    rows = [*clean, observation("overlapping", 1, t + 1700.0, t + 1900.0)]
    run = synthetic_run(tiny_run, tmp_path, rows, fields,
                        visibility={"moon_illumination_min": 0.5})  # two days after new moon
    code, result = audit(run)
    assert code == 1
    assert result["constraints"]["moon_illumination"]["count"] == 3
    assert result["constraints"]["overlap"]["count"] == 1
    assert result["constraints"]["overlap"]["examples"] == ["overlapping"]
    assert result["constraints"]["overlap"]["worst_excess"] == pytest.approx(100.0)


def test_audit_refuses_astroplan_constraints_it_does_not_check(tiny_run, sky_cases, tmp_path):
    fields, clean, _ = sky_cases
    entry = {"class": "LocalTimeConstraint", "min": "08:00:00"}
    run = synthetic_run(tiny_run, tmp_path, clean, fields,
                        visibility={"astroplan_constraints": [entry]})
    proc = run_script(AUDIT, str(run))
    assert proc.returncode == 2 and "visibility.astroplan_constraints" in proc.stderr


def test_audit_refuses_a_folder_without_run_config(tmp_path):
    proc = run_script(AUDIT, str(tmp_path))
    assert proc.returncode == 2
    assert str(tmp_path / "config.json") in proc.stderr


# -- (b) UC recomputed from a hand-made ledger ------------------------------------------------

def test_uc_from_ledger_on_known_intervals(tiny_run, tmp_path):
    t0 = HORIZON_START.unix
    minute = 60.0
    rows = [  # inserted out of order; field 1 crosses into the second horizon
        observation("f1/c", 1, t0 + 1500 * minute, t0 + 1510 * minute),
        observation("f1/a", 1, t0, t0 + 10 * minute),
        observation("f1/b", 1, t0 + 70 * minute, t0 + 80 * minute),
        observation("f2/b", 2, t0 + 35 * minute, t0 + 45 * minute),
        observation("f2/a", 2, t0, t0 + 5 * minute),
        observation("f2/failed", 2, t0 + 10 * minute, t0 + 12 * minute, outcome=1),
        observation("f2/skipped", 2, t0 + 13 * minute, t0 + 14 * minute, outcome=3),
        observation("f2/poor", 2, t0 + 20 * minute, t0 + 25 * minute, quality_ok=0),
        observation("f3/once", 3, t0 + 100 * minute, t0 + 110 * minute),
    ]
    run = synthetic_run(tiny_run, tmp_path, rows)
    good = uc_of(run)
    assert good["n_intervals"] == 3 and good["n_fields_with_intervals"] == 2
    assert good["uc_min"] == pytest.approx(float(np.std([60.0, 1420.0, 30.0])), abs=1e-9)
    assert good["uc_field_mean_std_min"] == pytest.approx(float(np.std([740.0, 30.0])))
    assert good["n_observations"] == 6 and good["n_fields_observed"] == 3
    poor_too = uc_of(run / "ledger.sqlite", "--any-quality")
    assert poor_too["n_intervals"] == 4
    assert poor_too["uc_min"] == pytest.approx(float(np.std([60.0, 1420.0, 15.0, 10.0])))
    assert poor_too["uc_field_mean_std_min"] == pytest.approx(float(np.std([740.0, 12.5])))


def test_uc_from_ledger_is_null_below_two_intervals(tiny_run, tmp_path):
    t0 = HORIZON_START.unix
    rows = [observation("a", 1, t0, t0 + 600.0), observation("b", 1, t0 + 1200.0, t0 + 1800.0)]
    result = uc_of(synthetic_run(tiny_run, tmp_path, rows))
    assert result["n_intervals"] == 1
    assert result["uc_min"] is None and result["uc_field_mean_std_min"] is None


# -- (c) end to end: a real run has no violation, and its UC is the ledger's --------------------

def test_simulated_run_is_exact_and_its_uc_is_the_ledgers(tmp_path):
    run = tmp_path / "run"
    simulate(run, "--days", "2", "--set", "inputs.site_set=n5", "--set", "inputs.fields=200")
    code, result = audit(run)
    offending = {k: (c["count"], c["worst_excess"], c["examples"])
                 for k, c in result["constraints"].items() if c["count"]}
    assert result["audited"] > 0
    assert code == 0 and result["violating_observations"] == 0, offending
    summary = run / "summary.json"
    assert summary.is_file(), "tasched-simulate left no summary.json"
    metrics = json.loads(summary.read_text())["days"][-1]["metrics"]
    expected = uc_of(run)
    assert metrics["n_uc_intervals"] == expected["n_intervals"]
    assert math.isclose(metrics["uc_min"], expected["uc_min"], rel_tol=0.0, abs_tol=1e-6)
