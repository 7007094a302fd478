"""tasched-lifecycle: the lifecycle manager on its own, for an array deployed on many machines.

``tasched-night --managed`` brings a one-machine graph up itself. Deployed, every process runs
under its own machine's systemd (docs/deployment.md) and someone has to take the managed nodes
from unconfigured to active, pause a site for an intervention, and see where each node stands:
this command, run on any machine of the array's domain. It uses the same
:class:`~.lifecycle.LifecycleManager` as ``tasched-night`` (parents before children; one failed
node does not stop the others) and speaks only the standard lifecycle services, so a real
driver that is a managed node is driven like ours.

The nodes are named with ``--node`` or derived from the run config (``--config``, as every
process of the array reads it), optionally limited to ``--site``. The exit status says whether
every node reached the goal: 0 yes, 1 no (each failure named in the table and the log).
"""

from __future__ import annotations

import argparse
import os
import sys

from lifecycle_msgs.msg import State

from ..cli.common import config_arguments, guarded, load_config, print_table
from ..core.errors import InputError
from ..ros.harness import RosHarness
from .lifecycle import ACTIVATE, CLEANUP, DEACTIVATE, LifecycleManager, Outcome

#: What each command does to each node, in order (``up``: configure then activate, by stages).
ACTIONS = {
    "up": "configure and activate (parents first)",
    "pause": "deactivate: a driver aborts its exposure, a site holds its queues",
    "resume": "activate paused nodes",
    "down": "deactivate and clean up (files closed)",
    "status": "ask every node its state",
}


def node_names(args: argparse.Namespace) -> list[str]:
    """The fully qualified names of the nodes the command acts on."""
    if args.node:
        bad = [n for n in args.node if not n.startswith("/")]
        if bad:
            raise InputError(f"{bad[0]!r}: a node name is fully qualified (starts with '/')",
                             source="--node", value=bad[0])
        return list(dict.fromkeys(args.node))
    from .night import managed_nodes  # here: the supervisor's imports take seconds to load

    config = load_config(args)
    by_process = managed_nodes(config)
    if not args.site:
        return [n for nodes in by_process.values() for n in nodes]
    known = [s.name for s in config.sites()]
    unknown = [s for s in args.site if s not in known]
    if unknown:
        raise InputError(f"{unknown[0]!r}: no such site in the run config "
                         f"(sites: {', '.join(known)})",
                         source="--site", value=unknown[0])
    return [n for s in args.site for n in by_process[f"site_{s}"]]


def run(manager: LifecycleManager, command: str, nodes: list[str]) -> list[Outcome]:
    """Carry out ``command`` on ``nodes``: one outcome per node, in the order of ``nodes``."""
    if command == "up":
        return manager.bring_up(nodes)
    if command == "status":
        return [_status(manager, n) for n in nodes]
    steps = {"pause": [DEACTIVATE], "resume": [ACTIVATE], "down": [DEACTIVATE, CLEANUP]}[command]
    # Children first on the way down (a driver stops before its site), parents first up.
    order = list(reversed(nodes)) if command != "resume" else nodes
    outcomes: dict[str, Outcome] = {}
    for step in steps:
        for name in order:
            if name not in outcomes or outcomes[name].ok:
                outcomes[name] = manager.change(name, step)
    return [outcomes[n] for n in nodes]


def _status(manager: LifecycleManager, name: str) -> Outcome:
    state_id, label = manager.state(name)
    return Outcome(name, "unknown", label) if state_id == State.PRIMARY_STATE_UNKNOWN \
        else Outcome(name, label)


@guarded
def main(argv: list[str] | None = None) -> int:
    """Bring an array's managed nodes up, pause, resume or take them down; or show their states."""
    parser = argparse.ArgumentParser(
        prog="tasched-lifecycle", description=main.__doc__,
        epilog="commands: " + "; ".join(f"{k}: {v}" for k, v in ACTIONS.items()) +
        ". ROS_DOMAIN_ID and discovery come from the environment (docs/deployment.md).")
    parser.add_argument("command", choices=list(ACTIONS))
    parser.add_argument("--node", action="append", default=[], metavar="NAME",
                        help="a node's fully qualified name (repeatable); default: every "
                             "managed node of the run config")
    parser.add_argument("--site", action="append", default=[], metavar="SITE",
                        help="only this site's scheduler and drivers (repeatable)")
    config_arguments(parser)
    parser.add_argument("--timeout", type=float, default=30.0, metavar="S",
                        help="wall seconds each transition may take (default 30)")
    parser.add_argument("--wait", type=float, default=60.0, metavar="S",
                        help="wall seconds a node's lifecycle services may take to appear "
                             "(a process still starting; default 60)")
    args = parser.parse_args(argv)
    for option in ("timeout", "wait"):
        value = getattr(args, option)
        if not value > 0:  # also NaN
            raise InputError(f"{value!r}: must be a positive number of seconds",
                             source=f"--{option}",
                             value=str(value))
    nodes = node_names(args)
    with RosHarness(f"lifecycle_cli_{os.getpid()}") as ros:
        manager = LifecycleManager(ros.node, transition_timeout_s=args.timeout, wait_s=args.wait)
        try:
            outcomes = run(manager, args.command, nodes)
        finally:
            manager.close()
    print_table([{"node": o.node, "state": o.state, "problem": o.problem or "-"}
                 for o in outcomes])
    failed = [o for o in outcomes if not o.ok]
    if failed:
        print(f"tasched-lifecycle: {len(failed)} of {len(outcomes)} node(s) did not "
              f"{args.command}: {', '.join(o.node for o in failed)}", file=sys.stderr)
    return 1 if failed else 0
