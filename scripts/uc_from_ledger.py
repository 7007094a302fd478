#!/usr/bin/env python3
"""The paper's cadence uniformity (UC) recomputed straight from a run's ledger, as JSON.

Section 5.2 of the paper: "the time interval between the start of each scheduled observation
and the end of the previous observation is calculated for each field, and the standard
deviation is calculated". Read with ``sqlite3`` from ``RUN_DIR/ledger.sqlite`` (or a ledger
file given directly), nothing of tasched_ros imported, so it checks the project's metric:

* observations: COMPLETED with ``quality_ok`` (the "good" ones docs/metrics.md counts in every
  metric; ``--any-quality`` takes poor COMPLETED ones too), over every horizon in the ledger;
* per field, ordered by start (then end): interval_i = start_i - end_{i-1}, in minutes;
* ``uc_min``: population std (ddof 0) of all intervals pooled over fields, with
  ``n_intervals``; ``uc_field_mean_std_min``: population std over the ``n_fields_with_intervals``
  fields that have an interval of each field's mean interval. Either is ``null`` below two
  values: one number has no spread.

Usage: uc_from_ledger.py RUN_DIR_OR_LEDGER [--any-quality]
"""

from __future__ import annotations

import argparse
import json
import sqlite3
import sys
from pathlib import Path

import numpy as np

COMPLETED = 0


def read_visits(ledger: Path, any_quality: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(field_id, start, end) of the counted observations, ordered by field, start, end."""
    if not ledger.is_file():
        raise FileNotFoundError("no such file")
    quality = "" if any_quality else " AND quality_ok != 0"
    db = sqlite3.connect(f"file:{ledger}?mode=ro", uri=True)
    try:
        rows = db.execute('SELECT field_id, start, "end" FROM observations '
                          f"WHERE outcome = ?{quality} ORDER BY field_id, start, \"end\"",
                          (COMPLETED,)).fetchall()
    finally:
        db.close()
    data = np.array(rows, dtype=np.float64).reshape(-1, 3)
    return data[:, 0].astype(np.int64), data[:, 1], data[:, 2]


def spread(values: np.ndarray) -> float | None:
    return float(np.std(values)) if values.size >= 2 else None


def cadence(field_id: np.ndarray, start: np.ndarray, end: np.ndarray) -> dict:
    """UC figures of visits sorted by (field, start, end)."""
    same = field_id[1:] == field_id[:-1]
    intervals_min = (start[1:] - end[:-1])[same] / 60.0
    owners = field_id[1:][same]
    fields, at = np.unique(owners, return_inverse=True)
    means = (np.bincount(at, weights=intervals_min, minlength=fields.size)
             / np.maximum(np.bincount(at, minlength=fields.size), 1))
    return {"uc_min": spread(intervals_min), "n_intervals": int(intervals_min.size),
            "uc_field_mean_std_min": spread(means),
            "n_fields_with_intervals": int(fields.size),
            "n_observations": int(field_id.size),
            "n_fields_observed": int(np.unique(field_id).size)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="run folder (with ledger.sqlite) or ledger file")
    parser.add_argument("--any-quality", action="store_true",
                        help="count poor COMPLETED observations too (default: quality_ok only)")
    args = parser.parse_args(argv)
    ledger = args.run / "ledger.sqlite" if args.run.is_dir() else args.run
    try:
        visits = read_visits(ledger, args.any_quality)
    except (OSError, sqlite3.Error) as exc:
        print(f"error: {ledger}: cannot read the observations: {exc}", file=sys.stderr)
        return 2
    result = cadence(*visits)
    result["selection"] = "COMPLETED" + ("" if args.any_quality else " with quality_ok")
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
