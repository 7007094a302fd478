"""What every tasched_ros node shares: the run-config parameters, diagnostics, a runner.

Each node declares ``config_file`` and ``overrides`` and loads the same :class:`RunConfig` as
the offline simulator, so the graph and ``tasched-simulate`` are configured identically.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import fields

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter

from tasched_ros.core.config import SECTIONS, RunConfig, load_run_config, with_overrides
from tasched_ros.core.errors import InputError
from tasched_ros.core.model import Horizon
from tasched_ros.ros import names, qos
from tasched_ros.ros.managed import ManagedNode
from tasched_ros.ros.params import ParameterError, declare, declare_section
from tasched_ros.ros.runner import callback_errors

#: Shortest wall time between two refusal lines of one topic in a node's log.
REFUSAL_LOG_PERIOD_S = 1.0
#: Period of the ROS-time timers that advance node state machines (sim seconds).
TICK_S = 30.0
STEADY = ClockType.STEADY_TIME


def declare_strings(node: Node, name: str, description: str) -> list[str]:
    """Declare a string-array parameter (an empty default would be typed BYTE_ARRAY)."""
    value = declare(node, name, Parameter.Type.STRING_ARRAY, description)
    return list(value or [])


#: Sections a running node may change (they are read afresh at each plan, dispatch or judgement);
#: the others shape the run itself (inputs, horizon grid, simulated world) and are read-only.
RUNTIME_SECTIONS = frozenset({"milp", "dispatch", "quality", "feedback", "replan"})


def declare_run_config(node: Node, sections: Sequence[str] = tuple(SECTIONS)) -> RunConfig:
    """Load the run config and declare each of ``sections``' keys as a parameter.

    ``config_file`` and ``overrides`` name the whole run config (as ``tasched-simulate`` reads
    it); each key of the sections the node uses is then a parameter ``<section>.<key>`` with the
    setting's description and range, so a params file or a parameter client can set
    ``milp.time_limit_s`` directly. Keys of :data:`RUNTIME_SECTIONS` change ``node.config`` at run
    time (and call ``node.on_config_changed(config)`` if the node has one); the others are
    read-only, and a bad value is refused with the setting's own reason.
    """
    path = declare(node, "config_file", "", "run config YAML ('' = shipped scheduler.yaml)")
    overrides = declare_strings(node, "overrides", "section.key=value overrides of the config")
    try:
        base = load_run_config(path or None, overrides)
    except InputError as exc:
        name = "config_file" if "--set" not in str(exc) else "overrides"
        raise ParameterError(node.get_name(), name, str(exc)) from exc
    declared = {name: declare_section(node, name, getattr(base, name),
                                      read_only=name not in RUNTIME_SECTIONS)
                for name in sections}
    try:
        config = with_overrides(base, **declared)
    except InputError as exc:
        raise ParameterError(node.get_name(), exc.source or "run config", str(exc)) from exc
    node.add_on_set_parameters_callback(lambda params: _set_run_config(node, params))
    return config


def run_config_parameters(node: Node, sections: Sequence[str] = tuple(SECTIONS)
                          ) -> list[Parameter]:
    """The node's declared run-config parameters, to hand on to nodes it creates."""
    names_ = [f"{s}.{f.name}" for s in sections for f in fields(SECTIONS[s])]
    return [node.get_parameter(n) for n in names_ if node.has_parameter(n)]


def _set_run_config(node: Node, params: Sequence[Parameter]) -> SetParametersResult:
    changes: dict[str, dict[str, object]] = {}
    for p in params:
        section, dot, key = p.name.partition(".")
        if dot and section in RUNTIME_SECTIONS and hasattr(node, "config"):
            changes.setdefault(section, {})[key] = p.value
    if not changes:
        return SetParametersResult(successful=True)
    try:
        config = with_overrides(node.config, **changes)
    except InputError as exc:
        return SetParametersResult(successful=False, reason=str(exc))
    node.config = config
    hook = getattr(node, "on_config_changed", None)
    if hook is not None:
        hook(config)
    return SetParametersResult(successful=True)


def day_of(config: RunConfig, t: float) -> int:
    """Index of the horizon containing instant ``t`` (the seed offset of its simulated world)."""
    first = config.horizon_at(0)
    return max(0, int((t - first.start) // first.duration_s))


def horizon_of(config: RunConfig, t: float) -> Horizon:
    """The horizon of the run containing instant ``t`` (horizons tile time from the first)."""
    return config.horizon_at(day_of(config, t))


def now_s(node: Node) -> float:
    """The node's ROS time (sim time with ``use_sim_time``) in POSIX seconds."""
    return node.get_clock().now().nanoseconds * 1e-9


def steady_timer(node: Node, period_s: float, callback: Callable[[], None]):
    """A timer on the steady clock: runs while the sim clock is held (diagnostics, timeouts)."""
    return node.create_timer(period_s, callback, clock=Clock(clock_type=STEADY))


OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN


class Diagnostics:
    """Publishes one DiagnosticStatus for a node on /diagnostics once a wall second.

    It also keeps the node's count of refused messages (:meth:`accept`): every status carries
    ``rejected_messages`` (total), ``rejected_by_topic`` and the process's ``callback_errors``.
    With ``heartbeat`` the same array also goes out latched on that topic: the few readers
    that need one node's pulse (sites, the global scheduler's) need not read every node's.
    A managed node's status carries its ``lifecycle_state``, and is at least WARN while the
    node is not active (paused: it takes no work).
    """

    def __init__(self, node: Node, report: Callable[[], tuple[bytes, str, Mapping[str, object]]],
                 heartbeat: str = ""):
        self.node = node
        self.report = report
        self.heartbeat_pub = (node.create_publisher(DiagnosticArray, heartbeat, qos.HEARTBEAT_QOS)
                              if heartbeat else None)
        self.rejected: Counter[str] = Counter()
        self.unlogged: Counter[str] = Counter()  # refused but not logged (a flood)
        self.logged_at: dict[str, float] = {}
        self.pub = node.create_publisher(
            DiagnosticArray, names.DIAGNOSTICS_TOPIC, qos.DIAGNOSTICS_QOS
        )
        self.timer = steady_timer(node, 1.0, self.publish)

    def publish(self) -> None:
        level, message, values = self.report()
        # the node's own ROS time: a node in simulation that hears no /clock shows 0 here
        values = {
            **values,
            "ros_time_s": f"{now_s(self.node):.0f}",
            "rejected_messages": sum(self.rejected.values()),
            "rejected_by_topic": ",".join(f"{k}:{v}" for k, v in sorted(self.rejected.items())),
            "callback_errors": callback_errors(),
        }
        if isinstance(self.node, ManagedNode):  # a paused node says so, whatever else it says
            state = self.node.lifecycle_state
            values["lifecycle_state"] = state
            if state != "active":
                level, message = max(level, WARN), f"{state}: {message}"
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
        if self.heartbeat_pub is not None:
            self.heartbeat_pub.publish(array)

    def accept(self, what: str, problem: str) -> bool:
        """True if ``problem`` is empty; else log one line naming ``what``, count it, False.

        A flood is logged at most once a wall second per topic (the line says how many were
        refused since the last one); every refusal is counted all the same.
        """
        if not problem:
            return True
        self.rejected[what] += 1
        wall = time.monotonic()
        if wall - self.logged_at.get(what, -math.inf) < REFUSAL_LOG_PERIOD_S:
            self.unlogged[what] += 1
            return False
        self.logged_at[what] = wall
        more, self.unlogged[what] = self.unlogged[what], 0
        self.node.get_logger().warn(
            f"refused {what} (#{sum(self.rejected.values())}): {problem}"
            + (f" (and {more} more refused since the last line)" if more else "")
        )
        return False


class KeptPublisher:
    """A publisher that keeps the last message it sent, for a service that hands it out."""

    def __init__(self, node: Node, msg_type, topic: str, profile) -> None:
        self.pub = node.create_publisher(msg_type, topic, profile)
        self.last = None

    def publish(self, msg) -> None:
        self.last = msg
        self.pub.publish(msg)

    def get_subscription_count(self) -> int:
        return self.pub.get_subscription_count()


def node_path(node: Node) -> str:
    """Fully qualified node name, e.g. ``/site_a/t1/telescope_driver``."""
    return node.get_fully_qualified_name()


def reader_ids(node: Node, topic: str) -> set[bytes]:
    """The endpoint ids of the subscriptions to ``topic`` the graph lists now.

    Ids, not names: a restarted process's reader has the name of the dead one, which the graph
    keeps listing until its lease ends.
    """
    return endpoint_ids(node.get_subscriptions_info_by_topic(topic))


def endpoint_ids(infos: Iterable) -> set[bytes]:
    """The endpoint ids of graph entries (``TopicEndpointInfo``)."""
    return {bytes(i.endpoint_gid) for i in infos}
