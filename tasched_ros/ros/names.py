"""Topic, service and action names of the graph, in one place (see docs/interfaces.md).

Sites and telescopes are ROS name tokens (``[a-z][a-z0-9_]*``): a site is the namespace
``/<site>``, a telescope the namespace ``/<site>/<telescope>``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

_TOKEN = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def check_token(kind: str, value: str) -> str:
    """Return ``value`` if it is a valid ROS name token, else raise ValueError naming ``kind``."""
    if not _TOKEN.match(value) or "__" in value:
        raise ValueError(
            f"{kind} name {value!r} is not a ROS name token ([A-Za-z][A-Za-z0-9_]*, no '__')"
        )
    return value


def site_ns(site: str) -> str:
    """Namespace of a site: ``/<site>``."""
    return "/" + check_token("site", site)


def telescope_ns(site: str, telescope: str) -> str:
    """Namespace of a telescope: ``/<site>/<telescope>``."""
    return f"{site_ns(site)}/{check_token('telescope', telescope)}"


def site_plan_topic(site: str) -> str:
    """SitePlan topic of a site."""
    return f"{site_ns(site)}/site_plan"


def site_report_topic(site: str) -> str:
    """SiteReport topic of a site."""
    return f"{site_ns(site)}/site_report"


def site_conditions_topic(site: str) -> str:
    """SiteConditions topic of a site."""
    return f"{site_ns(site)}/conditions"


def queue_topic(site: str, telescope: str) -> str:
    """TelescopeQueue topic of a telescope."""
    return f"{telescope_ns(site, telescope)}/queue"


def status_topic(site: str, telescope: str) -> str:
    """TelescopeStatus topic of a telescope."""
    return f"{telescope_ns(site, telescope)}/status"


def result_topic(site: str, telescope: str) -> str:
    """ObservationResult topic of a telescope."""
    return f"{telescope_ns(site, telescope)}/result"


def set_state_service(site: str, telescope: str) -> str:
    """SetTelescopeState service of a telescope driver."""
    return f"{telescope_ns(site, telescope)}/set_state"


def execute_observation_action(site: str, telescope: str) -> str:
    """ExecuteObservation action of a telescope driver."""
    return f"{telescope_ns(site, telescope)}/execute_observation"


def get_site_plan_service(site: str) -> str:
    """GetSitePlan service of a site scheduler."""
    return f"{site_ns(site)}/site_scheduler/get_site_plan"


PLAN_STATISTICS_TOPIC = "/plan_statistics"
OBSERVATION_RESULTS_TOPIC = "/observation_results"
DIAGNOSTICS_TOPIC = "/diagnostics"
CLOCK_TOPIC = "/clock"
SUBMIT_TARGET_SERVICE = "/global_scheduler/submit_target"
CANCEL_TARGET_SERVICE = "/global_scheduler/cancel_target"
GET_TARGET_STATE_SERVICE = "/global_scheduler/get_target_state"
REPLAN_SERVICE = "/global_scheduler/replan"
#: The global scheduler's GetSitePlan: what it last sent a site (the pull of a site that
#: heard no plan, see tasched_ros.ros.liveness).
GLOBAL_GET_SITE_PLAN_SERVICE = "/global_scheduler/get_site_plan"
#: The global scheduler's diagnostics status, latched, once a wall second and at each plan.
HEARTBEAT_TOPIC = "/global_scheduler/heartbeat"
#: The sim clock's latched list of the nodes its start still waits for (an empty list once it
#: started): a site it names knows the graph does not see it (tasched_ros.ros.liveness).
CLOCK_WAITING_TOPIC = "/sim_clock/waiting_for"

GLOBAL_SCHEDULER_NODE = "global_scheduler"
SITE_SCHEDULER_NODE = "site_scheduler"  # in namespace /<site>
TELESCOPE_DRIVER_NODE = "telescope_driver"  # in namespace /<site>/<telescope>
WEATHER_NODE = "weather"
BAG_RECORDER_NODE = "bag_recorder"


@dataclass(frozen=True)
class Endpoint:
    """One row of the interface table: what docs/interfaces.md documents."""

    kind: str  # "topic", "service" or "action"
    pattern: str  # name with <site>/<telescope> placeholders
    type: str  # ROS type name
    qos: str  # name of the constant in tasched_ros.ros.qos ("" for services/actions)


ENDPOINTS: tuple[Endpoint, ...] = (
    Endpoint("topic", "/<site>/site_plan", "tasched_interfaces/msg/SitePlan", "SITE_PLAN_QOS"),
    Endpoint(
        "topic", "/plan_statistics", "tasched_interfaces/msg/PlanStatistics", "PLAN_STATISTICS_QOS"
    ),
    Endpoint(
        "topic",
        "/<site>/<telescope>/queue",
        "tasched_interfaces/msg/TelescopeQueue",
        "TELESCOPE_QUEUE_QOS",
    ),
    Endpoint(
        "topic",
        "/<site>/<telescope>/status",
        "tasched_interfaces/msg/TelescopeStatus",
        "TELESCOPE_STATUS_QOS",
    ),
    Endpoint(
        "topic",
        "/<site>/<telescope>/result",
        "tasched_interfaces/msg/ObservationResult",
        "TELESCOPE_RESULT_QOS",
    ),
    Endpoint(
        "topic",
        "/observation_results",
        "tasched_interfaces/msg/ObservationResult",
        "OBSERVATION_RESULTS_KEPT_QOS",
    ),
    Endpoint(
        "topic", "/<site>/site_report", "tasched_interfaces/msg/SiteReport", "SITE_REPORT_QOS"
    ),
    Endpoint(
        "topic",
        "/<site>/conditions",
        "tasched_interfaces/msg/SiteConditions",
        "SITE_CONDITIONS_QOS",
    ),
    Endpoint("topic", "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "DIAGNOSTICS_QOS"),
    Endpoint("topic", "/clock", "rosgraph_msgs/msg/Clock", "CLOCK_QOS"),
    Endpoint(
        "topic", CLOCK_WAITING_TOPIC, "diagnostic_msgs/msg/DiagnosticStatus", "CLOCK_WAITING_QOS"
    ),
    Endpoint(
        "topic", HEARTBEAT_TOPIC, "diagnostic_msgs/msg/DiagnosticArray", "HEARTBEAT_QOS"
    ),
    Endpoint(
        "service", "/global_scheduler/submit_target", "tasched_interfaces/srv/SubmitTarget", ""
    ),
    Endpoint(
        "service", CANCEL_TARGET_SERVICE, "tasched_interfaces/srv/CancelTarget", ""
    ),
    Endpoint(
        "service", GET_TARGET_STATE_SERVICE, "tasched_interfaces/srv/GetTargetState", ""
    ),
    Endpoint("service", "/global_scheduler/replan", "tasched_interfaces/srv/Replan", ""),
    Endpoint(
        "service", GLOBAL_GET_SITE_PLAN_SERVICE, "tasched_interfaces/srv/GetSitePlan", ""
    ),
    Endpoint(
        "service",
        "/<site>/site_scheduler/get_site_plan",
        "tasched_interfaces/srv/GetSitePlan",
        "",
    ),
    Endpoint(
        "service",
        "/<site>/<telescope>/set_state",
        "tasched_interfaces/srv/SetTelescopeState",
        "",
    ),
    Endpoint(
        "action",
        "/<site>/<telescope>/execute_observation",
        "tasched_interfaces/action/ExecuteObservation",
        "",
    ),
)
