"""``tasched-conformance``: check a running telescope driver or weather station, rule by rule.

Start the driver (``--telescope``) or the station (``--weather``) with ``use_sim_time:=true``
(the kit owns /clock) on the kit's ROS domain, a driver IDLE with its dome open, and nothing
else of the graph for that site (the kit plays the site scheduler and the weather). Prints
``PASS``/``FAIL`` with what was seen for every rule; the exit status is 0 when all pass, 1
otherwise, 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence

from tasched_ros.cli.common import config_arguments, guarded, load_config
from tasched_ros.conformance.driver import RULES, DriverSession, run_driver_rules
from tasched_ros.conformance.scene import find_scene
from tasched_ros.conformance.weather import WEATHER_RULES, WeatherSession, run_weather_rules
from tasched_ros.core.errors import InputError
from tasched_ros.ros.harness import RosHarness


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    rules = "\n".join(f"  {name}: {text}" for name, text in {**RULES, **WEATHER_RULES}.items())
    parser = argparse.ArgumentParser(
        prog="tasched-conformance", description=__doc__.split("\n\n")[1],
        epilog=f"rules, in the order they run:\n{rules}",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    config_arguments(parser)
    parser.add_argument("--site", required=True, help="the driver's site (as in the config)")
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--telescope", help="check the driver of this telescope of the site")
    what.add_argument("--weather", action="store_true",
                      help="check the weather station publishing /<site>/conditions")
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
    if args.weather and args.site not in {s.name for s in config.sites()}:
        raise InputError("no such site in the config", source="--site", value=args.site)
    scene = None if args.weather else find_scene(config, args.site, args.telescope)
    domain = args.domain_id
    if domain is None and os.environ.get("ROS_DOMAIN_ID", "").isdigit():
        domain = int(os.environ["ROS_DOMAIN_ID"])
    with RosHarness("tasched_conformance", domain_id=domain) as ros:
        if scene is None:
            results = run_weather_rules(WeatherSession(ros, config, args.site,
                                                       timeout_s=args.timeout))
        else:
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
