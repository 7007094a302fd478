"""``/<site>/<tel>/telescope_driver``: a mock telescope executing its queue on the ROS clock.

Every time in a result comes from :mod:`tasched_ros.core.telescope.execution`
(``next_visit`` on the queue, ``plan_visit`` timing, ``judge`` quality) evaluated at the
visit's own instants, never at the moment a callback happened to run: a night through the
graph then records exactly what the offline simulator records. The ROS clock only decides
*when* a result is published.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from tasched_interfaces.action import ExecuteObservation
from tasched_interfaces.msg import ObservationResult, SiteConditions, TelescopeQueue
from tasched_interfaces.msg import TelescopeStatus as Status
from tasched_interfaces.srv import SetTelescopeState

from tasched_ros.core.model import ObservationRecord, ObservationTask
from tasched_ros.core.sky.astro import altaz_deg
from tasched_ros.core.telescope.execution import (
    Conditions,
    Mount,
    SkyLimits,
    Visit,
    aborted,
    judge,
    next_visit,
    plan_visit,
)
from tasched_ros.nodes.common import (
    OK,
    TICK_S,
    WARN,
    Diagnostics,
    declare_run_config,
    horizon_of,
    now_s,
    steady_timer,
)
from tasched_ros.ros import names, qos
from tasched_ros.ros.convert import record_to_msg, task_from_msg
from tasched_ros.ros.params import ParameterError, declare
from tasched_ros.ros.runner import run_nodes
from tasched_ros.ros.timeconv import from_time_msg
from tasched_ros.ros.validate import conditions_problem, queue_problem, task_problem

STATE_NAMES = {v: k for k, v in vars(Status).items() if k.isupper() and isinstance(v, int)}
OUT_OF_SERVICE = (Status.FAULT, Status.OFFLINE)
#: Feedback phases of ExecuteObservation, as fractions of the visit.
PHASES = ("slew", "settle", "expose", "readout")


@dataclass
class Step:
    """The visit in hand: chosen by ``next_visit``; ``started`` once its slew began."""

    task: ObservationTask
    visit: Visit
    started: bool = False
    exposing: bool = False
    condition: Conditions | None = None

    @property
    def begin(self) -> float:
        return self.visit.start - self.visit.slew_s


class TelescopeDriver(Node):
    """Mock driver of one telescope; see the module docstring and docs/interfaces.md."""

    def __init__(self, **kwargs) -> None:
        super().__init__(names.TELESCOPE_DRIVER_NODE, **kwargs)
        self.config = declare_run_config(
            self, ("inputs", "horizon", "visibility", "quality", "weather"))
        site_name = declare(self, "site", "", "site name (as in the site table)")
        tel_name = declare(self, "telescope", "", "telescope name within the site")
        self.site = next((s for s in self.config.sites() if s.name == site_name), None)
        if self.site is None:
            raise ParameterError(self.get_name(), "site", f"no site {site_name!r} in the config")
        self.telescope = next((t for t in self.site.telescopes if t.name == tel_name), None)
        if self.telescope is None:
            raise ParameterError(
                self.get_name(), "telescope", f"no telescope {tel_name!r} at {site_name}"
            )
        self.default_conditions = Conditions(True, 0.0, self.config.weather.seeing_median_arcsec)
        self.limits = SkyLimits(self.site, self.config.visibility)  # checked before exposing
        self.queue: list[ObservationTask] = []
        self.epoch = 0  # (epoch, revision) of the queue held: queues are ordered by the pair
        self.revision = 0
        self.sequence = 0  # status messages published
        self.plan_id = ""
        self.horizon_start = math.nan
        self.mount = Mount()
        self.done: set[str] = set()
        self.step: Step | None = None
        self.state = Status.IDLE
        self.reason = "waiting for a queue"
        self.conditions: list[tuple[float, Conditions]] = []
        self.dome_open = True
        self.goal_active = False
        self.n_results = 0

        site, tel = self.site.name, self.telescope.name
        self.status_pub = self.create_publisher(
            Status, names.status_topic(site, tel), qos.TELESCOPE_STATUS_QOS
        )
        self.result_pub = self.create_publisher(
            ObservationResult, names.result_topic(site, tel), qos.TELESCOPE_RESULT_QOS
        )
        serial = MutuallyExclusiveCallbackGroup()  # queue execution: one callback at a time
        self.create_subscription(
            TelescopeQueue,
            names.queue_topic(site, tel),
            self.on_queue,
            qos.TELESCOPE_QUEUE_QOS,
            callback_group=serial,
        )
        self.create_subscription(
            SiteConditions,
            names.site_conditions_topic(site),
            self.on_conditions,
            qos.SITE_CONDITIONS_QOS,
            callback_group=serial,
        )
        self.create_service(
            SetTelescopeState,
            names.set_state_service(site, tel),
            self.on_set_state,
            callback_group=serial,
        )
        self.tick_timer = self.create_timer(TICK_S, self.tick, callback_group=serial)
        self.status_timer = steady_timer(self, 10.0, self.publish_status)
        self.action_server = ActionServer(
            self,
            ExecuteObservation,
            names.execute_observation_action(site, tel),
            self.execute,
            goal_callback=self.on_goal,
            cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup(),
        )
        self.diagnostics = Diagnostics(self, self.diagnose)
        self.publish_status()
        self.get_logger().info(f"driver of {site}/{tel} ready")

    # -- inputs ---------------------------------------------------------------------------

    def on_queue(self, msg: TelescopeQueue) -> None:
        problem = queue_problem(msg, self.site.name, self.telescope.name, self.telescope.filters)
        if not problem and (msg.epoch, msg.revision) <= (self.epoch, self.revision):
            problem = (  # a stale latched copy, or a repeat
                f"revision={msg.revision} of epoch={msg.epoch} is not after the held "
                f"revision {self.revision} of epoch {self.epoch}"
            )
        if not self.diagnostics.accept("queue", problem):
            return
        tasks = [task_from_msg(t) for t in msg.tasks]
        if tasks:
            start = horizon_of(self.config, min(t.start for t in tasks)).start
            if start != self.horizon_start:  # a new horizon: the simulator starts afresh too
                self.horizon_start = start
                self.mount = Mount(free_at=start)
        self.queue, self.plan_id = tasks, msg.plan_id
        self.epoch, self.revision = msg.epoch, msg.revision
        step = self.step
        if step is not None and step.started:
            if all(t.task_id != step.task.task_id for t in tasks):
                self.abort(f"task {step.task.task_id} not in queue revision {msg.revision}")
        elif step is not None:
            self.step = None  # not begun: choose again from the new queue
        self.tick()

    def on_conditions(self, msg: SiteConditions) -> None:
        if not self.diagnostics.accept("conditions", conditions_problem(msg, self.site.name)):
            return
        stamp = from_time_msg(msg.header.stamp)
        cond = Conditions(bool(msg.dome_open), msg.cloud_fraction, msg.seeing_arcsec)
        self.conditions = [c for c in self.conditions if c[0] < stamp][-500:] + [(stamp, cond)]
        was_open, self.dome_open = self.dome_open, cond.dome_open
        if was_open and not cond.dome_open:
            if self.step is not None and self.step.started:
                self.abort("dome closed", at=stamp)
            self.set_state(Status.CLOSED, "dome closed")
        elif cond.dome_open and self.state == Status.CLOSED:
            self.set_state(Status.IDLE, "dome open")
        self.tick()

    def condition_at(self, t: float) -> Conditions | None:
        """The conditions of ``t``'s slot; None while that slot's report is still due."""
        if not self.conditions:
            return self.default_conditions
        horizon = horizon_of(self.config, t)
        slot = horizon.start + (t - horizon.start) // horizon.slot_s * horizon.slot_s
        latest = [c for s, c in self.conditions if s <= t]
        if self.conditions[-1][0] < slot and now_s(self) < slot + horizon.slot_s:
            return None  # the report of this slot is on its way
        return latest[-1] if latest else self.default_conditions

    # -- execution ------------------------------------------------------------------------

    def tick(self) -> None:
        """Advance the queue to the current ROS time; publish what finished."""
        if self.goal_active or self.state in (*OUT_OF_SERVICE, Status.CLOSED):
            return
        now = now_s(self)
        while True:
            if self.step is None:
                chosen = next_visit(
                    self.queue, self.telescope, self.mount, self.done, limits=self.limits
                )
                if chosen is None:
                    self.set_state(Status.IDLE, "queue done" if self.queue else "no queue")
                    return
                self.step = Step(*chosen)
            step = self.step
            if now < step.begin:
                self.set_state(Status.IDLE, f"next task {step.task.task_id} at {step.begin:.0f}")
                return
            if not step.started:  # announced even when the clock jumped past the slew
                step.started = True
                self.done.add(step.task.task_id)
                if step.visit.slew_s > 0:
                    self.set_state(Status.SLEWING, f"slewing to field {step.task.field_id}")
            if now < step.visit.start:
                return
            if step.condition is None:
                cond = self.condition_at(step.visit.start)
                if cond is None:
                    return
                step.condition = cond
                if step.task.reserve and not cond.dome_open:
                    self.step = None  # a spare is not reported as skipped
                    continue
                if cond.dome_open and step.visit.n_exposures > 0:
                    self.mount.pointing = (step.task.ra_deg, step.task.dec_deg)
                    self.mount.free_at = step.visit.end
                else:
                    self.mount.free_at = max(self.mount.free_at, step.visit.start)
            if not step.exposing and step.condition.dome_open and step.visit.n_exposures > 0:
                step.exposing = True
                self.set_state(Status.EXPOSING, f"exposing field {step.task.field_id}")
            if now < step.visit.end:
                return
            self.publish_result(self.judged(step))
            self.step = None

    def judged(self, step: Step) -> ObservationRecord:
        cond = step.condition or self.condition_at(step.visit.start) or self.default_conditions
        return judge(
            self.site,
            self.telescope,
            [step.task],
            [step.visit],
            [cond],
            quality=self.config.quality,
        )[0]

    def abort(self, reason: str, at: float | None = None) -> None:
        """Stop the visit in hand at ``at`` (default now): an ABORTED result if it had begun."""
        step, self.step = self.step, None
        if step is None or not step.started:
            return
        at = now_s(self) if at is None else at
        if step.begin >= at:  # it had not begun at that instant: as offline, it never ran
            self.done.discard(step.task.task_id)
            return
        self.publish_result(aborted(self.judged(step), at, reason))

    def publish_result(self, record: ObservationRecord) -> ObservationResult:
        msg = record_to_msg(record)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.site.name
        self.result_pub.publish(msg)
        self.n_results += 1
        return msg

    # -- state ----------------------------------------------------------------------------

    def set_state(self, state: int, reason: str) -> None:
        if (state, reason) != (self.state, self.reason):
            self.state, self.reason = state, reason
            self.publish_status()

    def publish_status(self) -> None:
        ra, dec = self.mount.pointing
        alt = az = math.nan
        if not math.isnan(ra):
            alt_a, az_a = altaz_deg(self.site, ra, dec, now_s(self))
            alt, az = float(alt_a), float(az_a)
        msg = Status(
            site=self.site.name,
            telescope=self.telescope.name,
            state=self.state,
            current_task_id=self.step.task.task_id if self.step and self.step.started else "",
            ra_deg=float(ra),
            dec_deg=float(dec),
            alt_deg=alt,
            az_deg=az,
            queue_epoch=self.epoch,
            queue_revision=self.revision,
            sequence=self.sequence + 1,
            reason=self.reason,
        )
        self.sequence += 1
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.site.name
        self.status_pub.publish(msg)

    def on_set_state(self, request, response):
        response.previous_state = self.state
        me = (self.site.name, self.telescope.name)
        if (request.site, request.telescope) != me:
            response.reason = f"this is {me[0]}/{me[1]}, not {request.site}/{request.telescope}"
            return response
        if request.state not in (Status.IDLE, *OUT_OF_SERVICE):
            name = STATE_NAMES.get(request.state, "unknown")
            response.reason = (
                f"state {request.state} ({name}) cannot be requested; use IDLE, FAULT or OFFLINE"
            )
            return response
        name = STATE_NAMES[request.state]
        if request.state == Status.IDLE and self.state not in OUT_OF_SERVICE:
            response.reason = (
                f"telescope is {STATE_NAMES[self.state]}, already in service: IDLE clears FAULT "
                "or OFFLINE only (OFFLINE aborts an exposure)"
            )
            return response
        reason = request.reason or f"set_state {name}"
        if request.state in OUT_OF_SERVICE:
            self.abort(f"telescope {self.telescope.name} {name.lower()}: {reason}")
            self.set_state(request.state, reason)
        else:
            self.mount.free_at = max(self.mount.free_at, now_s(self))
            self.set_state(Status.IDLE if self.dome_open else Status.CLOSED, reason)
            self.tick()
        response.success = True
        response.reason = f"now {STATE_NAMES[self.state]}"
        return response

    # -- ExecuteObservation ---------------------------------------------------------------

    def on_goal(self, goal) -> GoalResponse:
        problem = task_problem(
            goal.task, self.site.name, self.telescope.name, self.telescope.filters
        )
        if not self.diagnostics.accept("execute_observation goal", problem):
            return GoalResponse.REJECT
        busy = self.goal_active or self.state != Status.IDLE or (self.step and self.step.started)
        if busy:
            self.get_logger().warn(f"goal refused: telescope {STATE_NAMES[self.state]}")
            return GoalResponse.REJECT
        self.goal_active = True
        return GoalResponse.ACCEPT

    def execute(self, goal_handle):
        """Run one task outside the queue on the ROS clock, with phase feedback."""
        try:
            return self._execute(goal_handle)
        finally:
            self.goal_active = False

    def _execute(self, goal_handle):
        task = task_from_msg(goal_handle.request.task)
        now = now_s(self)
        visit = plan_visit(task, self.telescope, self.mount.pointing, now=now, limits=self.limits)
        step = Step(task, visit, started=True)
        begin, tel = step.begin, self.telescope
        marks = (
            visit.start - tel.settle_s * (visit.slew_s > 0),
            visit.start,
            visit.end - tel.readout_s * (visit.n_exposures > 0),
            visit.end,
        )
        last_phase = ""
        while (now := now_s(self)) < visit.end:
            if goal_handle.is_cancel_requested:
                record = aborted(self.judged(step), now, "cancelled")
                goal_handle.canceled()
                return ExecuteObservation.Result(result=self.publish_result(record))
            phase = PHASES[sum(now >= m for m in marks[:3])]
            if phase != last_phase:
                last_phase = phase
                state = Status.SLEWING if phase in PHASES[:2] else Status.EXPOSING
                self.set_state(state, f"action: {phase} field {task.field_id}")
                progress = min(1.0, max(0.0, (now - begin) / max(visit.end - begin, 1e-9)))
                goal_handle.publish_feedback(
                    ExecuteObservation.Feedback(progress=progress, state=state, phase=phase)
                )
            time.sleep(0.002)
        step.condition = self.condition_at(visit.start) or self.default_conditions
        if visit.n_exposures > 0:
            self.mount.pointing = (task.ra_deg, task.dec_deg)
            self.mount.free_at = max(self.mount.free_at, visit.end)
        goal_handle.publish_feedback(
            ExecuteObservation.Feedback(progress=1.0, state=Status.EXPOSING, phase="readout")
        )
        msg = self.publish_result(self.judged(step))
        goal_handle.succeed()
        self.set_state(Status.IDLE, f"action {task.task_id} done")
        return ExecuteObservation.Result(result=msg)

    def diagnose(self):
        level = WARN if self.state in OUT_OF_SERVICE else OK
        return (
            level,
            f"{STATE_NAMES[self.state]}: {self.reason}",
            {
                "queue_revision": self.revision,
                "plan_id": self.plan_id,
                "tasks_in_queue": len(self.queue),
                "tasks_done": len(self.done),
                "results_published": self.n_results,
            },
        )


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``tasched-telescope-driver`` (``-r __ns:=/<site>/<tel>``)."""
    return run_nodes(lambda: [TelescopeDriver()], args)


if __name__ == "__main__":
    raise SystemExit(main())
