#!/usr/bin/env python3
"""Visibility: astroplan's straightforward per-site constraints vs compute_visibility.

Prints a markdown table: seconds (median of repeats), peak traced memory, speed-up, and the
mask agreement between the two. Horizon: 2026-03-20T12:00Z, 24 h, 5-minute slots; default
VisibilityConfig (twilight -18, altitude >= 30, moon separation >= 30).
Usage: bench_visibility.py [--repeats 3] [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import time
import tracemalloc
import warnings

import astropy.units as u
import numpy as np
from astroplan import AltitudeConstraint, AtNightConstraint, MoonSeparationConstraint, Observer
from astropy.coordinates import EarthLocation, SkyCoord
from astropy.coordinates.errors import NonRotationTransformationWarning
from astropy.time import Time

from tasched_ros.core.inputs.fields import field_set
from tasched_ros.core.inputs.sites import site_set
from tasched_ros.core.model import Horizon, Site
from tasched_ros.core.sky.visibility import VisibilityConfig, compute_visibility

HORIZON = Horizon(Time("2026-03-20T12:00:00", scale="utc").unix)
CONFIG = VisibilityConfig()
CASES = ((1, 50, True), (5, 100, True), (10, 200, True), (20, 500, True), (20, 1000, True),
         (20, 5000, False), (50, 10000, False))


def sites_for(n: int) -> tuple[Site, ...]:
    """Table-1 sites; beyond 20, copies jittered by a seeded +-2 deg in lon/lat."""
    base = site_set(20)
    if n <= 20:
        return base[:n]
    rng = np.random.default_rng(5)
    extra = [Site(f"{s.name}_{k}", s.label, s.lon_deg + rng.uniform(-2, 2),
                  float(np.clip(s.lat_deg + rng.uniform(-2, 2), -89, 89)), s.height_m,
                  s.telescopes)
             for k, s in ((1 + i // 20, base[i % 20]) for i in range(n - 20))]
    return base + tuple(extra)


def astroplan_masks(sites, fields) -> np.ndarray:
    times = Time(HORIZON.slot_mids(), format="unix")
    targets = SkyCoord(fields.ra_deg * u.deg, fields.dec_deg * u.deg)
    constraints = [AtNightConstraint(max_solar_altitude=CONFIG.twilight_deg * u.deg),
                   AltitudeConstraint(min=CONFIG.min_altitude_deg * u.deg),
                   MoonSeparationConstraint(min=CONFIG.min_moon_separation_deg * u.deg)]
    out = np.empty((len(sites), len(fields), HORIZON.n_slots), dtype=bool)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NonRotationTransformationWarning)
        for i, s in enumerate(sites):
            loc = EarthLocation.from_geodetic(s.lon_deg * u.deg, s.lat_deg * u.deg,
                                              s.height_m * u.m)
            obs = Observer(location=loc, pressure=0 * u.hPa)
            mask = np.ones(out.shape[1:], dtype=bool)
            for c in constraints:
                mask &= np.asarray(c(obs, targets, times=times, grid_times_targets=True))
            out[i] = mask
    return out


def measure(fn, repeats: int):
    seconds = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        seconds.append(time.perf_counter() - t0)
    tracemalloc.start()
    fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return result, statistics.median(seconds), peak / 2**20


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="only the three smallest cases")
    args = parser.parse_args()
    compute_visibility(site_set(1), field_set(50), HORIZON, CONFIG)  # imports, IERS load
    print("| sites | fields | astroplan s | astroplan MiB | ours s | ours MiB | speed-up "
          "| mask agreement |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for n_sites, n_fields, compare in CASES[:3] if args.quick else CASES:
        sites, fields = sites_for(n_sites), field_set(n_fields)
        small = n_sites * n_fields <= 20 * 500
        reps = args.repeats if small else 1
        vis, ours, ours_mb = measure(
            lambda s=sites, f=fields: compute_visibility(s, f, HORIZON, CONFIG), reps)
        if compare:
            ref, theirs, theirs_mb = measure(lambda s=sites, f=fields: astroplan_masks(s, f),
                                             reps if n_sites * n_fields <= 5 * 100 else 1)
            differ = int((ref != vis.mask).sum())
            agree = f"{100 - differ / ref.size * 100:.4f} % ({differ} cells differ)"
            cells = (f"{theirs:.2f} | {theirs_mb:.0f} | {ours:.3f} | {ours_mb:.0f} "
                     f"| {theirs / ours:.0f}x")
        else:
            agree, cells = "-", f"- | - | {ours:.3f} | {ours_mb:.0f} | -"
        print(f"| {n_sites} | {n_fields} | {cells} | {agree} |", flush=True)


if __name__ == "__main__":
    main()
