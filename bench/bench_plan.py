#!/usr/bin/env python3
"""The global level end to end: visibility + MILP per (sites, fields), astroplan alongside.

Each case runs in a fresh child process (so peak RSS is the case's own and the sun/moon day
cache starts cold): the visibility the straightforward astroplan way (cases up to 20x1000),
then this project's HorizonPlanner (vectorized visibility, model build, exact min-cost-flow fast
path / CBC). Horizon 2026-03-20T12:00Z (a day after new moon; ``--start`` another), 24 h,
5-min slots, 30-min blocks, 2 telescopes per site, default configs (the planner's quality cut
included, as the shipped config plans; ``--no-quality-cut`` without it), a seeded survey
history (so eq. 3 scores differ between fields).

Per case: CPU seconds of each phase (ephemeris, visibility after it, model build, solve, the
rest of ``plan``: decoding blocks, field scores), the whole plan's CPU and wall seconds (CPU =
user + system of the child, all threads; on a shared machine the wall time also counts the
waits for a core), peak RSS, the Visibility arrays' size and a digest of the plan's blocks
(the same digest before and after a change: the same plan). Beyond the shipped 10000 fields
the catalog is the shipped 10000 plus a seeded Fibonacci lattice; beyond 20 sites, Table-1
sites jittered by +-2 deg.
Prints a markdown table.
Usage: bench_plan.py [--quick] [--big] [--repeats 3] [--case 20x1000 ...] (cases without
astroplan) [--start 2026-04-01T12:00] [--no-quality-cut]
"""

from __future__ import annotations

import argparse
import hashlib
import multiprocessing as mp
import resource
import time

import numpy as np
from astropy.time import Time
from bench_visibility import CASES, HORIZON, astroplan_masks, sites_for

from tasched_ros.core.config import RunConfig
from tasched_ros.core.inputs.fields import field_set
from tasched_ros.core.model import FieldCatalog, FieldHistory, Horizon
from tasched_ros.core.planning import global_plan, horizon_planner
from tasched_ros.core.planning.horizon_planner import HorizonPlanner
from tasched_ros.core.planning.milp import MilpConfig
from tasched_ros.core.sky.visibility import VisibilityConfig

SHIPPED_MAX = 10000
BIG = ((100, 50000, False),)


def history(ids: np.ndarray, horizon: Horizon) -> FieldHistory:
    """A survey a few weeks old: counts, exposure and last visits drawn from a fixed seed."""
    rng = np.random.default_rng(11)
    count = rng.integers(0, 12, ids.size)
    last = np.where(count > 0, horizon.start - rng.uniform(0, 10 * 86400, ids.size), np.nan)
    return FieldHistory(ids.copy(), count, count * 1800.0 * rng.uniform(0.5, 1, ids.size), last)


def fields_for(n: int) -> FieldCatalog:
    """The shipped set of ``n``; beyond it the largest one plus seeded lattice positions."""
    if n <= SHIPPED_MAX:
        return field_set(n)
    base, extra = field_set(SHIPPED_MAX), n - SHIPPED_MAX
    k = np.arange(extra) + 0.5
    dec = np.degrees(np.arcsin(-1.0 + 2.0 * k / extra))
    ra = np.degrees(k * np.pi * (3.0 - np.sqrt(5.0))) % 360.0
    priority = np.random.default_rng(17).integers(1, 4, extra).astype(np.float64)
    return FieldCatalog(np.concatenate([base.ids, 2_000_000 + np.arange(extra)]),
                        np.concatenate([base.ra_deg, ra]), np.concatenate([base.dec_deg, dec]),
                        np.concatenate([base.priority, priority]))


PHASES = ((horizon_planner, "compute_ephemeris"), (horizon_planner, "compute_visibility"),
          (global_plan, "build_model"), (global_plan, "solve"))


def time_phases(spent: dict[str, float]) -> None:
    """Wrap the planner's phase functions where it calls them: CPU seconds into ``spent``."""
    for module, name in PHASES:
        def wrapper(*args, _compute=getattr(module, name), _name=name, **kwargs):
            c0 = time.process_time()
            try:
                return _compute(*args, **kwargs)
            finally:
                spent[_name] = time.process_time() - c0
        setattr(module, name, wrapper)


def case(n_sites: int, n_fields: int, compare: bool, repeats: int, quality_cut: bool,
         horizon: Horizon, out) -> None:
    sites, fields = sites_for(n_sites), fields_for(n_fields)
    spent: dict[str, float] = {}
    time_phases(spent)
    planner = HorizonPlanner(sites, fields, VisibilityConfig(), MilpConfig(),
                             quality_cut=RunConfig().planning_quality if quality_cut else None)
    hist = history(fields.ids, horizon)
    planner.plan(horizon, hist, plan_id="warm") if n_sites * n_fields <= 1000 else None
    runs = []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        plan = planner.plan(horizon, hist, plan_id="bench")
        runs.append((time.perf_counter() - t0, time.process_time() - c0, plan, dict(spent)))
        del plan
    wall, cpu, plan, phases = sorted(runs, key=lambda r: r[1])[len(runs) // 2]
    vis = plan.visibility
    row = {"wall": wall, "cpu": cpu, "phases": phases, "stats": plan.plan.stats,
           "vis_mb": (vis.mask.nbytes + vis.inv_airmass.nbytes) / 2**20,
           "digest": digest(plan.plan.blocks)}
    if compare:
        t0 = time.perf_counter()
        astroplan_masks(sites, fields)
        row["astroplan"] = time.perf_counter() - t0
    row["rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out.send(row)


def digest(blocks) -> str:
    """12 hex digits of the plan's blocks (site, block, field, telescopes, score): equal plans."""
    rows = sorted((b.site, b.block_index, b.field_id, b.n_telescopes, b.score.hex())
                  for b in blocks)
    return hashlib.sha256(repr(rows).encode()).hexdigest()[:12]


def parse_case(text: str) -> tuple[int, int, bool]:
    n_sites, n_fields = (int(x) for x in text.lower().split("x"))
    return n_sites, n_fields, False


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3,
                        help="plans per case up to 20x1000 (median shown); one above")
    parser.add_argument("--quick", action="store_true", help="only the three smallest cases")
    parser.add_argument("--big", action="store_true",
                        help="also 100 sites x 50000 fields (~7 GiB, ~1 CPU minute)")
    parser.add_argument("--case", action="append", type=parse_case, metavar="SITESxFIELDS",
                        help="only these cases (repeatable), without the astroplan comparison")
    parser.add_argument("--no-quality-cut", action="store_true",
                        help="plan without the shipped moon-aware quality cut (its cost)")
    parser.add_argument("--start", metavar="UTC",
                        help="another horizon start (e.g. 2026-04-01T12:00 for a full moon), "
                             "without the astroplan comparison")
    args = parser.parse_args()
    cases = CASES[:3] if args.quick else CASES + (BIG if args.big else ())
    if args.case:
        cases = tuple(args.case)
    horizon = HORIZON
    if args.start:
        horizon = Horizon(Time(args.start, scale="utc").unix)
        cases = tuple((n_sites, n_fields, False) for n_sites, n_fields, _ in cases)
    ctx = mp.get_context("spawn")
    print("| sites | fields | candidates | astroplan vis s | ephemeris s | visibility s "
          "| speed-up | build s | solve s | rest s | total CPU s | total wall s | status | gap "
          "| visibility MiB | peak RSS MiB | plan digest |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---|")
    for n_sites, n_fields, compare in cases:
        recv, send = ctx.Pipe(duplex=False)
        reps = args.repeats if n_sites * n_fields <= 20 * 1000 else 1
        proc = ctx.Process(target=case,
                           args=(n_sites, n_fields, compare, reps, not args.no_quality_cut,
                                 horizon, send))
        proc.start()
        row = recv.recv()
        proc.join()
        s, cpu = row["stats"], row["phases"]
        ap = row.get("astroplan")
        preprocessing = cpu["compute_ephemeris"] + cpu["compute_visibility"]
        rest = row["cpu"] - sum(cpu.values())
        print(f"| {n_sites} | {n_fields} | {s.n_candidates} | "
              + (f"{ap:.2f} | " if ap else "- | ")
              + f"{cpu['compute_ephemeris']:.3f} | {cpu['compute_visibility']:.3f} | "
              + (f"{ap / preprocessing:.0f}x | " if ap else "- | ")
              + f"{cpu['build_model']:.3f} | {cpu['solve']:.3f} | {rest:.3f} | {row['cpu']:.2f} "
              f"| {row['wall']:.2f} | {s.status.name} | {s.gap:.1e} | {row['vis_mb']:.0f} "
              f"| {row['rss_mb']:.0f} | {row['digest']} |", flush=True)
    print(f"(CPU seconds per phase; the median plan by CPU of {args.repeats} up to 20x1000, one "
          "above; astroplan once, wall)")


if __name__ == "__main__":
    main()
