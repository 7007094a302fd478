"""``tasched-conformance``: check a running telescope driver node, rule by rule.

Start the driver with ``use_sim_time:=true`` (the kit owns /clock), IDLE with its dome open,
on the kit's ROS domain, and nothing else of the graph for that telescope (no site scheduler:
the kit plays it). Prints ``PASS``/``FAIL`` with what was seen for every rule; the exit status
is 0 when all pass, 1 otherwise, 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence

from tasched_ros.cli.common import config_arguments, guarded, load_config
from tasched_ros.conformance.driver import RULES, DriverSession, run_driver_rules
from tasched_ros.conformance.scene import find_scene
from tasched_ros.ros.harness import RosHarness


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    rules = "\n".join(f"  {name}: {text}" for name, text in RULES.items())
    parser = argparse.ArgumentParser(
        prog="tasched-conformance", description=__doc__.split("\n\n")[1],
        epilog=f"rules, in the order they run:\n{rules}",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    config_arguments(parser)
    parser.add_argument("--site", required=True, help="the driver's site (as in the config)")
    parser.add_argument("--telescope", required=True, help="the driver's telescope")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS_DOMAIN_ID (default: the environment's)")
    parser.add_argument("--timeout", type=float, default=30.0,
                        help="wall seconds to wait for each reaction of the driver")
    parser.add_argument("--no-action", action="store_true",
                        help="skip the optional ExecuteObservation rule")
    return parser.parse_args(argv)


@guarded
def main(argv: list[str] | None = None) -> int:
    """Entry point of ``tasched-conformance``."""
    args = parse_args(argv)
    config = load_config(args)
    scene = find_scene(config, args.site, args.telescope)
    domain = args.domain_id
    if domain is None and os.environ.get("ROS_DOMAIN_ID", "").isdigit():
        domain = int(os.environ["ROS_DOMAIN_ID"])
    with RosHarness("tasched_conformance", domain_id=domain) as ros:
        session = DriverSession(ros, scene, timeout_s=args.timeout)
        results = run_driver_rules(session, action=not args.no_action)
    for result in results:
        print(result.line(), flush=True)
    failed = [r.rule for r in results if not r.passed]
    print(f"{len(results) - len(failed)} of {len(results)} rules pass"
          + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
