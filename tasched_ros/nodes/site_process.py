"""``tasched-site``: one site in one process -- its site scheduler and all its drivers.

A short-lived ``tasched_site`` node reads ``site``, ``config_file``, ``overrides`` and
``use_sim_time`` (command line or a params file with a ``/**/tasched_site:`` block); the site
scheduler (``/<site>``) and one driver per telescope of the site table (``/<site>/<tel>``) are
then built with those values and spun in one MultiThreadedExecutor.
"""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

from tasched_ros.nodes.common import declare_run_config, run_config_parameters
from tasched_ros.nodes.site_scheduler import SiteScheduler, site_from_config
from tasched_ros.nodes.telescope_driver import TelescopeDriver
from tasched_ros.ros import names
from tasched_ros.ros.runner import run_nodes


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
    finally:
        probe.destroy_node()
    nodes: list[Node] = [
        SiteScheduler(
            namespace=names.site_ns(site.name), parameter_overrides=shared, context=context
        )
    ]
    for tel in site.telescopes:
        nodes.append(
            TelescopeDriver(
                namespace=names.telescope_ns(site.name, tel.name),
                parameter_overrides=[*shared, Parameter("telescope", value=tel.name)],
                context=context,
            )
        )
    return nodes


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``tasched-site``."""
    return run_nodes(site_nodes, args)


if __name__ == "__main__":
    raise SystemExit(main())
