"""The monitor's ROS side: subscribe to every site's and telescope's topics as they appear.

Topics are found by discovery once a second (name pattern and type, see docs/interfaces.md), so
a site that starts late, a replayed bag or a night in another terminal all show up without a
list of sites; each subscription uses the topic's named QoS profile.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable

from rosgraph_msgs.msg import Clock
from tasched_interfaces.msg import (
    ObservationResult,
    PlanStatistics,
    SiteConditions,
    SitePlan,
    SiteReport,
    TelescopeQueue,
    TelescopeStatus,
)

from ...ros import names, qos
from ...ros.harness import RosHarness
from .state import MonitorState

_TOKEN = r"[A-Za-z][A-Za-z0-9_]*"
#: (name pattern, message type, QoS, MonitorState method) of every per-site topic.
PATTERNS = (
    (rf"/{_TOKEN}/{_TOKEN}/status", TelescopeStatus, qos.TELESCOPE_STATUS_QOS, "on_status"),
    (rf"/{_TOKEN}/{_TOKEN}/queue", TelescopeQueue, qos.TELESCOPE_QUEUE_QOS, "on_queue"),
    (rf"/{_TOKEN}/{_TOKEN}/result", ObservationResult, qos.TELESCOPE_RESULT_QOS, "on_result"),
    (rf"/{_TOKEN}/conditions", SiteConditions, qos.SITE_CONDITIONS_QOS, "on_conditions"),
    (rf"/{_TOKEN}/site_plan", SitePlan, qos.SITE_PLAN_QOS, "on_site_plan"),
    (rf"/{_TOKEN}/site_report", SiteReport, qos.SITE_REPORT_QOS, "on_site_report"),
)
DISCOVERY_PERIOD_S = 1.0


def type_name(msg_type: type) -> str:
    """``tasched_interfaces/msg/SitePlan`` for the class, as discovery names types."""
    module = msg_type.__module__.split(".")[0]
    return f"{module}/msg/{msg_type.__name__}"


class Listener:
    """One ROS node feeding a :class:`MonitorState`; ``close()`` ends it."""

    def __init__(self, state: MonitorState, domain_id: int | None = None) -> None:
        self.state = state
        self.ros = RosHarness("tasched_monitor", domain_id=domain_id)
        self.subscribed: set[str] = set()
        self._subscribe(
            names.PLAN_STATISTICS_TOPIC,
            PlanStatistics,
            qos.PLAN_STATISTICS_QOS,
            state.on_plan_statistics,
        )
        self._subscribe(names.CLOCK_TOPIC, Clock, qos.CLOCK_QOS, state.on_clock)
        # discovery runs on the executor's thread, which owns every subscription of the node
        self.ros.node.create_timer(DISCOVERY_PERIOD_S, self.discover)

    def _subscribe(self, topic: str, msg_type: type, profile, fold: Callable) -> None:
        self.subscribed.add(topic)
        self.ros.node.create_subscription(
            msg_type, topic, lambda msg: fold(msg, time.monotonic()), profile
        )

    def discover(self) -> None:
        for topic, types in self.ros.node.get_topic_names_and_types():
            if topic in self.subscribed:
                continue
            for pattern, msg_type, profile, method in PATTERNS:
                if re.fullmatch(pattern, topic) and type_name(msg_type) in types:
                    self._subscribe(topic, msg_type, profile, getattr(self.state, method))
                    break

    def close(self) -> None:
        self.ros.close()
