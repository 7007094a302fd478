"""``tasched-site``: one site in one process -- its site scheduler and all its drivers.

A short-lived ``tasched_site`` node reads ``site``, ``config_file``, ``overrides`` and
``use_sim_time`` (command line or a params file with a ``/**/tasched_site:`` block); the site
scheduler (``/<site>``) and one driver per telescope of the site table (``/<site>/<tel>``) are
then built with those values and spun in one SingleThreadedExecutor.

A real telescope replaces its mock driver with ``--external-drivers t1 [t2 ...]`` (or the
string-array parameter ``external_drivers``): no mock is started for those telescopes, and the
site scheduler talks to whatever node serves their topics (docs/interfaces.md, "Plugging in").
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

from tasched_ros.nodes.common import declare_run_config, declare_strings, run_config_parameters
from tasched_ros.nodes.site_scheduler import SiteScheduler, site_from_config
from tasched_ros.nodes.telescope_driver import TelescopeDriver
from tasched_ros.ros import names
from tasched_ros.ros.params import ParameterError
from tasched_ros.ros.runner import run_nodes
from tasched_ros.ros.shared_time import share_ros_time


def site_nodes(
    context: Context | None = None, parameter_overrides: Sequence[Parameter] = ()
) -> list[Node]:
    """The site scheduler and drivers of the site named by the process's parameters."""
    probe = Node("tasched_site", context=context, parameter_overrides=list(parameter_overrides))
    try:
        config = declare_run_config(probe)
        site = site_from_config(probe, config.sites())
        shared = [
            Parameter(n, value=probe.get_parameter(n).value)
            for n in ("site", "config_file", "use_sim_time")
        ] + run_config_parameters(probe)
        overrides = probe.get_parameter_or("overrides", None).value  # None when not given
        if overrides:  # an empty list would arrive typed BYTE_ARRAY
            shared.append(Parameter("overrides", Parameter.Type.STRING_ARRAY, list(overrides)))
        external = set(declare_strings(
            probe, "external_drivers", "telescopes driven by an external node (no mock)"))
        unknown = sorted(external - {t.name for t in site.telescopes})
        if unknown:
            known = ", ".join(t.name for t in site.telescopes)
            raise ParameterError(probe.get_name(), "external_drivers",
                                 f"no telescope {unknown} at {site.name} (known: {known})")
    finally:
        probe.destroy_node()
    drivers: list[Node] = [
        TelescopeDriver(
            namespace=names.telescope_ns(site.name, tel.name),
            parameter_overrides=[*shared, Parameter("telescope", value=tel.name)],
            context=context,
        )
        for tel in site.telescopes if tel.name not in external
    ]
    # built last: the sim clock waits for its /clock subscription, which so means the whole
    # site is there (the drivers' clocks then follow it)
    scheduler = SiteScheduler(
        namespace=names.site_ns(site.name), parameter_overrides=shared, context=context
    )
    share_ros_time(scheduler, drivers)  # one /clock subscription for the whole process
    return [scheduler, *drivers]


def with_external_flag(argv: Sequence[str]) -> list[str]:
    """``--external-drivers t1 t2`` (before ``--ros-args``) -> the ``external_drivers`` param."""
    parser = argparse.ArgumentParser(prog="tasched-site", description=__doc__.split("\n")[0])
    parser.add_argument("--external-drivers", nargs="+", default=[], metavar="TELESCOPE",
                        help="telescopes of the site served by an external driver node")
    argv = list(argv)
    cut = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    parsed = parser.parse_args(argv[1:cut])
    ros_args = argv[cut:]
    if parsed.external_drivers:
        value = f"external_drivers:=[{','.join(parsed.external_drivers)}]"
        ros_args += [*(["--ros-args"] if not ros_args else []), "-p", value]
    return [*argv[:1], *ros_args]


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``tasched-site``."""
    return run_nodes(site_nodes, with_external_flag(sys.argv if args is None else args))


if __name__ == "__main__":
    raise SystemExit(main())
