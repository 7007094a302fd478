"""``tasched-monitor``: one row per site and telescope, live from the graph's topics.

::

    tasched-monitor                      # live table on ROS_DOMAIN_ID (else tasched-night's 17)
    tasched-monitor --domain-id 42 --expect --set inputs.site_set=n2
    tasched-monitor --once --wait 10     # one table after 10 s, for scripts and CI logs
    tasched-monitor --quiet              # one summary line every --interval, no screen

``--expect`` lists the sites and telescopes of the run config (``--config``/``--set``) from
the start, so a site that never speaks shows as SILENT instead of not at all.
"""

from __future__ import annotations

import argparse
import os
import time

from rich.console import Console
from rich.live import Live

from ...cli.common import config_arguments, guarded, load_config
from ...core.errors import InputError
from ...supervisor.night import DEFAULT_DOMAIN_ID
from .state import MonitorState
from .view import table

LOG_WIDTH = 200


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="tasched-monitor", description=__doc__.split("\n")[0])
    config_arguments(parser)
    parser.add_argument(
        "--domain-id",
        type=int,
        default=None,
        help=f"ROS domain (default: ROS_DOMAIN_ID, else {DEFAULT_DOMAIN_ID})",
    )
    parser.add_argument(
        "--expect",
        action="store_true",
        help="show the run config's sites and telescopes before they speak",
    )
    parser.add_argument("--once", action="store_true", help="print one table and exit")
    parser.add_argument(
        "--quiet",
        action="store_true",
        help="a summary line per interval instead of the live table",
    )
    parser.add_argument(
        "--wait",
        type=float,
        default=5.0,
        help="with --once: seconds to listen before printing (default 5)",
    )
    parser.add_argument(
        "--interval", type=float, default=1.0, help="seconds between refreshes (default 1)"
    )
    parser.add_argument(
        "--silent-after",
        type=float,
        default=30.0,
        help="flag a site or telescope SILENT after this many quiet seconds",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=0.0,
        help="stop after this many seconds (default 0: until Ctrl-C)",
    )
    args = parser.parse_args(argv)
    for name in ("wait", "interval", "silent_after", "duration"):
        value = getattr(args, name)
        if not value >= 0 or (name == "interval" and value == 0):
            raise InputError(
                "must be a positive number of seconds",
                source=f"--{name.replace('_', '-')}",
                value=value,
            )
    return args


def domain_of(args: argparse.Namespace) -> int:
    env = os.environ.get("ROS_DOMAIN_ID", "")
    if args.domain_id is not None:
        return args.domain_id
    return int(env) if env.isdigit() else DEFAULT_DOMAIN_ID


@guarded
def main(argv: list[str] | None = None) -> int:
    """Show what every site and telescope of the graph is doing, from its topics."""
    args = parse_args(argv)
    expected = None
    if args.expect:
        expected = {s.name: tuple(t.name for t in s.telescopes) for s in load_config(args).sites()}
    state = MonitorState(expected, silent_after_s=args.silent_after)
    from .listener import Listener  # rclpy only once the arguments are good

    listener = Listener(state, domain_of(args))
    console = Console()
    if not console.is_terminal:  # a log file or pipe: no wrapping at 80 columns
        console = Console(width=LOG_WIDTH)
    start = time.monotonic()
    try:
        if args.once:
            time.sleep(args.wait)
            console.print(table(state, time.monotonic()))
            return 0
        if args.quiet:
            while not args.duration or time.monotonic() - start < args.duration:
                console.print(state.headline(time.monotonic()), highlight=False)
                time.sleep(args.interval)
            return 0
        with Live(table(state, start), console=console, auto_refresh=False) as live:
            while not args.duration or time.monotonic() - start < args.duration:
                time.sleep(args.interval)
                live.update(table(state, time.monotonic()), refresh=True)
        return 0
    finally:
        listener.close()
