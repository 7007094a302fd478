"""``/global_scheduler``: plans every horizon for all sites, keeps the ledger, applies feedback.

It drives the same :class:`~tasched_ros.core.loop.survey_loop.SurveyLoop` as the offline
simulator: ``plan`` ahead of time -- at start-up for the first horizon (once /clock runs, in
simulation), as soon as the previous one closed for the next --; when the ROS clock reaches the
horizon start it publishes one SitePlan per site and the PlanStatistics (the sim clock holds at
the horizon start until it sees them), ingests results, and at the horizon end -- once the
:class:`~tasched_ros.core.loop.closing.ClosingRule` says so -- ``close`` folds the plan into the
feedback weights, the survey metrics and the summary. All ledger work (and the planning,
which reads it) runs in one worker thread: SQLite stays single-threaded, the executor never
blocks, and results are stored in the order they arrived, before the feedback that needs them.

A managed node (:mod:`tasched_ros.ros.managed`): configure loads the config, opens the ledger
and creates the endpoints, cleanup closes the ledger; while inactive (paused) the horizon
state machine stands still (no plan computed or sent), SubmitTarget and Replan are refused and
targets do not expire, but results are still stored: nothing done is lost.
"""

from __future__ import annotations

import json
import math
import threading
import time
import uuid
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import JumpThreshold
from rclpy.duration import Duration
from tasched_interfaces.msg import ObservationResult, PlanStatistics, SitePlan, SiteReport
from tasched_interfaces.srv import (
    CancelTarget,
    GetSitePlan,
    GetTargetState,
    Replan,
    SubmitTarget,
)

from tasched_ros.core.inputs.plan_io import stats_dict
from tasched_ros.core.loop.closing import ClosingRule, report_is_final
from tasched_ros.core.loop.replan import (
    ReplanWatch,
    replan_horizon,
    replan_number,
)
from tasched_ros.core.loop.survey_loop import PlannedHorizon, SurveyLoop, plan_id_for
from tasched_ros.core.loop.targets import Refused, RunningPlan, TargetBook
from tasched_ros.core.model import Horizon, ObservationRecord, Outcome
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.core.survey.summary import read_summary, write_summary
from tasched_ros.core.survey.targets import Target
from tasched_ros.nodes.common import (
    OK,
    WARN,
    Diagnostics,
    KeptPublisher,
    declare_run_config,
    now_s,
    steady_timer,
)
from tasched_ros.ros import names, qos
from tasched_ros.ros.convert import block_to_msg, record_from_msg, stats_to_msg
from tasched_ros.ros.managed import ManagedNode
from tasched_ros.ros.params import declare
from tasched_ros.ros.runner import request_restart, run_nodes
from tasched_ros.ros.target_msgs import target_from_request, target_to_msg
from tasched_ros.ros.timeconv import from_time_msg, to_time_msg
from tasched_ros.ros.validate import report_problem, result_problem, target_problem

#: Wall seconds between steps when nothing else wakes one (ROS time moving, a job ending).
STEP_FALLBACK_S = 1.0


@dataclass
class HorizonWork:
    """One horizon in progress: its plan(s) and what the sites reported."""

    day: int
    horizon: Horizon
    plan: PlannedHorizon | None = None  # the last plan sent (a replan's after it)
    end_seen_wall: float = math.nan
    reported_missed: set[str] = field(default_factory=set)


class GlobalScheduler(ManagedNode):
    """The global level; see the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__(names.GLOBAL_SCHEDULER_NODE, **kwargs)

    def configure(self) -> None:
        """Read the parameters, open the ledger, create the endpoints."""
        self.config = cfg = declare_run_config(self)
        ledger_path = declare(self, "ledger_path", "", "ledger SQLite path ('' = in memory)")
        self.run_dir = declare(self, "run_dir", "", "where summary.json goes ('' = nowhere)")
        days = declare(
            self, "days", 0, "horizons to run (0 = simulation.days)", int_range=(0, 3660)
        )
        self.days = days or cfg.simulation.days
        self.exit_when_done = declare(self, "exit_when_done", False, "exit after the last day")
        self.silent_after_s = declare(
            self, "site_silent_after_s", 30.0,
            "wall seconds without a SiteReport (sites send one at least every report_period_s) "
            "after which a site counts as silent: no telescope of it in a replan (0 = never)",
            float_range=(0.0, 86400.0),
        )
        self.report_wall: dict[str, float] = {}  # when each site's last report came (wall)
        self.silent: set[str] = set()
        self.closing = ClosingRule(
            report_timeout_s=declare(
                self,
                "report_timeout_s",
                1800.0,
                "sim seconds after a horizon end to wait for final site reports",
                float_range=(0.0, 86400.0),
            ),
            report_wall_timeout_s=declare(
                self,
                "report_wall_timeout_s",
                120.0,
                "wall seconds after a horizon end to wait for final site reports",
                float_range=(0.0, 3600.0),
            ),
            settle_s=declare(
                self,
                "settle_s",
                0.5,
                "wall seconds without new results before closing a horizon",
                float_range=(0.0, 60.0),
            ),
        )
        self.sites = cfg.sites()
        self.fields = cfg.fields()
        self.filters = {f for s in self.sites for t in s.telescopes for f in t.filters}
        # what a result must name to be stored: a site/telescope of the run, a field of the
        # catalogue, a block of a plan sent (docs/interfaces.md, "Validation")
        self.telescopes = {s.name: {t.name for t in s.telescopes} for s in self.sites}
        self.field_ids = set(self.fields.ids.tolist())
        self.sent_blocks: set[str] = set()
        # blocks of the running horizon with a good result stored (the ledger worker adds to
        # it): closing waits until it holds every block the sites' final reports call completed
        self.good_blocks: set[str] = set()
        self.good_lock = threading.Lock()
        self.worker = ThreadPoolExecutor(1, thread_name_prefix="ledger")
        self.resources.callback(self.worker.shutdown, wait=True)
        self.ledger: Ledger = self.worker.submit(Ledger, ledger_path or ":memory:").result()
        self.resources.callback(self.worker.submit, self.ledger.close)  # closed before that
        self.loop = SurveyLoop(cfg, self.ledger, sites=self.sites, fields=self.fields)
        # a restart on the same ledger goes on with the first day it has not closed
        first = self.worker.submit(self.loop.resume, self.days).result()
        self.work = HorizonWork(first, cfg.horizon_at(min(first, self.days - 1)))
        self.good_blocks = self.worker.submit(self.stored_good_blocks, self.work.horizon).result()
        # ... with that day's last re-plan, if it had one: sent again as it was, not replanned
        self.resumed_replan = (self.worker.submit(self.loop.latest_replan, first).result()
                               if first < self.days else None)
        self.watch = ReplanWatch(self.sites)  # automatic re-plans (the replan section)
        self.planning_for: dict[str, int] = {}  # telescopes the plan being made counts on
        self.planning_at = self.work.horizon.start  # ... and the sim instant it was decided
        self.due_seen_wall = math.inf  # wall time a re-plan was first found due
        self.phase = "wait"  # wait -> planning -> ready -> running -> closing -> wait ... -> done
        self.ready: PlannedHorizon | None = None
        self.replanning = False  # a Replan's plan goes out at once, not at the horizon start
        self.pending: Future | None = None
        self.reports: dict[str, SiteReport] = {}
        self.days_summary, self.all_stats = self.closed_days(first)
        if first:
            self.get_logger().info(f"resuming on day {first + 1}: the ledger closed the "
                                   f"{first} day(s) before")
        # targets of opportunity: reloaded from the ledger, planned into the running plan
        self.book: TargetBook = self.worker.submit(
            TargetBook, self.ledger, self.sites, survey=cfg.visibility, config=cfg.follow_up,
            fields=self.fields,
        ).result()
        self.revising = threading.Lock()  # revisions go out from the services and the worker
        self.expiring: Future | None = None
        # the target services wait for the ledger worker (busy for a minute while it plans a
        # horizon): in their own group they never hold up results, reports or the plan pull
        self.target_group = MutuallyExclusiveCallbackGroup()
        self.n_results = 0
        self.n_stored = 0
        self.started = str(time.time_ns())  # this run, in the heartbeat: sites see a restart
        self.n_replans = replan_number(self.resumed_replan or "")
        self.last_replan_reason = ""
        self.last_input = time.monotonic()  # wall time of the last result or report heard
        self.last_news = -math.inf  # ... of the last result or report that changed something

        # each keeps its last plan: get_site_plan hands it to a site that did not hear it
        self.plan_pubs = {
            s.name: KeptPublisher(self, SitePlan, names.site_plan_topic(s.name), qos.SITE_PLAN_QOS)
            for s in self.sites
        }
        self.stats_pub = self.create_publisher(
            PlanStatistics, names.PLAN_STATISTICS_TOPIC, qos.PLAN_STATISTICS_QOS
        )
        self.create_subscription(
            ObservationResult,
            names.OBSERVATION_RESULTS_TOPIC,
            self.on_result,
            qos.OBSERVATION_RESULTS_KEPT_QOS,
        )
        for s in self.sites:
            self.create_subscription(
                SiteReport, names.site_report_topic(s.name), self.on_report, qos.SITE_REPORT_QOS
            )
        self.create_service(
            SubmitTarget, names.SUBMIT_TARGET_SERVICE, self.submit_target,
            callback_group=self.target_group,
        )
        self.create_service(Replan, names.REPLAN_SERVICE, self.replan)
        self.create_service(
            CancelTarget, names.CANCEL_TARGET_SERVICE, self.cancel_target,
            callback_group=self.target_group,
        )
        self.create_service(
            GetTargetState, names.GET_TARGET_STATE_SERVICE, self.target_state,
            callback_group=self.target_group,
        )
        self.target_timer = steady_timer(self, 1.0, self.expire_targets)
        self.create_service(
            GetSitePlan, names.GLOBAL_GET_SITE_PLAN_SERVICE, self.get_site_plan
        )
        # step() is event-driven: on every move of ROS time (a jump callback, run by the /clock
        # subscription's callback in this node's one mutually exclusive group: no second
        # subscription, no extra wake-up), when the worker ends a phase's job (a guard
        # condition), and once a wall second (real time moves without /clock; a held clock).
        # Polling at 50 Hz cost ~8 % of a core in the executor's wait-set rebuilds.
        self.step_guard = self.create_guard_condition(self.step)
        self.step_timer = steady_timer(self, STEP_FALLBACK_S, self.step)
        self.time_moved = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=Duration(nanoseconds=1), min_backward=None,
                          on_clock_change=False),
            post_callback=lambda _jump: self.step())
        self.resources.callback(self.time_moved.unregister)
        self.deaf_after_s = declare(
            self, "deaf_after_s", 0.0,
            "wall seconds with a /clock publisher in the graph but ROS time still 0 after which "
            "the process exits 75 for its supervisor to restart it (0 = never; tasched-night "
            "sets it when it starts a global scheduler again mid-night, the clock running)",
            float_range=(0.0, 3600.0))
        self.clock_seen_wall: float | None = None  # discovery first showed a /clock publisher
        if self.deaf_after_s:
            self.deaf_timer = steady_timer(self, 1.0, self.watch_clock)
        # the heartbeat: sites judge from it whether they hear the graph (ros/liveness.py)
        self.diagnostics = Diagnostics(self, self.diagnose, heartbeat=names.HEARTBEAT_TOPIC)
        self.get_logger().info(
            f"global scheduler: {len(self.sites)} sites, {len(self.fields)} fields, "
            f"{self.days} horizon(s) from {self.work.horizon.start:.0f}"
        )

    # -- the horizon state machine --------------------------------------------------------

    def on_config_changed(self, config) -> None:
        """A runtime change of the MILP weights or limits applies from the next plan on."""
        self.loop.reconfigure(config)

    def step(self) -> None:
        """Advance the day's phase; runs on the steady clock so it works while sim time holds."""
        if not self.active:
            return
        now = now_s(self)
        work = self.work
        # plan ahead: the history is complete once the last day closed. In simulation not before
        # /clock runs: the clock starts once every node subscribed, so planning no longer
        # competes for the two cores with the start-up of two dozen processes
        if self.phase == "wait" and work.day >= self.days:  # a restart after the last close
            self.finish()
        elif self.phase == "wait" and now > 0.0 and self.resumed_replan:
            self.get_logger().info(f"restarted mid-horizon: sending {self.resumed_replan} "
                                   "again as the ledger kept it")
            self.pending = self.phase_job(self.loop.reload, work.day, self.resumed_replan)
            self.phase, self.replanning, self.resumed_replan = "planning", True, None
            self.planning_at = now  # rate-limited from the restart on
        elif self.phase == "wait" and now > 0.0:
            self.start_plan(work.horizon, plan_id_for(work.horizon))
        elif self.phase == "planning" and self.pending.done():
            self.ready = self.take_pending()
            self.phase = "ready"
        if self.phase == "ready" and (now >= work.horizon.start or self.replanning):
            self.publish_plan(self.ready)
            self.ready, self.replanning = None, False
        elif self.phase == "running" and now < work.horizon.end:
            self.replan_when_due(now)
        elif self.phase == "running" and self.horizon_closed(now):
            self.pending = self.phase_job(self.loop.close, work.day, work.plan)
            self.phase = "closing"
        elif self.phase == "closing" and self.pending.done():
            with self.good_lock:
                self.good_blocks.clear()  # the next horizon's results come after its plan
            self.days_summary.append(self.take_pending().summary)
            self.write_run_files()  # a restarted global scheduler reads them back
            if work.day + 1 < self.days:
                self.work = HorizonWork(work.day + 1, self.config.horizon_at(work.day + 1))
                self.phase, self.n_replans = "wait", 0  # re-plans are numbered per horizon
            else:
                self.finish()

    def watch_clock(self) -> None:
        """Once a wall second: a participant that never hears the clock asks for a restart.

        A process started again after a crash can lose its shared-memory port to the dead
        one's and hear nothing while discovery (UDP) shows the clock's publisher; the sites
        keep their results meanwhile, so a restart loses nothing.
        """
        if now_s(self) > 0.0:  # it hears the clock: no more looks needed
            self.deaf_timer.cancel()
            return
        if not self.count_publishers(names.CLOCK_TOPIC):
            self.clock_seen_wall = None
            return
        wall = time.monotonic()
        self.clock_seen_wall = self.clock_seen_wall or wall
        if wall - self.clock_seen_wall > self.deaf_after_s:
            self.deaf_timer.cancel()
            reason = (f"ROS time stuck at 0 for {wall - self.clock_seen_wall:.0f} s while /clock "
                      "has a publisher: this participant hears nothing")
            self.get_logger().error(reason)
            request_restart(self.context, reason)

    def phase_job(self, fn, *args, **kwargs) -> Future:
        """Run a phase's job (plan, re-plan, close) in the worker; step() again once it ends."""
        future = self.worker.submit(fn, *args, **kwargs)
        future.add_done_callback(lambda _done: self.step_guard.trigger())
        return future

    def take_pending(self):
        future, self.pending = self.pending, None
        return future.result()

    def start_plan(self, horizon: Horizon, plan_id: str) -> None:
        """Plan the day's ``horizon`` in the worker, ahead of its start."""
        self.get_logger().info(f"planning {plan_id} (ahead of its horizon)")
        self.replanning = False
        self.planning_for, self.planning_at = {}, horizon.start
        self.pending = self.phase_job(self.loop.plan, self.work.day, horizon=horizon,
                                          plan_id=plan_id)
        self.phase = "planning"

    def begin_replan(self, t: float, reason: str, in_service: dict[str, int]) -> str:
        """Re-plan the rest of the running horizon from ``t``: the new plan's id, or ''.

        The same request and planning as the offline run's re-plans (:meth:`SurveyLoop.replan`,
        warm-started from the running plan, ``replan.deadline_s`` from now). The next automatic
        re-plan counts ``replan.min_interval_s`` from the sim instant ``t`` it was decided at,
        not from when its solve ended: both runs re-plan at the same instants.
        """
        request = self.loop.replan_request(self.work.day, t, self.n_replans + 1, reason,
                                           in_service)
        if request is None:
            return ""
        self.n_replans += 1
        self.planning_for, self.planning_at = in_service, t
        self.last_replan_reason = reason
        self.get_logger().info(f"planning {request.plan_id} (replan: {reason})")
        self.replanning = True
        self.pending = self.phase_job(self.loop.replan, self.work.day, request,
                                          self.work.plan,
                                          time.monotonic() + self.config.replan.deadline_s)
        self.phase = "planning"
        return request.plan_id

    def replan_when_due(self, now: float) -> None:
        """An automatic re-plan once the :class:`ReplanWatch` says one is due."""
        if not self.config.replan.enabled:
            return
        cfg = self.config.replan
        self.find_silent()
        trigger = self.watch.due(now, cfg, self.silent)
        if trigger is None:
            self.due_seen_wall = math.inf  # taken back (the instant's next report)
            return
        # results or reports still coming in: the re-plan's history reads the results, its
        # trigger every report of the instant (one report alone can make a re-plan the next
        # takes back: a telescope back as its dome shuts again), but a stream that never pauses
        # (live, many sites) holds it up 10 settle_s at most. Quiet counts from when it fell
        # due at the earliest: a loaded site's results of the last moments before the instant
        # may not have left yet (a 20-site night re-planned 0.47 s before one came in)
        wall = time.monotonic()
        self.due_seen_wall = min(self.due_seen_wall, wall)
        quiet_s = wall - max(self.last_news, self.due_seen_wall)
        if (quiet_s < self.closing.settle_s
                and wall - self.due_seen_wall < 10 * self.closing.settle_s):
            return
        self.due_seen_wall = math.inf
        # the instant it fell due, as the offline run finds it: the first since the running
        # plan, not since this node last looked (the sim clock holds just past that instant,
        # and a step there may come before the report that makes it due)
        at = self.watch.next_due(self.watch.planned_at, math.nextafter(now, math.inf), cfg)
        if at is not None:  # else a silent site's (wall time): due now
            trigger = self.watch.due(at, cfg, self.silent) or trigger
        at = now if at is None else at
        plan_id = self.begin_replan(at, trigger.reason, trigger.in_service)
        if not plan_id:  # the last block runs: nothing to re-plan, ask again no sooner
            self.watch.planned(trigger.in_service, at)
            return
        self.get_logger().warn(f"{plan_id}: {trigger.reason}")

    def publish_plan(self, planned: PlannedHorizon) -> None:
        plan, work = planned.plan, self.work
        work.plan = planned
        stamp = to_time_msg(plan.horizon.start)
        # the open targets go into the new plan (their follow-up blocks) before it is sent
        running = RunningPlan(plan.horizon, planned.planned.ephemeris, planned.forecast_open,
                              plan.plan_id)
        self.worker.submit(self.book.new_plan, running, now_s(self), self.in_service()).result()
        with self.revising:  # revision 0, or a restart's: what the sites hold, or the next
            for site in self.sites:
                self.publish_site_plan(site.name, stamp)
        stats = stats_to_msg(plan.stats, plan.plan_id)
        stats.header.stamp = stamp
        self.stats_pub.publish(stats)
        self.all_stats.append({"plan_id": plan.plan_id, **stats_dict(plan.stats)})
        s = plan.stats
        self.get_logger().info(
            f"plan {plan.plan_id}: {s.n_assigned} blocks, {s.status.name}, gap {s.gap:.1e}, "
            f"solve {s.solve_s:.2f} s"
        )
        self.phase = "running"
        self.watch.planned(self.planning_for, self.planning_at)
        self.watch.forecast(work.horizon, self.loop.weather(work.day, work.horizon)[1])
        self.diagnostics.publish()  # the heartbeat names the new plan at once

    def publish_site_plan(self, site: str, stamp) -> None:
        """The running plan's slice for ``site``, its follow-up blocks first, at its revision.

        The book numbers the revisions (kept across a restart); read before the blocks, so a
        change in between goes out under this number and again under its own, never skipped.
        """
        revision = self.book.revisions.get(site, 0)
        planned = self.work.plan
        plan = planned.plan
        priority = dict(zip(self.fields.ids.tolist(), self.fields.priority.tolist()))
        msg = SitePlan(
            site=site,
            plan_id=plan.plan_id,
            horizon_start=to_time_msg(plan.horizon.start),
            horizon_end=to_time_msg(plan.horizon.end),
            slot_s=plan.horizon.slot_s,
            block_s=plan.horizon.block_s,
            revision=revision,
        )
        msg.header.stamp = stamp
        follow_ups = self.book.blocks_for(site)
        msg.blocks = [
            block_to_msg(b, priority.get(b.field_id))
            for b in (*follow_ups, *plan.for_site(site))
        ]
        msg.reserve_blocks = [
            block_to_msg(b, priority.get(b.field_id)) for b in planned.reserves[site]
        ]
        self.sent_blocks.update(b.block_id for b in (*msg.blocks, *msg.reserve_blocks))
        self.field_ids.update(b.field_id for b in follow_ups)  # a target's results are valid
        self.plan_pubs[site].publish(msg)

    def publish_revisions(self, sites) -> None:
        """A new SitePlan revision for each of ``sites`` whose follow-up blocks changed."""
        if self.phase != "running" or self.work.plan is None:
            return  # the next plan carries them
        stamp = to_time_msg(now_s(self))
        with self.revising:
            for site in sorted(sites):
                self.publish_site_plan(site, stamp)
                self.get_logger().info(
                    f"{site}: plan {self.work.plan.plan.plan_id} revision "
                    f"{self.book.revisions.get(site, 0)} ({len(self.book.blocks_for(site))} "
                    "follow-up block(s))"
                )

    def in_service(self) -> dict[str, int]:
        """Telescopes each reporting site can use now (dome closed or silent: none)."""
        self.find_silent()
        return {name: 0 if name in self.silent else len(r.telescopes_available)
                for name, r in self.reports.items()}

    def find_silent(self) -> None:
        """Sites that reported once and then not for ``site_silent_after_s`` wall seconds."""
        if not self.silent_after_s:
            return
        wall = time.monotonic()
        for site, heard in self.report_wall.items():
            if site not in self.silent and wall - heard > self.silent_after_s:
                self.silent.add(site)
                self.get_logger().warn(f"{site} is silent: no SiteReport for "
                                       f"{wall - heard:.0f} s; none of its telescopes in a replan")

    def horizon_closed(self, now: float) -> bool:
        """Whether the :class:`ClosingRule` closes the running horizon now (warns on timeout)."""
        work = self.work
        wall = time.monotonic()
        if math.isnan(work.end_seen_wall):
            work.end_seen_wall = wall
        plan_id = work.plan.plan.plan_id
        reports = {
            name: (r.plan_id, from_time_msg(r.header.stamp)) for name, r in self.reports.items()
        }
        with self.good_lock:
            unstored = {name: len(self.sent_blocks.intersection(r.completed_block_ids)
                                  - self.good_blocks) for name, r in self.reports.items()}
        closing = self.closing.decide(
            work.horizon,
            plan_id,
            tuple(s.name for s in self.sites),
            reports,
            now=now,
            waited_wall_s=wall - work.end_seen_wall,
            quiet_wall_s=wall - self.last_input,
            unstored=unstored,
        )
        if closing is not None and closing.timed_out:
            missing = {name: unstored.get(name, 0) for name in closing.missing}
            self.get_logger().warn(
                f"closing {plan_id} without final reports, or the results they count, from "
                + ", ".join(f"{n} ({k} completed block(s) without a stored result)" if k else n
                            for n, k in missing.items()))
        return closing is not None

    def closed_days(self, first: int) -> tuple[list[dict], list[dict]]:
        """The summary entries and plan statistics of the ``first`` days an earlier run closed."""
        if not first or not self.run_dir:
            return [], []
        folder = Path(self.run_dir)
        closed = {self.loop.plan_id(d) for d in range(first)}
        stats = folder / "plan_statistics.json"
        return ([e for e in read_summary(folder) if e["plan_id"] in closed],
                [e for e in (json.loads(stats.read_text()) if stats.exists() else [])
                 if e["plan_id"].split("-replan")[0] in closed])

    def write_run_files(self) -> None:
        """summary.json, summary.md and plan_statistics.json of the days closed so far."""
        if self.run_dir:
            folder = Path(self.run_dir)
            write_summary(folder, self.days_summary)
            (folder / "plan_statistics.json").write_text(json.dumps(self.all_stats, indent=1))

    def finish(self) -> None:
        self.phase = "done"
        self.write_run_files()
        self.get_logger().info(f"all {self.days} horizon(s) done")
        if self.exit_when_done:
            self.get_logger().info("exit_when_done: shutting down")
            rclpy.try_shutdown(context=self.context)

    # -- inputs ---------------------------------------------------------------------------

    def on_result(self, msg: ObservationResult) -> None:
        problem = result_problem(
            msg, self.telescopes, known_blocks=self.sent_blocks, known_fields=self.field_ids
        )
        if not self.diagnostics.accept("observation_results", problem):
            return
        self.last_input = self.last_news = time.monotonic()
        self.n_results += 1
        judged = self.worker.submit(self.ingest, record_from_msg(msg), now_s(self),
                                    self.in_service())
        judged.add_done_callback(self.target_judged)  # runs in the worker: never waits

    def ingest(self, record: ObservationRecord, now: float,
               in_service: dict[str, int]) -> tuple[Target | None, set[str]]:
        """Store a result (in the worker); one of a target's that changed the ledger is judged.

        A site re-sends what it stored after a silence (docs/operations.md, "A link drops"):
        the ledger keeps each task's result once, and a repeat changes no target either.
        """
        if not self.ledger.record(record):
            return None, set()
        self.n_stored += 1
        if record.outcome == Outcome.COMPLETED and record.quality_ok:
            with self.good_lock:
                self.good_blocks.add(record.block_id)
        if record.field_id >= 0:
            return None, set()
        judged = self.book.on_result(record, now, in_service)  # observed, or planned again
        self.write_coverage(judged[0])
        return judged

    def stored_good_blocks(self, horizon: Horizon) -> set[str]:
        """The blocks of ``horizon`` with a good result in the ledger (in the worker)."""
        obs = self.ledger.observations(since=horizon.start, until=horizon.end)
        return set(obs.block_id[(obs.outcome == Outcome.COMPLETED) & obs.quality_ok].tolist())

    def write_coverage(self, target: Target | None) -> None:
        """``<run_dir>/targets/<region>.coverage.csv`` of a region's pointing (in the worker).

        Covered probability after each OBSERVED pointing, rewritten whole from the book each
        time, so a restarted scheduler writes the same file on.
        """
        region = target and (target.parent_id or (target.target_id if target.region else ""))
        if not region or not self.run_dir:
            return
        def utc(t: float) -> str:
            return "" if math.isnan(t) else datetime.fromtimestamp(t, timezone.utc).isoformat()
        rows = [f"{t:.3f},{utc(t)},{utc(start)},{pid},{k + 1},{covered:.6f}"
                for k, (t, start, pid, covered) in enumerate(self.book.coverage(region))]
        folder = Path(self.run_dir) / "targets"
        folder.mkdir(parents=True, exist_ok=True)
        (folder / f"{region}.coverage.csv").write_text("\n".join([
            "time_s,time_utc,observation_start_utc,pointing_id,pointings_observed,"
            "covered_probability", *rows]) + "\n")

    def target_judged(self, judged: Future) -> None:
        target, changed = judged.result()
        if target is not None:
            # a cadence target's reason counts its visits and names the next one's start
            self.get_logger().info(f"target {target.target_id}: {target.state.name} "
                                   f"({target.reason})")
        region = target and self.book.targets.get(target.parent_id)
        if region:
            self.get_logger().info(f"region {region.target_id}: {region.state.name} "
                                   f"({region.reason})")
        self.publish_revisions(changed)

    def on_report(self, msg: SiteReport) -> None:
        if not self.diagnostics.accept("site_report", report_problem(msg, self.telescopes)):
            return
        self.last_input = self.report_wall[msg.site] = time.monotonic()
        self.reports[msg.site] = msg
        if self.watch.report(msg.site, msg.telescopes_available,
                             from_time_msg(msg.header.stamp)):
            self.last_news = self.last_input  # a sign of life that changes nothing is not news
        if msg.site in self.silent:
            self.silent.discard(msg.site)
            self.get_logger().info(f"{msg.site} is heard again")
        work = self.work
        if work.plan is None or msg.plan_id != work.plan.plan.plan_id:
            return
        final = report_is_final(from_time_msg(msg.header.stamp), work.horizon)
        if final and msg.site not in work.reported_missed:
            work.reported_missed.add(msg.site)
            planned = {b.block_id for b in work.plan.plan.for_site(msg.site)}
            done = planned.intersection(msg.completed_block_ids)
            self.get_logger().info(
                f"{msg.site}: {len(done)} of {msg.n_blocks_planned} planned blocks completed, "
                f"{len(msg.missed_block_ids)} missed"
                + (f" ({', '.join(msg.missed_block_ids[:5])}...)" if msg.missed_block_ids else "")
            )

    def submit_target(self, request, response):
        if not self.active:
            response.accepted, response.reason = False, "refused: the global scheduler is paused"
            return response
        problem = target_problem(
            request,
            filters=self.filters,
            max_telescopes=sum(s.n_telescopes for s in self.sites),
            now=now_s(self),
            taken_ids=self.book.targets,
        )
        if problem:
            response.accepted, response.reason = False, f"refused: {problem}"
            return response
        target_id = request.target_id or f"target-{uuid.uuid4().hex[:8]}"
        target = target_from_request(request, target_id)
        # the three wall times of the path (docs/performance.md): the wait for the ledger
        # worker (results queued before the target), the planning, the revisions sent
        t0 = time.perf_counter()
        times, now, in_service = [t0], now_s(self), self.in_service()

        def plan():
            times.append(time.perf_counter())
            stored = self.book.submit(target, now, in_service)
            self.write_coverage(stored[0])  # a region's file exists from its submission on
            return stored
        try:
            stored, changed = self.worker.submit(plan).result()
        except Refused as exc:
            response.accepted, response.reason = False, f"refused: {exc}"
            return response
        times.append(time.perf_counter())
        self.publish_revisions(changed)
        times.append(time.perf_counter())
        response.accepted, response.target_id = True, stored.target_id
        response.reason = f"{stored.state.name}: {stored.reason}"
        wait, planned, sent = (b - a for a, b in zip(times, times[1:]))
        self.get_logger().info(
            f"target {stored.target_id} ({stored.name}): {response.reason} (planned and sent "
            f"in {times[-1] - t0:.3f} s wall: worker wait {wait:.3f}, plan {planned:.3f}, "
            f"send {sent:.3f})"
        )
        return response

    def cancel_target(self, request, response):
        try:
            stored, changed = self.worker.submit(
                self.book.cancel, request.target_id, request.reason, now_s(self)
            ).result()
        except Refused as exc:
            response.accepted, response.reason = False, f"refused: {exc}"
            known = self.book.targets.get(request.target_id)
            if known is not None:
                response.state = target_to_msg(known)
            return response
        self.publish_revisions(changed)
        response.accepted, response.state = True, target_to_msg(stored)
        response.reason = f"cancelled; {len(changed)} site plan(s) revised"
        self.get_logger().info(f"target {stored.target_id}: CANCELLED ({stored.reason})")
        return response

    def target_state(self, request, response):
        known = self.book.targets.get(request.target_id)
        response.found = known is not None
        if known is not None:
            response.state = target_to_msg(known)
        return response

    def expire_targets(self) -> None:
        """Once a wall second, the book's clock (:meth:`TargetBook.tick`).

        Targets whose window ended are EXPIRED, their blocks withdrawn; a visit with no result
        past its planned end and grace is planned again.
        """
        now = now_s(self)
        busy = self.expiring is not None and not self.expiring.done()
        if now <= 0.0 or busy or not self.active:
            return
        self.expiring = self.worker.submit(self.book.tick, now, self.in_service())
        self.expiring.add_done_callback(lambda done: self.publish_revisions(done.result()))

    def replan(self, request, response):
        if not self.active:
            response.reason = "the global scheduler is paused: activate it first"
            return response
        if self.phase != "running":
            response.reason = f"cannot replan while {self.phase} (no horizon running)"
            return response
        t = now_s(self) if request.from_now else from_time_msg(request.start)
        plan_id = self.begin_replan(t, request.reason or "requested", self.in_service())
        if not plan_id:
            response.reason = f"nothing left of the horizon after {t:.0f}"
            return response
        response.accepted, response.plan_id = True, plan_id
        start = replan_horizon(self.work.horizon, t).start
        response.reason = f"planning from {start:.0f}; outcome on /plan_statistics"
        return response

    def get_site_plan(self, request, response):
        """The plan last published for ``request.site`` (the pull of a site that heard none)."""
        kept = self.plan_pubs.get(request.site)
        response.found = kept is not None and kept.last is not None
        response.plan = kept.last if response.found else SitePlan()
        return response

    def diagnose(self):
        plan = self.work.plan
        values = {
            "phase": self.phase,
            "day": self.work.day + 1,
            "days": self.days,
            "results_ingested": self.n_results,
            "ledger_rows_written": self.n_stored,
            "targets_stored": len(self.book.targets),
            "started": self.started,
            "replans": self.n_replans,
            "auto_replan": self.config.replan.enabled,
            "last_replan_reason": self.last_replan_reason,
        }
        # a site whose scheduler never matched its plan topic would silently observe nothing
        unmatched = [n for n, pub in self.plan_pubs.items() if pub.get_subscription_count() == 0]
        values["sites_without_plan_subscriber"] = ",".join(unmatched)
        self.find_silent()
        values["silent_sites"] = ",".join(sorted(self.silent))
        # a site left out here while it reports knows the graph does not see it (ros/liveness)
        values["heard_sites"] = ",".join(sorted(set(self.report_wall) - self.silent))
        if plan is None:
            return OK, f"day {self.work.day + 1}: {self.phase}", values
        s = plan.plan.stats
        values.update(
            plan_id=plan.plan.plan_id,
            plan_status=s.status.name,
            gap=s.gap,
            solve_s=s.solve_s,
            blocks_assigned=s.n_assigned,
        )
        level = (WARN if s.status.name in ("GREEDY_FALLBACK", "INFEASIBLE") or unmatched
                 or self.silent else OK)
        return level, f"day {self.work.day + 1}: {self.phase}, {s.status.name}", values


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``tasched-global-scheduler``."""
    return run_nodes(lambda: [GlobalScheduler()], args)


if __name__ == "__main__":
    raise SystemExit(main())
