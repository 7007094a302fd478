"""Chaos: nights in which a random process of the graph is SIGKILLed at a random moment.

Each night gets a scenario (``tasched-night --scenario``) with one ``kill`` event: a random
site process (its site scheduler and mock drivers) or the global scheduler, at a random sim
time of the first horizon (seeded: ``--seed`` makes the draw repeatable). The supervisor
restarts the victim. The night passes when nothing is lost or counted twice:

* ``tasched-night`` exits 0 and restarted the victim;
* every result a site stored durably (``<run>/site_results/<site>.sqlite``, what it forwards)
  is in the ledger, and the ledger holds nothing no site stored (each task id once: its key);
* the ledger differs from the offline simulator's run only at the killed site (the work its
  dead process could not do); a killed global scheduler changes nothing;
* no exposure crosses a constraint (the independent audit).

Usage: ``.venv/bin/python bench/chaos_nights.py --nights 10 [--seed S] [--speed X]
[--set k=v ...]``. Prints one row per night and the count that passed.
"""

from __future__ import annotations

import argparse
import random
import tempfile
from pathlib import Path

import yaml
from bench_night import measure, offline_night

from tasched_ros.core.config import load_run_config
from tasched_ros.core.sim.verify import compare
from tasched_ros.core.survey.ledger import Ledger

GLOBAL = "global_scheduler"


def draw_kill(rng: random.Random, sites: list[str], horizon_s: float) -> tuple[str, float]:
    """The victim (a process name of ``tasched-night``) and the sim second it dies."""
    victim = rng.choice([GLOBAL, *(f"site_{s}" for s in sites)])
    return victim, round(rng.uniform(0.05, 0.9) * horizon_s)


def stored_task_ids(run: Path) -> set[str]:
    """Every task id the sites kept in their own result stores."""
    ids: set[str] = set()
    for path in sorted((run / "site_results").glob("*.sqlite")):
        with Ledger(path, read_only=True) as store:
            ids.update(store.observations().task_id.tolist())
    return ids


def check(run: Path, victim: str, overrides: list[str]) -> dict[str, str]:
    """What the chaos criteria found in a finished night's folder."""
    with Ledger(run / "ledger.sqlite", read_only=True) as ledger:
        graph = ledger.observations()
    ledger_ids = set(graph.task_id.tolist())
    stored = stored_task_ids(run)
    offline = offline_night(tuple(overrides))[1].table
    diff = compare(graph, offline)
    site_of = dict(zip(offline.task_id.tolist(), offline.site.tolist()))
    site_of.update(zip(graph.task_id.tolist(), graph.site.tolist()))
    changed = {site_of[t] for t in (*diff.only_graph, *diff.only_offline, *diff.differing)}
    allowed = set() if victim == GLOBAL else {victim.removeprefix("site_")}
    return {
        "lost": str(len(stored - ledger_ids)),
        "unsourced": str(len(ledger_ids - stored)),
        "differing": str(diff.n_differing),
        "changed sites": ",".join(sorted(changed)) or "-",
        "only victim changed": str(changed <= allowed),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--nights", type=int, default=10)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--speed", type=float, default=2000.0)
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    config = load_run_config(None, args.overrides)
    sites = [s.name for s in config.sites()]
    horizon_s = config.horizon_at(0).duration_s
    rng = random.Random(args.seed)
    root = Path(tempfile.mkdtemp(prefix="chaos_"))
    rows = []
    for k in range(args.nights):
        victim, at_s = draw_kill(rng, sites, horizon_s)
        out = root / f"night{k:02d}"
        scenario = root / f"night{k:02d}.yaml"
        scenario.write_text(yaml.safe_dump({"events": [{"at_s": at_s, "kill": victim}]}))
        figures = measure(args.overrides, out, speed=args.speed,
                          extra=("--scenario", str(scenario)))
        row = {"night": str(k + 1), "victim": victim, "at s": str(at_s)}
        if figures is None:
            row["passed"] = "False"
        else:
            restarted = figures["processes restarted at their request"]
            row.update({"wall s": figures["wall s (tasched-night, total)"],
                        "restarted": restarted,
                        "results": figures["results (ledger rows)"],
                        **check(out, victim, args.overrides),
                        "violations": figures["violations (graph ledger)"]})
            row["passed"] = str(victim in restarted.split(", ") and row["lost"] == "0"
                                and row["unsourced"] == "0" and row["only victim changed"]
                                == "True" and row["violations"] == "0")
        rows.append(row)
        print(" | ".join(f"{c} {v}" for c, v in row.items()), flush=True)
    columns = list(dict.fromkeys(c for r in rows for c in r))
    print(f"\n| {' | '.join(columns)} |\n|{'---|' * len(columns)}")
    for r in rows:
        print(f"| {' | '.join(r.get(c, '') for c in columns)} |")
    passed = sum(r["passed"] == "True" for r in rows)
    print(f"\n{passed} of {args.nights} chaos nights passed (seed {args.seed}, speed "
          f"{args.speed:g}; runs in {root})")
    return 0 if passed == args.nights else 1


if __name__ == "__main__":
    raise SystemExit(main())
