"""Many nights back to back through ``tasched-night``: does every one complete, identically?

Runs ``--nights`` nights of the given config (default: the shipped 20 sites x 1000 fields, 24 h)
in one mode -- forked processes (the default), ``--exec`` (fresh interpreters) or ``--hosts
netns`` (every site on a private host; needs root) -- each compared with the offline simulator,
and prints one row per night (wall, first /clock, plan delay, results, identical, violations)
and the count of nights that completed with every result and identical records.

Usage: ``.venv/bin/python bench/soak_nights.py --nights 30 [--mode fork|exec|netns]
[--speed X] [--discovery simple|server] [--netem SITE=MS[,LOSS%] ...] [--no-report]
[--set k=v ...]``; ``--netem`` (with ``--mode netns``) puts latency and loss on those sites'
links, as ``tasched-night --netem`` does.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from bench_night import measure

MODES = {"fork": (), "exec": ("--exec",), "netns": ("--hosts", "netns")}
COLUMNS = {
    "wall s": "wall s (tasched-night, total)",
    "first /clock s": "first /clock after start, wall s",
    "plan delay s": "plan after horizon start on /clock, wall s",
    "re-plans": "re-plans",
    "results": "results (ledger rows)",
    "without result": "planned tasks without a result",
    "blocks without": "planned blocks without a result (any telescope)",
    "identical": "identical to offline",
    "violations": "violations (graph ledger)",
    "restarted": "processes restarted at their request",
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--nights", type=int, default=10)
    parser.add_argument("--mode", choices=sorted(MODES), default="fork")
    parser.add_argument("--speed", type=float, default=2000.0)
    parser.add_argument("--discovery", choices=("simple", "server"), default="simple",
                        help="tasched-night --discovery (default simple)")
    parser.add_argument("--netem", action="append", default=[], metavar="SITE=MS[,LOSS%%]",
                        help="tasched-night --netem (with --mode netns), repeatable")
    parser.add_argument("--no-report", action="store_true",
                        help="tasched-night --no-report: time the night without its HTML report")
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    if args.netem and args.mode != "netns":
        parser.error(f"--netem {args.netem[0]} needs --mode netns (a link to put it on)")
    root = Path(tempfile.mkdtemp(prefix="soak_"))
    rows = []
    for k in range(args.nights):
        figures = measure(args.overrides, root / f"night{k:02d}", speed=args.speed,
                          extra=(*MODES[args.mode], "--discovery", args.discovery,
                                 *(("--no-report",) if args.no_report else ()),
                                 *(a for rule in args.netem for a in ("--netem", rule))))
        rows.append({"night": str(k + 1), **({c: figures[key] for c, key in COLUMNS.items()}
                                             if figures else {"wall s": "FAILED"})})
        print(" | ".join(f"{c} {v}" for c, v in rows[-1].items()), flush=True)
    good = sum(r.get("identical") == "True" and r.get("without result") == "0" for r in rows)
    print(f"\n| {' | '.join(['night', *COLUMNS])} |")
    print(f"|{'---|' * (len(COLUMNS) + 1)}")
    for r in rows:
        print(f"| {' | '.join(r.get(c, '') for c in ['night', *COLUMNS])} |")
    netem = f", netem {' '.join(args.netem)}" if args.netem else ""
    print(f"\n{good} of {args.nights} nights ({args.mode}, {args.discovery} discovery{netem}, "
          f"speed {args.speed:g}) completed with "
          f"every result and records identical to the offline run (runs in {root})")
    return 0 if good == args.nights else 1


if __name__ == "__main__":
    raise SystemExit(main())
