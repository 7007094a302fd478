#!/usr/bin/env python3
"""The global level end to end: visibility + MILP per (sites, fields), astroplan alongside.

Each case runs in a fresh child process (so peak RSS is the case's own): the visibility the
straightforward astroplan way (cases up to 20x1000), then this project's HorizonPlanner
(vectorized visibility, model build, exact min-cost-flow fast path / CBC). Horizon
2026-03-20T12:00Z, 24 h, 5-min slots, 30-min blocks, 2 telescopes per site, default configs,
a seeded survey history (so eq. 3 scores differ between fields). Prints a markdown table.
Usage: bench_plan.py [--quick] [--repeats 3] [--case 20x1000 (that case only, no astroplan)]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import resource
import time

import numpy as np
from bench_visibility import CASES, HORIZON, astroplan_masks, sites_for

from tasched_ros.core.inputs.fields import field_set
from tasched_ros.core.model import FieldHistory
from tasched_ros.core.planning.horizon_planner import HorizonPlanner
from tasched_ros.core.planning.milp import MilpConfig
from tasched_ros.core.sky.visibility import VisibilityConfig


def history(ids: np.ndarray) -> FieldHistory:
    """A survey a few weeks old: counts, exposure and last visits drawn from a fixed seed."""
    rng = np.random.default_rng(11)
    count = rng.integers(0, 12, ids.size)
    last = np.where(count > 0, HORIZON.start - rng.uniform(0, 10 * 86400, ids.size), np.nan)
    return FieldHistory(ids.copy(), count, count * 1800.0 * rng.uniform(0.5, 1, ids.size), last)


def case(n_sites: int, n_fields: int, compare: bool, repeats: int, out) -> None:
    sites, fields = sites_for(n_sites), field_set(n_fields)
    planner = HorizonPlanner(sites, fields, VisibilityConfig(), MilpConfig())
    hist = history(fields.ids)
    planner.plan(HORIZON, hist, plan_id="warm") if n_sites * n_fields <= 1000 else None
    walls, plans = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        plans.append(planner.plan(HORIZON, hist, plan_id="bench"))
        walls.append(time.perf_counter() - t0)
    k = int(np.argsort(walls)[len(walls) // 2])
    row = {"wall": walls[k], "stats": plans[k].plan.stats}
    if compare:
        t0 = time.perf_counter()
        astroplan_masks(sites, fields)
        row["astroplan"] = time.perf_counter() - t0
    row["rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out.send(row)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="only the three smallest cases")
    parser.add_argument("--case", default=None, metavar="SITESxFIELDS",
                        help="only this case, without the astroplan comparison")
    args = parser.parse_args()
    cases = CASES[:3] if args.quick else CASES
    if args.case:
        n_sites, n_fields = (int(x) for x in args.case.lower().split("x"))
        cases = ((n_sites, n_fields, False),)
    ctx = mp.get_context("spawn")
    print("| sites | fields | candidates | astroplan vis s | vis s | speed-up | build s | solve s "
          "| total s | status | gap | peak RSS MiB |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|")
    for n_sites, n_fields, compare in cases:
        recv, send = ctx.Pipe(duplex=False)
        reps = args.repeats if n_sites * n_fields <= 20 * 1000 else 1
        proc = ctx.Process(target=case, args=(n_sites, n_fields, compare, reps, send))
        proc.start()
        row = recv.recv()
        proc.join()
        s = row["stats"]
        ap = row.get("astroplan")
        ratio = f"{ap / s.visibility_s:.0f}x" if ap else "-"
        print(f"| {n_sites} | {n_fields} | {s.n_candidates} | {ap:.2f} | " if ap else
              f"| {n_sites} | {n_fields} | {s.n_candidates} | - | ", end="")
        print(f"{s.visibility_s:.3f} | {ratio} | {s.build_s:.3f} | {s.solve_s:.3f} "
              f"| {row['wall']:.2f} | {s.status.name} | {s.gap:.1e} | {row['rss_mb']:.0f} |",
              flush=True)
    print(f"(median of {args.repeats} plans up to 20x1000, one above; astroplan once)")


if __name__ == "__main__":
    main()
