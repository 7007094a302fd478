"""Global MILP on synthetic 24 h masks: the flow fast path beside the PuLP MILP (CBC, HiGHS).

Each size runs in its own child process so that peak RSS is that size's. Two markdown tables:
without revisit windows (the flow is exact; the PuLP solvers run with ``lp_fast_path: false``,
warm-started from the flow) and with ``min_revisit_blocks`` (the flow is a bound; its rounding,
then the warm-started PuLP MILP). Gaps are ``(best bound - objective) / |best bound|``.
Usage: ``.venv/bin/python bench/bench_milp.py [--repeats 3] [--milp-max-fields 1000]
[--time-limit 60] [--revisit 3]``.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "test" / "core")]

import numpy as np  # noqa: E402
from synthetic import make_instance  # noqa: E402

from tasched_ros.core.planning import greedy, pulp_model, solvers  # noqa: E402
from tasched_ros.core.planning.global_plan import align_history  # noqa: E402
from tasched_ros.core.planning.milp import MilpConfig, build_model  # noqa: E402

SIZES = [(1, 50), (5, 100), (10, 200), (20, 500), (20, 1000), (20, 5000), (50, 10000)]
BACKENDS = ("COIN_CMD", "HiGHS")


def timed(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - t0


def milp_columns(model, config: MilpConfig) -> dict:
    row = {}
    for name in BACKENDS:
        mip, seconds = timed(solvers.solve, model, replace(config, solver=name,
                                                           lp_fast_path=False))
        row[name] = dict(s=seconds, objective=mip.objective, gap=mip.gap,
                         status=mip.status.name, solver=mip.solver)
    return row


def measure(n_sites: int, n_fields: int, repeats: int, with_milp: bool, revisit: int,
            time_limit: float) -> dict:
    inst = make_instance(n_sites, n_fields, seed=0)
    capacity = np.repeat(np.array([s.n_telescopes for s in inst.sites])[:, None], 48, axis=1)
    history = align_history(inst.history, inst.fields.ids)
    config = MilpConfig(time_limit_s=time_limit, min_revisit_blocks=revisit)
    build_s, flow_s, greedy_s = [], [], []
    for _ in range(repeats):
        model, seconds = timed(build_model, inst.visibility, inst.fields.priority,
                               history.weight, history, capacity,
                               np.ones(n_fields, np.int64), config)
        build_s.append(seconds)
        flow, seconds = timed(solvers.network_relaxation, model)
        flow_s.append(seconds)
        y_greedy, seconds = timed(greedy.plan, model)
        greedy_s.append(seconds)
    row = dict(sites=n_sites, fields=n_fields, candidates=model.n_y,
               variables=model.n_variables, rows=model.n_constraints,
               build_s=statistics.median(build_s), flow_s=statistics.median(flow_s),
               flow_objective=flow.objective, bound=flow.best_bound, flow_gap=flow.gap,
               greedy_ratio=model.objective(y_greedy) / flow.best_bound,
               greedy_s=statistics.median(greedy_s))
    if revisit >= 2:
        plan, seconds = timed(solvers.solve, model, config)
        row.update(fast_s=seconds, fast_objective=plan.objective, fast_gap=plan.gap,
                   fast_status=plan.status.name, fast_detail=plan.detail)
    if with_milp:
        built, seconds = timed(pulp_model.to_pulp, model)
        row.update(pulp_s=seconds,
                   pulp_flow_diff=built.objective_at(model.complete(flow.y)) - flow.objective)
        row.update(milp_columns(model, config))
    row["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return row


def milp_cell(r: dict, name: str) -> str:
    if name not in r:
        return "-"
    m = r[name]
    kept = "" if m["solver"].startswith(name) else " (warm start kept)"
    return f"{m['s']:.1f} s, {m['objective']:.3f}, {m['gap']:.1e}, {m['status']}{kept}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3, help="repeats for sizes <= 20x1000")
    parser.add_argument("--milp-max-fields", type=int, default=1000,
                        help="largest field count the PuLP solvers run at")
    parser.add_argument("--time-limit", type=float, default=60.0, help="milp.time_limit_s")
    parser.add_argument("--revisit", type=int, default=3,
                        help="min_revisit_blocks of the second table (0 = skip it)")
    parser.add_argument("--max-sites", type=int, default=50)
    parser.add_argument("--child", nargs=3, type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        s, f, g = args.child
        repeats = args.repeats if s * f <= 20 * 1000 else 1
        print(json.dumps(measure(s, f, repeats, f <= args.milp_max_fields, g,
                                 args.time_limit)))
        return
    sizes = [(s, f) for s, f in SIZES if s <= args.max_sites]
    for g in [0] + ([args.revisit] if args.revisit >= 2 else []):
        print(f"\n### min_revisit_blocks = {g}, time_limit_s = {args.time_limit:g}\n")
        fast = "flow s" if g < 2 else "flow + rounding s (objective, gap, status)"
        print(f"| sites x fields | candidates | vars | rows | build s | flow bound s | bound "
              f"| {fast} | greedy/bound | PuLP build s | PuLP - flow objective "
              f"| COIN_CMD MILP (s, objective, gap, status) "
              f"| HiGHS MILP (s, objective, gap, status) | peak MB |")
        print("|" + "---|" * 14)
        for s, f in sizes:
            out = subprocess.run([sys.executable, __file__, "--child", str(s), str(f), str(g),
                                  "--repeats", str(args.repeats),
                                  "--milp-max-fields", str(args.milp_max_fields),
                                  "--time-limit", str(args.time_limit)],
                                 capture_output=True, text=True, check=True).stdout
            r = json.loads(out.strip().splitlines()[-1])
            fast_cell = (f"{r['flow_s']:.2f}" if g < 2 else
                         f"{r['fast_s']:.2f} ({r['fast_objective']:.3f}, {r['fast_gap']:.1e}, "
                         f"{r['fast_status']})")
            pulp_s = f"{r['pulp_s']:.2f}" if "pulp_s" in r else "-"
            diff = f"{r['pulp_flow_diff']:.1e}" if "pulp_flow_diff" in r else "-"
            print(f"| {s} x {f} | {r['candidates']} | {r['variables']} | {r['rows']} "
                  f"| {r['build_s']:.3f} | {r['flow_s']:.3f} | {r['bound']:.3f} | {fast_cell} "
                  f"| {r['greedy_ratio']:.3f} | {pulp_s} | {diff} "
                  f"| {milp_cell(r, 'COIN_CMD')} | {milp_cell(r, 'HiGHS')} "
                  f"| {r['peak_mb']:.0f} |", flush=True)


if __name__ == "__main__":
    main()
