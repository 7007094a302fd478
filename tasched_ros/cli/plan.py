"""tasched-plan: one horizon -> a global plan (JSON/CSV) and its statistics."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from ..core.inputs.plan_io import write_plan
from ..core.sim.simulator import Simulator
from ..core.survey.ledger import Ledger
from .common import config_arguments, guarded, load_config, print_table


@guarded
def main(argv: list[str] | None = None) -> int:
    """Plan one horizon offline and write plan.json, plan.csv and stats.json."""
    parser = argparse.ArgumentParser(prog="tasched-plan", description=main.__doc__)
    config_arguments(parser)
    parser.add_argument("--day", type=int, default=0, help="horizon index from horizon.start")
    parser.add_argument("--ledger", default=":memory:",
                        help="observation ledger giving the survey history (default: none)")
    parser.add_argument("--out", type=Path, default=Path("plan"), help="output folder")
    parser.add_argument("--export-model", type=Path, metavar="DIR",
                        help="also write the horizon's PuLP model to DIR/plan-day<N>.mps "
                             "(.lp with --set milp.export=lp)")
    args = parser.parse_args(argv)
    config = load_config(args)
    if args.export_model:
        config = replace(config, milp=replace(
            config.milp, export_dir=str(args.export_model),
            export=config.milp.export if config.milp.export != "none" else "mps"))
    with Ledger(args.ledger) as ledger:
        sim = Simulator(config, ledger)
        horizon = config.horizon_at(args.day)
        planned = sim.planner.plan(horizon, ledger.history(sim.fields.ids, until=horizon.start),
                                   plan_id=f"plan-day{args.day}")
    paths = write_plan(planned.plan, args.out)
    s = planned.plan.stats
    print_table([{
        "sites": str(s.n_sites), "fields": str(s.n_fields), "candidates": str(s.n_candidates),
        "assigned": str(s.n_assigned), "status": s.status.name, "solver": s.solver,
        "objective": f"{s.objective:.3f}", "bound": f"{s.best_bound:.3f}", "gap": f"{s.gap:.2e}",
        "visibility s": f"{s.visibility_s:.2f}", "build s": f"{s.build_s:.2f}",
        "solve s": f"{s.solve_s:.2f}"}])
    print("wrote " + ", ".join(map(str, paths)))
    if config.milp.export != "none":
        print(f"model: {Path(config.milp.export_dir or 'models')}/plan-day{args.day}."
              f"{config.milp.export}")
    return 0
