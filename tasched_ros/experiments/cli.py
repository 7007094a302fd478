"""``tasched-experiment NAME``: one of the paper's experiments, rerun, beside the paper's numbers.

Writes ``--out`` (default ``runs/experiments/<NAME>-<UTC stamp>/``): ``README.md`` (the table,
the command, notes, machine and versions), ``table.md``, ``results.json`` (ours after every
horizon and the paper's cell), ``environment.json``, and ``runs/<key>/`` -- one run folder per
configuration as ``tasched-simulate`` leaves it (``config.json`` is its exact config), with
``report/index.html`` from ``tasched-report`` unless ``--no-figures``.
"""

from __future__ import annotations

import argparse
import json
import resource
import shlex
import sys
import time
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import asdict
from pathlib import Path

from ..cli.common import config_arguments, guarded
from ..cli.progress import progress_bar
from ..core.errors import InputError
from ..core.survey.summary import markdown_table, no_nan
from . import baselines, timing
from .catalog import BUILDERS, Experiment, experiment
from .environment import environment, environment_markdown
from .graph_runner import GraphRunFailed, run_on_graph
from .runner import RunResult, run_offline
from .tables import comparison_markdown, paper_tables, results_json

NAMES = (*BUILDERS, "timing", "baselines")
#: Experiments that are not a set of simulated nights: what they measure has no graph run.
OFFLINE_ONLY = {"timing": "it times the planner itself, not a night",
                "baselines": "astroplan's schedulers and the greedy baseline are offline only",
                "year": "it samples one horizon a week; the node graph runs consecutive ones"}


def figures(folder: Path) -> str:
    """The run's report through tasched-report; its path, or why there is none."""
    try:
        from ..record.report.cli import write_report
    except ImportError as err:  # the report module is optional to the experiments
        return f"TODO: no figures, tasched-report unavailable ({err})"
    return str(write_report(folder).relative_to(folder.parent.parent))


def run_experiment(exp: Experiment, out: Path, args: argparse.Namespace,
                   tick: Callable[[], None]) -> tuple[str, dict]:
    results: list[RunResult] = []
    reports = {}
    for spec in exp.runs:
        folder = out / "runs" / spec.key
        if args.ros:
            result = run_on_graph(spec, folder, base=args.config, extra=args.overrides,
                                  on_horizon=tick, speed=args.speed)
        else:
            result = run_offline(spec, folder, base=args.config, extra=args.overrides,
                                 on_horizon=tick)
        results.append(result)
        reports[spec.key] = "figures skipped (--no-figures)" if args.no_figures else figures(
            result.folder)
    table = comparison_markdown(exp.name, exp.paper_key, results)
    runs = "\n".join(
        f"- `{r.spec.key}` ({r.spec.label}): `runs/{r.spec.key}/`, {r.spec.days} horizon(s) "
        f"in {r.wall_s:.1f} s; overrides `{' '.join(r.spec.overrides)}`; report: "
        f"{reports[r.spec.key]}" for r in results)
    source = paper_tables().get(exp.paper_key, {}).get("source", "")
    body = (f"Cells read `ours / paper` ({source}); ours are the cumulative metrics after the "
            f"run's last horizon{' (Table 2: after each day)' if exp.name == 'table2' else ''}."
            f"\n\n{table}\n{exp.note + chr(10) * 2 if exp.note else ''}## Runs\n\n{runs}\n")
    return body, {"runs": results_json(results, exp.paper_key)}


def run_timing(args: argparse.Namespace, tick: Callable[[], None]) -> tuple[str, dict]:
    timings = timing.run_timing(args.quick, args.config, args.overrides, tick)
    statements = "\n".join(f"- {s}" for s in paper_tables()["timing"]["statements"])
    body = (f"{markdown_table(timing.timing_rows(timings))}\nThe paper (section 5.3, Gurobi on "
            f"four 2.2 GHz Xeon cores) prints no values for figure 8, only:\n\n{statements}\n")
    return body, {"timings": [t.__dict__ for t in timings]}


def run_baselines(out: Path, args: argparse.Namespace,
                  tick: Callable[[], None]) -> tuple[str, dict]:
    scores = baselines.run_baselines(out / "runs", quick=args.quick, base=args.config,
                                     extra=args.overrides, on_run=lambda _: tick())
    return baselines.baselines_markdown(scores), {"scores": [
        {"inputs": s.inputs, "scheduler": s.scheduler, "wall_s": s.wall_s,
         "fields_observed": s.fields_observed, "violations": s.violations,
         "metrics": no_nan(asdict(s.metrics))} for s in scores]}


def steps(name: str, quick: bool) -> int:
    if name == "timing":
        return len(timing.sizes(quick))
    if name == "baselines":
        inputs = baselines.QUICK_INPUTS if quick else baselines.INPUTS
        return sum(len(names) for *_, names in inputs)
    return experiment(name, quick).n_horizons


def cpu_s() -> float:
    """CPU seconds of this process and its waited-for children (the MILP solver runs there)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(
        resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def run(name: str, out: Path, args: argparse.Namespace) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    env = environment()
    started, cpu0 = time.perf_counter(), cpu_s()
    bar = nullcontext(lambda: None) if args.quiet else progress_bar(steps(name, args.quick), name)
    with bar as tick:
        if name == "timing":
            title = "Figure 8: preprocessing vs scheduling time"
            body, data = run_timing(args, tick)
        elif name == "baselines":
            title = "Baselines on the same inputs"
            body, data = run_baselines(out, args, tick)
        else:
            exp = experiment(name, args.quick)
            title = exp.title
            body, data = run_experiment(exp, out, args, tick)
    wall, cpu = time.perf_counter() - started, cpu_s() - cpu0
    command = " ".join(["tasched-experiment", *map(shlex.quote, args.argv)])
    (out / "table.md").write_text(body)
    (out / "README.md").write_text(
        f"# {title}{' (--quick)' if args.quick else ''}\n\nCommand: `{command}` "
        f"({wall:.0f} s wall, {cpu:.0f} s CPU with its solver children; the wall time "
        f"depends on what else the machine ran)\n\n{body}\n## Machine and versions\n\n"
        f"{environment_markdown(env)}")
    (out / "environment.json").write_text(json.dumps(env, indent=1))
    (out / "results.json").write_text(json.dumps(
        {"experiment": name, "quick": args.quick, "command": command, "wall_s": wall,
         "cpu_s": cpu, **data},
        indent=1, default=float))
    if not args.quiet:
        print(body)
    return out


@guarded
def main(argv: list[str] | None = None) -> int:
    """Rerun one of the paper's experiments, offline or (--ros) through the node graph."""
    parser = argparse.ArgumentParser(
        prog="tasched-experiment", description=main.__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=(
            "experiments: table2 (sites x fields, days 1-10), table3 (altitude 0/30/60), "
            "table4 (lunar scenarios, one month), table5 (north/south-heavy sites), table6 "
            "(low/mid/high declination fields), year (5 x 100 weekly over a year), timing "
            "(figure 8), baselines (ours vs greedy vs astroplan on the same inputs), all "
            "(each of them into OUT/<name>)"))
    parser.add_argument("name", choices=(*NAMES, "all"), metavar="NAME", help=", ".join(NAMES)
                        + ", all")
    parser.add_argument("--quick", action="store_true",
                        help="small inputs (2 sites x 50 fields), 2 horizons: the test suite's")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default runs/experiments/<NAME>-<UTC stamp>)")
    parser.add_argument("--ros", action="store_true",
                        help="run every configuration through the ROS node graph "
                             "(tasched-night, its run folder under runs/) instead of the "
                             "offline simulator; not for " + ", ".join(OFFLINE_ONLY))
    parser.add_argument("--speed", type=float, default=2000.0,
                        help="with --ros: sim seconds per wall second (default 2000)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    parser.add_argument("--no-figures", action="store_true",
                        help="skip tasched-report's figures of each run")
    config_arguments(parser)
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    names = NAMES if args.name == "all" else (args.name,)
    if args.ros:
        offline = [name for name in names if name in OFFLINE_ONLY]
        if offline:
            raise InputError("runs offline only: " + "; ".join(
                f"{name!r}: {OFFLINE_ONLY[name]}" for name in offline), source="--ros",
                value=offline[0])
        if not args.speed > 0:  # also NaN
            raise InputError(f"{args.speed!r}: must be > 0", source="--speed", value=args.speed)
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    out = args.out or Path("runs") / "experiments" / f"{args.name}-{stamp}"
    for name in names:
        try:
            folder = run(name, out / name if args.name == "all" else out, args)
        except GraphRunFailed as err:
            print(f"error: {err}", file=sys.stderr)
            return 1
        if args.quiet:
            print(folder)
    return 0
