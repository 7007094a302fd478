"""tasched-simulate: D consecutive horizons planned, executed and fed back, offline."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..core.config import with_run_folder
from ..core.errors import InputError
from ..core.inputs.plan_io import stats_dict
from ..core.sim.simulator import Simulator
from ..core.survey.ledger import Ledger
from ..core.survey.summary import write_summary
from .common import (
    config_arguments,
    guarded,
    load_config,
    print_table,
    run_arguments,
    run_folder,
    run_overrides,
    table_legend,
)
from .progress import progress_bar


@guarded
def main(argv: list[str] | None = None) -> int:
    """Simulate consecutive horizons and print the paper's metrics after each (cumulative)."""
    parser = argparse.ArgumentParser(
        prog="tasched-simulate", description=main.__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=table_legend())
    config_arguments(parser)
    run_arguments(parser)
    parser.add_argument("--mtbf-h", type=float, default=None,
                        help="mean hours between failures of each telescope (faults.mtbf_h)")
    parser.add_argument("--out", type=Path, default=None, help="run folder (default runs/<stamp>)")
    parser.add_argument("--no-report", action="store_true", help="skip <run folder>/report/")
    args = parser.parse_args(argv)
    extra = run_overrides(args)
    extra += [f"faults.mtbf_h={args.mtbf_h}"] if args.mtbf_h is not None else []
    config = load_config(args, extra)
    folder = run_folder(args.out)
    if (folder / "ledger.sqlite").exists():
        raise InputError("holds the ledger of an earlier run; choose another --out",
                         source=str(folder), value=str(folder / "ledger.sqlite"))
    config = with_run_folder(config, folder)  # milp.export on: models go to <run>/models
    (folder / "config.json").write_text(json.dumps(config.to_dict(), indent=1))
    entries, rows, stats = [], [], []
    with Ledger(folder / "ledger.sqlite") as ledger:
        sim = Simulator(config, ledger)
        days = config.simulation.days
        print(f"simulating {days} horizon(s): {len(sim.sites)} sites, "
              f"{sum(s.n_telescopes for s in sim.sites)} telescopes, {len(sim.fields)} fields")
        with progress_bar(days, "horizons") as step:
            for outcome in sim.run():
                entries.append(outcome.summary)
                stats.append(stats_dict(outcome.planned.plan.stats))
                # after every horizon, so that an interrupted run keeps what it did
                rows = write_summary(folder, entries)
                (folder / "plan_statistics.json").write_text(json.dumps(stats, indent=1))
                step()
    print_table(rows)
    print(f"run folder: {folder} (ledger.sqlite, summary.json, summary.md, "
          "plan_statistics.json, config.json)")
    if not args.no_report:
        from ..record.report.cli import try_report  # matplotlib: only when reporting

        print(try_report(folder))
    return 0
