"""A stub node that echoes every tasched_interfaces type back over DDS.

Run as ``python -m tasched_ros.testing.echo``.

Used by the contract tests to prove that every message, service and action
of the contract crosses a process boundary intact. In the node's namespace it offers:

* topics ``in/<type>`` (reliable, volatile, depth ``depth``) echoed to ``out/<type>`` (latched);
* services ``srv/<type>``: the response's ``reason`` is ``repr(request)``, other fields are
  derived from the request (GetSitePlan returns the last SitePlan received on ``in/site_plan``);
* action ``execute_observation``: four feedback phases, then a COMPLETED ObservationResult
  built from the goal task and the ``airmass``/``seeing_arcsec`` parameters.
"""

from __future__ import annotations

import re
import time
from collections.abc import Sequence

from rclpy.action import ActionServer
from rclpy.node import Node
from tasched_interfaces import msg as tmsg
from tasched_interfaces import srv as tsrv
from tasched_interfaces.action import ExecuteObservation

from tasched_ros.ros import qos
from tasched_ros.ros.params import declare
from tasched_ros.ros.runner import run_node

MESSAGE_TYPES = (
    tmsg.SkyField,
    tmsg.SchedulingBlock,
    tmsg.SitePlan,
    tmsg.ObservationTask,
    tmsg.TelescopeQueue,
    tmsg.TelescopeStatus,
    tmsg.ObservationResult,
    tmsg.SiteConditions,
    tmsg.SiteReport,
    tmsg.PlanStatistics,
)
SERVICE_TYPES = (tsrv.SubmitTarget, tsrv.Replan, tsrv.SetTelescopeState, tsrv.GetSitePlan)

#: (phase, TelescopeStatus state, progress) reported as action feedback.
PHASES = (
    ("slew", tmsg.TelescopeStatus.SLEWING, 0.25),
    ("settle", tmsg.TelescopeStatus.SLEWING, 0.5),
    ("expose", tmsg.TelescopeStatus.EXPOSING, 0.75),
    ("readout", tmsg.TelescopeStatus.EXPOSING, 1.0),
)


def snake(type_name: str) -> str:
    """``SitePlan`` -> ``site_plan``: the topic/service token of a type."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", type_name).lower()


class EchoNode(Node):
    """Echo every contract type; see the module docstring."""

    def __init__(self) -> None:
        super().__init__("tasched_echo")
        self.depth = declare(
            self, "depth", 10, "depth of the in/* subscriptions", int_range=(1, 1000)
        )
        self.airmass = declare(
            self, "airmass", 1.2, "airmass reported in action results", float_range=(1.0, 10.0)
        )
        self.seeing_arcsec = declare(
            self,
            "seeing_arcsec",
            1.1,
            "seeing reported in action results",
            float_range=(0.1, 10.0),
        )
        self.phase_s = declare(
            self, "phase_s", 0.02, "seconds spent in each action phase", float_range=(0.0, 5.0)
        )
        self.label = declare(self, "label", "echo", "free text, for tests of params files")
        self.echo_publishers = {}
        self.echo_subscriptions = []
        for msg_type in MESSAGE_TYPES:
            token = snake(msg_type.__name__)
            pub = self.create_publisher(msg_type, f"out/{token}", qos.latched())
            self.echo_publishers[msg_type] = pub
            self.echo_subscriptions.append(
                self.create_subscription(
                    msg_type,
                    f"in/{token}",
                    self._make_echo(msg_type, pub),
                    qos.reliable_stream(self.depth),
                )
            )
        self.last_site_plan = tmsg.SitePlan()
        self.telescope_state = tmsg.TelescopeStatus.CLOSED
        self.echo_services = [
            self.create_service(tsrv.SubmitTarget, "srv/submit_target", self._submit_target),
            self.create_service(tsrv.Replan, "srv/replan", self._replan),
            self.create_service(
                tsrv.SetTelescopeState, "srv/set_telescope_state", self._set_telescope_state
            ),
            self.create_service(tsrv.GetSitePlan, "srv/get_site_plan", self._get_site_plan),
        ]
        self.action_server = ActionServer(
            self, ExecuteObservation, "execute_observation", self._execute
        )
        self.get_logger().info(
            f"echoing {len(MESSAGE_TYPES)} message, {len(SERVICE_TYPES)} service and 1 action "
            f"types in namespace '{self.get_namespace()}' (depth={self.depth}, "
            f"label={self.label!r})"
        )

    def _make_echo(self, msg_type, pub):
        def echo(message) -> None:
            if msg_type is tmsg.SitePlan:
                self.last_site_plan = message
            pub.publish(message)

        return echo

    def _submit_target(self, request, response):
        response.accepted = True
        response.reason = repr(request)
        response.target_id = (request.target_id or "target") + "-echo"
        return response

    def _replan(self, request, response):
        response.accepted = True
        response.reason = repr(request)
        response.plan_id = f"echo-{request.start.sec}-{int(request.from_now)}"
        return response

    def _set_telescope_state(self, request, response):
        response.success = True
        response.reason = repr(request)
        response.previous_state = self.telescope_state
        self.telescope_state = request.state
        return response

    def _get_site_plan(self, request, response):
        response.found = self.last_site_plan.site == request.site
        response.plan = self.last_site_plan if response.found else tmsg.SitePlan()
        return response

    def _execute(self, goal_handle):
        task = goal_handle.request.task
        for phase, state, progress in PHASES:
            feedback = ExecuteObservation.Feedback(progress=progress, state=state, phase=phase)
            goal_handle.publish_feedback(feedback)
            time.sleep(self.phase_s)
        goal_handle.succeed()
        result = tmsg.ObservationResult(
            task_id=task.task_id,
            block_id=task.block_id,
            field_id=task.field.id,
            site=task.site,
            telescope=task.telescope,
            start=task.start,
            end=task.end,
            outcome=tmsg.ObservationResult.COMPLETED,
            airmass=self.airmass,
            seeing_arcsec=self.seeing_arcsec,
            sky_brightness_mag_arcsec2=21.0,
            limiting_mag_5sigma=20.5,
            quality_ok=True,
            reason=f"echo of {task.task_id}",
        )
        result.header.stamp = self.get_clock().now().to_msg()
        result.header.frame_id = task.site
        return ExecuteObservation.Result(result=result)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``tasched-echo``."""
    return run_node(EchoNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
