"""``tasched-bag info|repair BAG``: what a recorded night's bag holds; make a killed one whole.

``info`` reads the MCAP file record by record (so it also works on a bag whose recorder was
killed) and prints the time span on the ROS clock, the chunks and, per topic, the type, the
message count and whether its publishers offered it latched; it says when the file was not
closed and how far it is readable. ``repair`` rewrites such a bag -- everything up to its last
complete chunk -- into a closed one with a fresh metadata.yaml; a closed bag is left alone.
BAG is a bag folder, its .mcap file, or a run folder holding ``bag/``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..record.bag_reader import METADATA, BagError
from ..record.repair import Scan, mcap_file, repair, scan
from .common import print_table

EXIT_BAD_BAG = 2


def locate(path: Path) -> Path:
    """The .mcap file of a bag given as a folder, a file, or a run folder with ``bag/``."""
    if path.is_dir() and not any(path.glob("*.mcap")) and (path / "bag").is_dir():
        path = path / "bag"
    if not path.exists():
        raise BagError(f"{str(path)!r} does not exist")
    return mcap_file(path)


def utc(t_ns: int | None) -> str:
    if t_ns is None:
        return "-"
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t_ns / 1e9))


def describe(found: Scan) -> str:
    """The human summary of a scan (what ``info`` prints above the topic table)."""
    folder = found.path.parent
    size = found.path.stat().st_size
    if found.closed and (folder / METADATA).is_file():
        state = "closed"
    elif found.closed:
        state = f"closed, but no {METADATA}: run `tasched-bag repair {folder}`"
    else:
        state = (f"NOT CLOSED (recorder killed?): readable up to its last complete chunk, "
                 f"reading stopped at: {found.stopped}; run `tasched-bag repair {folder}`")
    return "\n".join([
        f"bag:      {folder}",
        f"file:     {found.path.name} ({size / 1e6:.2f} MB, {found.chunks} chunks) -- {state}",
        f"time:     {utc(found.start_ns)} .. {utc(found.end_ns)} (ROS clock, "
        f"{found.duration_ns / 3.6e12:.2f} h)",
        f"messages: {found.messages} on {len(found.topics)} topics",
    ])


def topic_rows(found: Scan) -> list[dict[str, str]]:
    rows = []
    for t in sorted(found.topics.values(), key=lambda t: t.topic):
        latched = bool(t.offered_qos) and all(
            q.durability.name == "TRANSIENT_LOCAL" for q in t.offered_qos)
        rows.append({"topic": t.topic, "type": t.msgtype, "messages": str(t.count),
                     "publishers": str(len(t.offered_qos)), "latched": "yes" if latched else ""})
    return rows


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="tasched-bag", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name, text in (("info", "what the bag holds"),
                       ("repair", "rewrite a bag its recorder did not close")):
        cmd = sub.add_parser(name, help=text)
        cmd.add_argument("bag", type=Path, help="bag folder, .mcap file, or run folder")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``tasched-bag``."""
    args = parse_args(argv)
    try:
        path = locate(args.bag)
        if args.command == "repair":
            before = scan(path)
            after = repair(path)
            if before.closed and (path.parent / METADATA).is_file():
                print(f"{path.parent}: closed already, nothing to repair")
            else:
                print(f"{path.parent}: rewritten, {after.messages} messages kept "
                      f"({before.chunks} complete chunks; reading had stopped at: "
                      f"{before.stopped or 'the end'})")
            found = after
        else:
            found = scan(path)
    except BagError as exc:
        print(f"tasched-bag: error: {exc}", file=sys.stderr)
        return EXIT_BAD_BAG
    print(describe(found))
    print_table(topic_rows(found))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
