#!/usr/bin/env python3
"""What ``visibility.astroplan_constraints`` costs: compute_visibility with and without entries.

Prints a markdown table: per (sites x fields) wall / CPU seconds of the core alone (defaults),
with an entry that folds into the core (AltitudeConstraint min 45: same path, no astroplan),
with a cheap astroplan-evaluated one (LocalTimeConstraint: clock times only) and with an
expensive one (AltitudeConstraint with a max: astroplan transforms every field at every
instant). Horizon 2026-03-20T12:00Z, 24 h, 5-minute slots (577 instants).
Usage: bench_astroplan_constraints.py [--quick]
"""

from __future__ import annotations

import argparse
import time

from astropy.time import Time

from tasched_ros.core.inputs.fields import field_set
from tasched_ros.core.inputs.settings import load_section
from tasched_ros.core.inputs.sites import site_set
from tasched_ros.core.model import Horizon
from tasched_ros.core.sky.ephemeris import compute_ephemeris
from tasched_ros.core.sky.visibility import VisibilityConfig, compute_visibility

HORIZON = Horizon(Time("2026-03-20T12:00:00", scale="utc").unix)
ENTRIES = {
    "core only": [],
    "+ folded AltitudeConstraint(min=45)": [{"class": "AltitudeConstraint", "min": 45}],
    "+ LocalTimeConstraint (astroplan)": [
        {"class": "LocalTimeConstraint", "min": "06:00", "max": "12:00"}],
    "+ AltitudeConstraint(30..80) (astroplan)": [
        {"class": "AltitudeConstraint", "min": 30, "max": 80}],
}
CASES = ((1, 50), (5, 200), (20, 1000))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the two smaller cases only")
    args = parser.parse_args()
    cases = CASES[:2] if args.quick else CASES
    print("| sites x fields | " + " | ".join(ENTRIES) + " |")
    print("|---" * (len(ENTRIES) + 1) + "|")
    for n_sites, n_fields in cases:
        sites, fields = site_set(n_sites), field_set(n_fields)
        ephemeris = compute_ephemeris(sites, HORIZON)
        cells = []
        for entries in ENTRIES.values():
            config = load_section(VisibilityConfig, {"astroplan_constraints": entries}, "bench")
            t0, c0 = time.perf_counter(), time.process_time()
            compute_visibility(sites, fields, HORIZON, config, ephemeris=ephemeris)
            cells.append(f"{time.perf_counter() - t0:.2f} / {time.process_time() - c0:.2f} s")
        print(f"| {n_sites} x {n_fields} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
