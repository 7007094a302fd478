"""Chaos: nights in which a random process of the graph is SIGKILLed at a random moment.

Each night gets a scenario (``tasched-night --scenario``) with one ``kill`` event. The *kind*
of victim is drawn first, so that a few nights meet every kind (each of ``len(KINDS)``
consecutive nights draws a different kind, in a seeded order), then the victim and the moment:

* ``global``: the global scheduler, at a random sim time of the first horizon;
* ``site``: a random site process (its site scheduler and its mock drivers), at a random time;
* ``driver``: a telescope driver in the middle of an exposure. A mock driver is not a process
  of its own -- ``tasched-site`` runs a site's scheduler and all its drivers in one process
  (``nodes/site_process.py``), ``--exec`` included -- so what can be killed is that site
  process, at an instant inside one of its telescopes' visits of the offline run (which the
  graph reproduces): the kill cuts an exposure, and the driver's journal must report it
  ABORTED once and repeat nothing.

Everything is seeded: ``--seed`` repeats the draw; ``--kind`` restricts it (e.g. one night
with ``--kind global``). The supervisor restarts the victim. The night passes when nothing is
lost or counted twice:

* ``tasched-night`` exits 0 and restarted the victim;
* every result a site stored durably (``<run>/site_results/<site>.sqlite``, what it forwards)
  and every result a driver's journal holds (``<run>/site_results/<site>_<tel>.jsonl``, a cut
  exposure's included) is in the ledger, and the ledger holds nothing no site stored (each
  task id once: its key);
* the ledger differs from the offline simulator's run only at the killed site (the work its
  dead process could not do); after a killed global scheduler it is *identical* to it (same
  task ids, every compared column equal: the restarted scheduler resumed its plan and lost,
  repeated or re-planned nothing);
* no exposure crosses a constraint (the independent audit).

Usage: ``.venv/bin/python bench/chaos_nights.py --nights 10 [--seed S] [--speed X]
[--kind global|site|driver ...] [--set k=v ...]``; a small night: ``--nights 1 --kind global
--set inputs.site_set=n2 --set inputs.fields=100``. Prints one row per night and the count
that passed.
"""

from __future__ import annotations

import argparse
import json
import random
import tempfile
from pathlib import Path

import numpy as np
import yaml
from bench_night import measure, offline_night

from tasched_ros.core.model import Horizon
from tasched_ros.core.sim.verify import compare
from tasched_ros.core.survey.ledger import Ledger, ObservationTable

GLOBAL = "global_scheduler"
KINDS = ("global", "site", "driver")
#: Kills fall in this part of the first horizon (as fractions of it): late enough that work
#: was done, early enough that the restarted process has work left.
WINDOW = (0.05, 0.9)


def draw_kinds(rng: random.Random, nights: int, kinds: tuple[str, ...] = KINDS) -> list[str]:
    """The victim kind of each night: every ``len(kinds)`` nights meet each kind once."""
    drawn: list[str] = []
    while len(drawn) < nights:
        drawn += rng.sample(kinds, len(kinds))
    return drawn[:nights]


def draw_kill(rng: random.Random, kind: str, offline: ObservationTable, sites: list[str],
              horizon: Horizon) -> tuple[str, float]:
    """The victim (a process name of ``tasched-night``) of ``kind`` and the sim second it dies.

    A ``driver`` kill falls in the first half of an exposing visit of the offline run (the
    supervisor fires an event when its coarse view of /clock passes it: a little late).
    """
    lo, hi = (horizon.start + f * horizon.duration_s for f in WINDOW)
    if kind == "global":
        return GLOBAL, round(rng.uniform(lo, hi) - horizon.start)
    if kind == "site":
        return f"site_{rng.choice(sites)}", round(rng.uniform(lo, hi) - horizon.start)
    exposing = np.flatnonzero((offline.end > offline.start) & (offline.start >= lo)
                              & (offline.start <= hi))
    k = int(exposing[rng.randrange(len(exposing))])
    start, end = float(offline.start[k]), float(offline.end[k])
    at = rng.uniform(start, start + 0.5 * (end - start))
    return f"site_{offline.site[k]}", round(at - horizon.start, 1)


def stored_task_ids(run: Path) -> set[str]:
    """Every task id the sites kept in their own result stores."""
    ids: set[str] = set()
    for path in sorted((run / "site_results").glob("*.sqlite")):
        with Ledger(path, read_only=True) as store:
            ids.update(store.observations().task_id.tolist())
    return ids


def journaled_task_ids(run: Path) -> set[str]:
    """Every task id a driver's journal holds a result of, read as plain JSON lines.

    A result made by a driver -- a cut exposure's ABORTED one included -- that no site stored
    is lost too: the site stores count only what reached a site.
    """
    ids: set[str] = set()
    for path in sorted((run / "site_results").glob("*.jsonl")):
        for line in path.read_text().splitlines():
            try:
                event = json.loads(line)
            except json.JSONDecodeError:
                continue  # the write a kill cut (the journal leaves it out too)
            if "done" in event:
                ids.add(event["done"]["task_id"])
    return ids


def check(run: Path, victim: str, overrides: list[str]) -> dict[str, str]:
    """What the chaos criteria found in a finished night's folder."""
    with Ledger(run / "ledger.sqlite", read_only=True) as ledger:
        graph = ledger.observations()
        cut = sum(r.reason.startswith("exposure cut") for r in ledger.records())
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
        "lost from journals": str(len(journaled_task_ids(run) - ledger_ids)),
        "unsourced": str(len(ledger_ids - stored)),
        "differing": str(diff.n_differing),
        "identical": str(diff.identical),
        "changed sites": ",".join(sorted(changed)) or "-",
        "only victim changed": str(changed <= allowed),
        "cut exposures": str(cut),  # ABORTED by a restarted driver's journal
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--nights", type=int, default=10)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--speed", type=float, default=2000.0)
    parser.add_argument("--kind", dest="kinds", action="append", choices=KINDS,
                        help="draw victims of these kinds only (default: all)")
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    config, offline = offline_night(tuple(args.overrides))
    sites = [s.name for s in config.sites()]
    rng = random.Random(args.seed)
    kinds = draw_kinds(rng, args.nights, tuple(dict.fromkeys(args.kinds or KINDS)))
    root = Path(tempfile.mkdtemp(prefix="chaos_"))
    rows = []
    for k, kind in enumerate(kinds):
        victim, at_s = draw_kill(rng, kind, offline.table, sites, config.horizon_at(0))
        out = root / f"night{k:02d}"
        scenario = root / f"night{k:02d}.yaml"
        scenario.write_text(yaml.safe_dump({"events": [{"at_s": at_s, "kill": victim}]}))
        figures = measure(args.overrides, out, speed=args.speed,
                          extra=("--scenario", str(scenario)))
        row = {"night": str(k + 1), "kind": kind, "victim": victim, "at s": str(at_s)}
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
                                and row["lost from journals"] == "0"
                                and row["unsourced"] == "0" and row["only victim changed"]
                                == "True" and row["violations"] == "0"
                                and (kind != "global" or row["identical"] == "True"))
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
