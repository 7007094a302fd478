"""What every tasched_ros node shares: the run-config parameters, diagnostics, a runner.

Each node declares ``config_file`` and ``overrides`` and loads the same :class:`RunConfig` as
the offline simulator, so the graph and ``tasched-simulate`` are configured identically.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter

from tasched_ros.core.config import RunConfig, load_run_config
from tasched_ros.core.errors import InputError
from tasched_ros.core.model import Horizon
from tasched_ros.ros import names, qos
from tasched_ros.ros.params import ParameterError, declare

#: Period of the ROS-time timers that advance node state machines (sim seconds).
TICK_S = 30.0
STEADY = ClockType.STEADY_TIME


def declare_strings(node: Node, name: str, description: str) -> list[str]:
    """Declare a string-array parameter (an empty default would be typed BYTE_ARRAY)."""
    value = declare(node, name, Parameter.Type.STRING_ARRAY, description)
    return list(value or [])


def declare_run_config(node: Node) -> RunConfig:
    """Declare ``config_file`` / ``overrides`` and load the run configuration they name."""
    path = declare(node, "config_file", "", "run config YAML ('' = shipped scheduler.yaml)")
    overrides = declare_strings(node, "overrides", "section.key=value overrides of the config")
    try:
        return load_run_config(path or None, overrides)
    except InputError as exc:
        name = "config_file" if "--set" not in str(exc) else "overrides"
        raise ParameterError(node.get_name(), name, str(exc)) from exc


def horizon_of(config: RunConfig, t: float) -> Horizon:
    """The horizon of the run containing instant ``t`` (horizons tile time from the first)."""
    first = config.horizon_at(0)
    return config.horizon_at(max(0, int((t - first.start) // first.duration_s)))


def report_is_final(stamp: float, horizon: Horizon) -> bool:
    """A SiteReport is final for its horizon one slot after the end: the last results are in."""
    return stamp >= horizon.end + horizon.slot_s


def now_s(node: Node) -> float:
    """The node's ROS time (sim time with ``use_sim_time``) in POSIX seconds."""
    return node.get_clock().now().nanoseconds * 1e-9


def steady_timer(node: Node, period_s: float, callback: Callable[[], None]):
    """A timer on the steady clock: runs while the sim clock is held (diagnostics, timeouts)."""
    return node.create_timer(period_s, callback, clock=Clock(clock_type=STEADY))


OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN


class Diagnostics:
    """Publishes one DiagnosticStatus for a node on /diagnostics once a wall second."""

    def __init__(self, node: Node, report: Callable[[], tuple[bytes, str, Mapping[str, object]]]):
        self.node = node
        self.report = report
        self.pub = node.create_publisher(
            DiagnosticArray, names.DIAGNOSTICS_TOPIC, qos.DIAGNOSTICS_QOS
        )
        self.timer = steady_timer(node, 1.0, self.publish)

    def publish(self) -> None:
        level, message, values = self.report()
        # the node's own ROS time: a node in simulation that hears no /clock shows 0 here
        values = {**values, "ros_time_s": f"{now_s(self.node):.0f}"}
        status = DiagnosticStatus(
            level=level,
            name=node_path(self.node),
            message=message,
            hardware_id=self.node.get_namespace().strip("/") or "tasched",
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
        )
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.node.get_clock().now().to_msg()
        self.pub.publish(array)


def node_path(node: Node) -> str:
    """Fully qualified node name, e.g. ``/site_a/t1/telescope_driver``."""
    return node.get_fully_qualified_name()
