"""The warm start of a re-plan, measured: CBC from nothing vs CBC from the current plan.

The shipped config's day (20 sites x 1000 fields, real visibility) is planned; 4 h into it one
site closes (``--closed``, default ALMA) and the rest of the horizon is the re-plan's model, as
the global scheduler builds it (:func:`replan_capacity` with the site at 0). Each run solves
that model with PuLP's CBC (``lp_fast_path: false``) three ways, to proof (``--time-limit``)
and to a short deadline (``--deadline``, as ``replan.deadline_s``):

* cold: no initial values;
* warm, current plan: every column's initial value from the current plan made feasible and
  filled (:func:`solvers.from_start`), the re-plan's warm start;
* warm, flow: from the flow relaxation's plan (or its rounding), the MILP's start without one.

and then times the re-plan as the node runs it (:func:`solvers.solve` with the default fast
path), without and with the current plan. Medians of ``--repeats`` runs; wall seconds include
building the PuLP model in the solver's child process. With ``--revisit g`` the model has
revisit windows (the flow is then only a bound). Usage:
``.venv/bin/python bench/bench_replan.py [--repeats 3] [--time-limit 60] [--revisit 0]``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT)]

import numpy as np  # noqa: E402

from tasched_ros.core.config import load_run_config  # noqa: E402
from tasched_ros.core.loop.replan import replan_capacity, replan_horizon  # noqa: E402
from tasched_ros.core.loop.survey_loop import SurveyLoop  # noqa: E402
from tasched_ros.core.planning import pulp_backend, solvers  # noqa: E402
from tasched_ros.core.planning.global_plan import align_history, start_vector  # noqa: E402
from tasched_ros.core.planning.milp import build_model  # noqa: E402
from tasched_ros.core.survey.ledger import Ledger  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--time-limit", type=float, default=60.0, help="milp.time_limit_s")
    parser.add_argument("--revisit", type=int, default=0, help="milp.min_revisit_blocks")
    parser.add_argument("--deadline", type=float, default=10.0,
                        help="the short deadline of the second table")
    parser.add_argument("--no-proof", dest="proof", action="store_false",
                        help="skip the first table (CBC to proof, minutes at 20 x 1000)")
    parser.add_argument("--closed", default="alma", help="the site that closes")
    parser.add_argument("--at-h", type=float, default=4.0, help="hours into the horizon")
    parser.add_argument("--set", action="append", default=[], help="section.key=value")
    args = parser.parse_args()
    cfg = load_run_config(None, [f"milp.time_limit_s={args.time_limit}",
                                 f"milp.min_revisit_blocks={args.revisit}", *args.set])
    with Ledger(":memory:") as ledger:
        loop = SurveyLoop(cfg, ledger)
        t0 = time.perf_counter()
        first = loop.plan(0)
        print(f"{len(loop.sites)} sites x {len(loop.fields)} fields: the day planned in "
              f"{time.perf_counter() - t0:.1f} s ({first.plan.stats.solver}, "
              f"{first.plan.stats.n_assigned} blocks)")
        horizon = first.plan.horizon
        sub = replan_horizon(horizon, horizon.start + args.at_h * 3600.0)
        in_service = {s.name: 0 for s in loop.sites if s.name == args.closed}
        capacity = replan_capacity(loop.sites, in_service, sub)
        _, vis = loop.planner.sky(sub, None)
        history = align_history(ledger.history(loop.fields.ids, until=sub.start),
                                loop.fields.ids)
        model = build_model(vis, loop.fields.priority, history.weight, history, capacity,
                            np.ones(len(loop.fields), np.int64), cfg.milp)
        start = start_vector(model, first.plan.blocks, sub)
        flow = solvers.network_relaxation(model)
        current = solvers.from_start(model, start, flow.best_bound, cfg.milp.mip_gap)
        exact = not model.needs_branching or solvers.feasible(model, flow.y)
        flow_warm = flow if exact else solvers.round_flow(model, flow, cfg.milp.mip_gap,
                                                          time.monotonic() + args.time_limit)
        print(f"re-plan from {args.at_h:g} h, {args.closed} closed: {sub.n_blocks} blocks, "
              f"{model.n_y} candidates, {model.n_constraints} rows; flow bound "
              f"{flow.best_bound:.3f}; current plan {current.objective:.3f} "
              f"({current.detail}); flow start {flow_warm.objective:.3f}")
        milp = replace(cfg.milp, lp_fast_path=False)
        starts = {"cold": None, "warm, current plan": model.complete(current.y),
                  "warm, flow": model.complete(flow_warm.y)}
        print(f"\n| CBC start | wall s (median of {args.repeats}) | runs s | objective | proven "
              f"| vs bound |\n|---|---|---|---|---|---|")
        for name, warm in starts.items() if args.proof else ():
            runs, answer = [], None
            for _ in range(args.repeats):
                t = time.monotonic()
                answer = pulp_backend.solve(model, milp, t + args.time_limit, warm)
                runs.append(time.monotonic() - t)
            objective = model.objective(answer.y) if answer.y is not None else float("nan")
            print(f"| {name} | {statistics.median(runs):.1f} | "
                  f"{', '.join(f'{r:.1f}' for r in runs)} | {objective:.3f} | {answer.proven} "
                  f"| {solvers.relative_gap(objective, flow.best_bound):.1e} |", flush=True)
        print(f"\n| CBC start, {args.deadline:g} s deadline (replan.deadline_s) | objectives "
              f"of {args.repeats} runs | vs bound (median) | status |\n|---|---|---|---|")
        short = replace(milp, time_limit_s=args.deadline)
        for name, warm in starts.items():
            values, proven = [], []
            for _ in range(args.repeats):
                answer = pulp_backend.solve(model, short, time.monotonic() + args.deadline, warm)
                values.append(model.objective(answer.y) if answer.y is not None else math.nan)
                proven.append("proven" if answer.proven else (
                    "incumbent" if answer.y is not None else answer.detail or "no answer"))
            median = statistics.median(values)
            print(f"| {name} | {', '.join(f'{v:.3f}' for v in values)} | "
                  f"{solvers.relative_gap(median, flow.best_bound):.1e} | "
                  f"{', '.join(proven)} |", flush=True)
        print(f"\n| the node's re-plan solve (fast path {cfg.milp.lp_fast_path}) | wall s "
              f"(median of {args.repeats}) | solver | status | objective | gap |\n"
              "|---|---|---|---|---|---|")
        for name, warm in (("without the current plan", None), ("from the current plan", start)):
            runs = []
            for _ in range(args.repeats):
                t = time.monotonic()
                result = solvers.solve(model, cfg.milp, start=warm)
                runs.append(time.monotonic() - t)
            print(f"| {name} | {statistics.median(runs):.2f} | {result.solver} | "
                  f"{result.status.name} | {result.objective:.3f} | {result.gap:.1e} |",
                  flush=True)


if __name__ == "__main__":
    main()
