"""Global MILP scaling on synthetic 24 h masks: build, fast path, CBC, greedy, memory.

Each size runs in its own child process so that peak RSS is that size's. Prints a markdown
table. Usage: ``.venv/bin/python bench/bench_milp.py [--repeats 3] [--cbc-max-fields 200]``.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "test" / "core")]

import numpy as np  # noqa: E402
from synthetic import make_instance  # noqa: E402

from tasched_ros.core.planning import greedy, solvers  # noqa: E402
from tasched_ros.core.planning.global_plan import align_history  # noqa: E402
from tasched_ros.core.planning.milp import MilpConfig, build_model  # noqa: E402

SIZES = [(1, 50), (5, 100), (10, 200), (20, 500), (20, 1000), (20, 5000), (50, 10000)]


def measure(n_sites: int, n_fields: int, repeats: int, with_cbc: bool) -> dict:
    inst = make_instance(n_sites, n_fields, seed=0)
    capacity = np.repeat(np.array([s.n_telescopes for s in inst.sites])[:, None], 48, axis=1)
    history = align_history(inst.history, inst.fields.ids)
    config = MilpConfig(time_limit_s=120.0)
    build_s, solve_s, greedy_s = [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        model = build_model(inst.visibility, inst.fields.priority, history.weight, history,
                            capacity, np.ones(n_fields, np.int64), config)
        t1 = time.perf_counter()
        fast = solvers.solve(model, config)
        t2 = time.perf_counter()
        y_greedy = greedy.plan(model)
        t3 = time.perf_counter()
        build_s.append(t1 - t0)
        solve_s.append(t2 - t1)
        greedy_s.append(t3 - t2)
    row = dict(sites=n_sites, fields=n_fields, candidates=model.n_y,
               variables=model.n_variables, rows=model.n_constraints,
               build_s=statistics.median(build_s), fast_s=statistics.median(solve_s),
               objective=fast.objective, bound=fast.best_bound, gap=fast.gap,
               greedy_ratio=model.objective(y_greedy) / fast.objective,
               greedy_s=statistics.median(greedy_s))
    if with_cbc:
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            solvers.write_mps(model, Path(tmp, "m.mps"))
        t1 = time.perf_counter()
        solvers.to_pulp(model)
        t2 = time.perf_counter()
        mip = solvers.solve(model, replace(config, lp_fast_path=False))
        row.update(mps_s=t1 - t0, pulp_s=t2 - t1, cbc_s=time.perf_counter() - t2,
                   cbc_objective=mip.objective, cbc_gap=mip.gap, cbc_status=mip.status.name)
    row["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3, help="repeats for sizes <= 20x1000")
    parser.add_argument("--cbc-max-fields", type=int, default=200)
    parser.add_argument("--child", nargs=2, type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        s, f = args.child
        repeats = args.repeats if s * f <= 20 * 1000 else 1
        print(json.dumps(measure(s, f, repeats, f <= args.cbc_max_fields)))
        return
    print("| sites x fields | candidates | vars | rows | build s | fast solve s | objective "
          "| bound | gap | greedy/opt | greedy s | CBC MILP s (status, gap) | MPS write s "
          "| PuLP build s | peak MB |")
    print("|" + "---|" * 15)
    for s, f in SIZES:
        out = subprocess.run([sys.executable, __file__, "--child", str(s), str(f),
                              "--repeats", str(args.repeats),
                              "--cbc-max-fields", str(args.cbc_max_fields)],
                             capture_output=True, text=True, check=True).stdout
        r = json.loads(out.strip().splitlines()[-1])
        cbc = (f"{r['cbc_s']:.2f} ({r['cbc_status']}, {r['cbc_gap']:.1e})" if "cbc_s" in r
               else "-")
        mps = f"{r['mps_s']:.2f}" if "mps_s" in r else "-"
        pulp = f"{r['pulp_s']:.2f}" if "pulp_s" in r else "-"
        print(f"| {s} x {f} | {r['candidates']} | {r['variables']} | {r['rows']} "
              f"| {r['build_s']:.3f} | {r['fast_s']:.3f} | {r['objective']:.2f} "
              f"| {r['bound']:.2f} | {r['gap']:.1e} | {r['greedy_ratio']:.3f} "
              f"| {r['greedy_s']:.2f} | {cbc} | {mps} | {pulp} | {r['peak_mb']:.0f} |",
              flush=True)


if __name__ == "__main__":
    main()
