"""``/<site>/site_scheduler``: the site level between the global plan and the telescopes.

A SitePlan becomes one queue per telescope through :func:`take_over` (the dispatch, around a
target's visit in hand of the plan it takes over from); telescope faults and the dome go
through :mod:`tasched_ros.core.site.reassign` exactly as in the offline simulator's site loop.
Results are forwarded to ``/observation_results`` and summed up in SiteReports.
A report stamped at or after the horizon end is *final* for its plan; the site sends none
until every planned task still queued has its result.

A site that hears nothing knows it (:mod:`tasched_ros.ros.liveness`): without a plan one slot
into a planned horizon, or when the global scheduler's heartbeat names a plan it does not hold,
it pulls its plan from ``/global_scheduler/get_site_plan``; with ``deaf_after_s`` set, a
participant that hears neither clock nor heartbeat and gets no answer asks its supervisor for
a restart (exit status 75).

A managed node (:mod:`tasched_ros.ros.managed`): configure loads the config and creates the
endpoints; while inactive (paused) it holds the plans it receives and publishes no queue and no
report -- it still forwards the drivers' results, so nothing done is lost -- and on activation
it dispatches the plan held and sends every queue that changed meanwhile.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from tasched_interfaces.msg import (
    ObservationResult,
    SiteConditions,
    SitePlan,
    SiteReport,
    TelescopeQueue,
    TelescopeStatus,
)
from tasched_interfaces.srv import GetSitePlan

from tasched_ros.core.loop.closing import report_is_final
from tasched_ros.core.loop.replan import first_plan_id, superseded, take_over_instant
from tasched_ros.core.model import Horizon, ObservationRecord, ObservationTask, Outcome, Site
from tasched_ros.core.site.dispatch import SiteQueues
from tasched_ros.core.site.reassign import Reassignment, close_site, reassign, reopen, restore
from tasched_ros.core.site.revise import revise, take_over
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.nodes.common import (
    OK,
    TICK_S,
    WARN,
    Diagnostics,
    declare_run_config,
    horizon_of,
    now_s,
    reader_ids,
    steady_timer,
)
from tasched_ros.ros import names, qos
from tasched_ros.ros.convert import block_from_msg, record_from_msg, record_to_msg, task_to_msg
from tasched_ros.ros.liveness import Liveness
from tasched_ros.ros.managed import ManagedNode
from tasched_ros.ros.params import ParameterError, declare
from tasched_ros.ros.runner import request_restart, run_nodes
from tasched_ros.ros.timeconv import from_time_msg, to_time_msg
from tasched_ros.ros.validate import (
    conditions_problem,
    plan_problem,
    result_problem,
    status_problem,
)

OUT_OF_SERVICE = (TelescopeStatus.FAULT, TelescopeStatus.OFFLINE)
#: Wall seconds between two watchdog looks at what the site hears (and between two pulls).
WATCH_PERIOD_S = 1.0
#: Wall seconds without the global scheduler's heartbeat (once a second) after which its return
#: counts as a link that came back: the site then re-sends the results it stored.
RESEND_AFTER_S = 3.0


def site_from_config(node: Node, sites: Sequence[Site]) -> Site:
    """Declare the ``site`` parameter and return that site of the config."""
    name = declare(node, "site", "", "site name (as in the site table)")
    found = next((s for s in sites if s.name == name), None)
    if found is None:
        known = ", ".join(s.name for s in sites)
        raise ParameterError(node.get_name(), "site", f"no site {name!r} (known: {known})")
    return found


def plan_horizon(msg: SitePlan) -> Horizon:
    start = from_time_msg(msg.horizon_start)
    return Horizon(start, from_time_msg(msg.horizon_end) - start, msg.slot_s, msg.block_s)


@dataclass
class PlanProgress:
    """What the site did with one plan: the SiteReport's content."""

    plan: SitePlan
    horizon: Horizon
    state: SiteQueues
    completed: set[str] = field(default_factory=set)
    missed: set[str] = field(default_factory=set)
    outcomes: Counter = field(default_factory=Counter)
    reported: set[str] = field(default_factory=set)  # task ids with a result
    final_sent: bool = False

    def carry(self, held: PlanProgress) -> None:
        """What ``held`` (the plan taken over from) heard of the tasks this one kept.

        A target's visit begun under it and carried into this plan (:func:`take_over`) may
        have reported already: it stays reported, and completed, here.
        """
        began = {t.task_id for q in held.state.queues.values() for t in q if not t.reserve}
        kept = {t.task_id: t.block_id for q in self.state.queues.values() for t in q
                if t.task_id in began}
        self.reported |= held.reported & kept.keys()
        self.completed |= held.completed & set(kept.values())

    def count(self, task_id: str, block_id: str, outcome: Outcome, quality_ok: bool) -> None:
        """A task's result, once: its outcome counted, its block completed if it is good."""
        self.outcomes[outcome] += 1
        self.reported.add(task_id)
        if outcome == Outcome.COMPLETED and quality_ok:  # see SiteReport.msg
            self.completed.add(block_id)

    def all_reported(self) -> bool:
        """Every planned task still queued for a telescope in service has its result."""
        return all(t.task_id in self.reported for name in self.state.available
                   for t in self.state.planned(name))


class SiteScheduler(ManagedNode):
    """One site's scheduler; see the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__(names.SITE_SCHEDULER_NODE, **kwargs)

    def configure(self) -> None:
        """Read the parameters and the site table, create the endpoints."""
        self.config = declare_run_config(self, ("inputs", "horizon", "dispatch", "simulation"))
        self.site = site_from_config(self, self.config.sites())
        site = self.site.name
        self.tel_names = [t.name for t in self.site.telescopes]
        self.tel_state = {n: TelescopeStatus.IDLE for n in self.tel_names}
        self.status_heard: set[str] = set()  # drivers that reported a status
        # queues are ordered by (epoch, revision): a restarted scheduler's revision 1 still
        # replaces what a driver holds from the previous run (docs/interfaces.md)
        self.epoch = time.time_ns()
        self.revision = dict.fromkeys(self.tel_names, 0)
        self.queued_ids: set[str] = set()  # every task id this run has queued: results known
        self.waiting_plan: SitePlan | None = None  # came before the node knew the time
        self.take_over_at: dict[str, float] = {}  # plan id -> where it takes over (decided once)
        self.sent: dict[str, tuple[ObservationTask, ...]] = {}
        self.dome_open = True
        self.conditions_stamp = -math.inf  # of the last weather report taken in
        self.progress: PlanProgress | None = None
        self.n_forwarded = self.n_resent = 0
        self.init_results()

        self.queue_pubs = {
            n: self.create_publisher(
                TelescopeQueue, names.queue_topic(site, n), qos.TELESCOPE_QUEUE_QOS
            )
            for n in self.tel_names
        }
        self.report_pub = self.create_publisher(
            SiteReport, names.site_report_topic(site), qos.SITE_REPORT_QOS
        )
        self.forward_pub = self.create_publisher(
            ObservationResult, names.OBSERVATION_RESULTS_TOPIC, qos.OBSERVATION_RESULTS_KEPT_QOS
        )
        self.plan_sub = self.create_subscription(
            SitePlan, names.site_plan_topic(site), self.on_plan, qos.SITE_PLAN_QOS
        )
        self.create_subscription(
            SiteConditions,
            names.site_conditions_topic(site),
            self.on_conditions,
            qos.SITE_CONDITIONS_QOS,
        )
        for n in self.tel_names:
            self.create_subscription(
                TelescopeStatus,
                names.status_topic(site, n),
                lambda msg, n=n: self.on_status(n, msg),
                qos.TELESCOPE_STATUS_QOS,
            )
            self.create_subscription(
                ObservationResult,
                names.result_topic(site, n),
                lambda msg, n=n: self.on_result(n, msg),
                qos.TELESCOPE_RESULT_QOS,
            )
        self.create_service(GetSitePlan, names.get_site_plan_service(site), self.get_site_plan)
        self.init_liveness()
        self.tick_timer = self.create_timer(TICK_S, self.tick)
        self.diagnostics = Diagnostics(self, self.diagnose)
        self.get_logger().info(f"site scheduler of {site} ({len(self.tel_names)} telescopes)")

    def activate(self) -> None:
        """Dispatch the plan held while inactive; send the queues that changed meanwhile."""
        if self.waiting_plan is not None:
            self.on_plan(self.waiting_plan)
        if self.progress is not None:
            self.publish_queues()

    # -- liveness: does the site hear the graph? ----------------------------------------

    def init_liveness(self) -> None:
        deaf_after_s = declare(
            self, "deaf_after_s", 0.0,
            "wall seconds without clock or global heartbeat (and no answer to a pull) after "
            "which the process exits 75 for its supervisor to restart it (0 = never)",
            float_range=(0.0, 3600.0),
        )
        self.pull_timeout_s = declare(
            self, "pull_timeout_s", 2.0, "wall seconds a plan pull may go unanswered",
            float_range=(0.1, 600.0),
        )
        self.report_period_s = declare(
            self, "report_period_s", 5.0,
            "wall seconds after which the SiteReport goes out again when no result or change "
            "sent one: the global scheduler takes a site it has not heard for "
            "site_silent_after_s as silent", float_range=(0.1, 3600.0),
        )
        self.report_wall = -math.inf  # when the last SiteReport went out
        self.last_report: SiteReport | None = None  # what it was (a sign of life repeats it)
        self.liveness = Liveness(deaf_after_s, sim_time=self.get_parameter("use_sim_time").value)
        self.heartbeat_sub = self.create_subscription(
            DiagnosticArray, names.HEARTBEAT_TOPIC, self.on_heartbeat, qos.HEARTBEAT_QOS
        )
        if self.liveness.sim_time:
            self.create_subscription(DiagnosticStatus, names.CLOCK_WAITING_TOPIC,
                                     self.on_clock_waiting, qos.CLOCK_WAITING_QOS)
        self.plan_client = self.create_client(GetSitePlan, names.GLOBAL_GET_SITE_PLAN_SERVICE)
        self.pull_future = None
        self.pulled_wall = -math.inf
        self.n_pulls = self.n_pulled = 0
        self.unknown_plan_seen = False  # the last heartbeat named a plan the site lacks
        self.watchdog = steady_timer(self, WATCH_PERIOD_S, self.watch)

    def on_clock_waiting(self, msg: DiagnosticStatus) -> None:
        """Take in the sim clock's list of the nodes it waits for: does it name this site."""
        waits_for = {kv.key for kv in msg.values}
        self.liveness.clock_waits(self.get_fully_qualified_name() in waits_for, time.monotonic())

    def on_heartbeat(self, msg: DiagnosticArray) -> None:
        values = {kv.key: kv.value for status in msg.status[:1] for kv in status.values}
        wall = time.monotonic()
        last = self.liveness.beat_wall  # NaN before the first heartbeat
        silent_s = math.inf if math.isnan(last) else wall - last
        self.liveness.heartbeat(from_time_msg(msg.header.stamp), values.get("plan_id", ""), wall)
        if "heard_sites" in values:  # a global scheduler that says whom it hears
            self.liveness.listed(self.site.name in values["heard_sites"].split(","), wall)
        started = values.get("started", "")
        if started != self.global_started:  # the first heartbeat, or a restarted global
            self.resend_due = f"the global scheduler's run {started or '?'} is new to this site"
            self.stale_readers = self.readers_at_beat  # the dead run's, until their lease ends
        elif silent_s > RESEND_AFTER_S:
            self.resend_due = f"the global scheduler is heard again after {silent_s:.0f} s"
            self.stale_readers = set()  # the same run: its reader is the one to send to
        else:
            self.readers_at_beat = self.result_readers()
        self.global_started = started
        self.resend_when_planned()

    def result_readers(self) -> set[bytes]:
        """The endpoint ids of the /observation_results subscriptions this site sees.

        Of any node: a new participant's endpoints can be seen before its node names are
        (``_NODE_NAME_UNKNOWN_``), and a reader of the global's new run is the one that is new.
        """
        return reader_ids(self, names.OBSERVATION_RESULTS_TOPIC)

    def resend_when_planned(self) -> None:
        """Send a due re-send once the global has the plan and a live result subscription.

        Once its heartbeat names the plan this site holds, and this site sees a subscription
        to the results other than those it saw at the dead run's last heartbeat. Before the
        plan a restarted global scheduler would refuse results of blocks it has not sent;
        before its subscription matched, the results (not latched) would be lost to it --
        seen: 20 sites re-sent 738 results to a scheduler restarted near the horizon end 0.15 s
        after its heartbeat named the plan, and it stored none of them.
        """
        held = self.held_plan_id()
        if (self.resend_due and held and self.liveness.beat_plan_id == held
                and self.result_readers() - self.stale_readers):
            self.resend(self.resend_due)
            self.resend_due = ""

    # -- results: stored at the site, forwarded, re-sent after a silence ----------------------

    def init_results(self) -> None:
        path = declare(
            self, "results_path", "",
            "SQLite file keeping every result this site forwarded ('' = in memory), re-sent "
            "when the global scheduler is heard again after a silence or restarted, and kept "
            "across a restart of the site")
        if path:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        # one thread owns the SQLite connection (the executor's threads take turns)
        self.results_worker = ThreadPoolExecutor(1, thread_name_prefix="site_results")
        self.results = self.results_worker.submit(Ledger, path or ":memory:").result()
        self.resources.callback(self.results_worker.shutdown)
        self.resources.callback(lambda: self.results_worker.submit(self.results.close).result())
        self.global_started: str | None = None  # the global's run its last heartbeat named
        self.readers_at_beat: set[bytes] = set()  # result subscriptions at that heartbeat
        self.stale_readers: set[bytes] = set()  # those of a run that is gone (a restart)
        self.resend_due = ""  # why the stored results must go out again (once it has the plan)

    def in_results_thread(self, work, *args) -> None:
        """Run ``work`` in the thread that owns the site's result store; log what it raises."""
        def failed(future) -> None:
            if future.exception() is not None:
                self.get_logger().error(f"site result store: {future.exception()!r}")
        self.results_worker.submit(work, *args).add_done_callback(failed)

    def store_and_forward(self, msg: ObservationResult) -> None:
        """Keep the result durably at the site, then send it on (in the results thread)."""
        self.results.record(record_from_msg(msg))
        self.forward_pub.publish(msg)

    def resend(self, why: str) -> None:
        """Send every stored result of the last two horizons again: the ledger keeps each once."""
        def send_stored() -> None:
            since = now_s(self) - 2 * self.config.horizon_at(0).duration_s
            records = self.results.records(since=since)
            for record in records:
                msg = record_to_msg(record)
                msg.header.stamp = self.get_clock().now().to_msg()
                msg.header.frame_id = self.site.name
                self.forward_pub.publish(msg)
            if records:
                self.n_resent += len(records)
                self.get_logger().info(f"{why}: re-sent {len(records)} stored result(s)")
        self.in_results_thread(send_stored)

    def held_plan_id(self) -> str:
        """The plan the site holds (or holds back until it hears the time)."""
        if self.waiting_plan is not None:
            return self.waiting_plan.plan_id
        return self.progress.plan.plan_id if self.progress is not None else ""

    def watch(self) -> None:
        """Once a wall second: pull a plan the site should hold, or ask for a restart."""
        wall, live = time.monotonic(), self.liveness
        live.clock(now_s(self), wall)
        if self.heartbeat_sub.get_publisher_count():
            live.global_seen(wall)
        if not self.active:  # paused: no pull, no restart
            return
        live.active(wall)
        if self.pull_future is not None and live.unanswered_s(wall) > self.pull_timeout_s:
            self.plan_client.remove_pending_request(self.pull_future)
            self.pull_future = None
        reason = live.restart_reason(wall, self.pull_timeout_s)
        if reason:
            self.get_logger().error(f"this process hears nothing: {reason}")
            request_restart(self.context, reason)
            return
        unknown = live.beat_plan_id not in ("", self.held_plan_id())
        if unknown and self.unknown_plan_seen:  # a second look: not just the plan in flight
            self.pull_plan(f"the global scheduler's heartbeat names plan {live.beat_plan_id}")
        elif live.deaf_after_s and live.silent_s(wall) > live.deaf_after_s / 2:
            silent = live.silent_s(wall)
            self.pull_plan(f"no heartbeat from the global scheduler for {silent:.0f} s")
        elif live.start_overdue(wall) and wall >= self.pulled_wall + live.deaf_after_s:
            self.pull_plan(f"no /clock {live.no_clock_s(wall):.0f} s after activation")
        self.unknown_plan_seen = unknown
        if self.progress is not None and wall - self.report_wall >= self.report_period_s:
            self.sign_of_life()
        self.resend_when_planned()  # the plan may have come after the heartbeat

    def check_plan_arrived(self, now: float) -> None:
        """No plan a slot into a planned horizon: pull it (the clock moved, the plan did not)."""
        horizon = horizon_of(self.config, now)
        last = self.config.horizon_at(self.config.simulation.days - 1)
        have = self.progress is not None and self.progress.horizon.start >= horizon.start
        if not have and horizon.start + horizon.slot_s <= now < last.end:
            self.pull_plan(f"no plan {now - horizon.start:.0f} s into the horizon "
                           f"({self.plan_sub.get_publisher_count()} plan publisher(s) matched)")

    def pull_plan(self, why: str) -> None:
        """Ask the global scheduler for this site's plan: one request at a time, one a second."""
        wall = time.monotonic()
        if self.pull_future is not None or wall < self.pulled_wall + WATCH_PERIOD_S:
            return
        self.pulled_wall = wall
        self.liveness.pull_sent(wall)
        if not self.plan_client.service_is_ready():
            self.get_logger().warn(f"{why}; the global scheduler's get_site_plan is not there")
            return
        self.get_logger().warn(f"{why}: pulling the plan from the global scheduler")
        self.n_pulls += 1
        self.pull_future = self.plan_client.call_async(GetSitePlan.Request(site=self.site.name))
        self.pull_future.add_done_callback(self.on_pulled)

    def on_pulled(self, future) -> None:
        self.pull_future = None
        self.liveness.pull_answered(time.monotonic())
        response = future.result()
        if response is None or not response.found:
            self.get_logger().warn("pulled: the global scheduler has no plan for this site yet")
            return
        if response.plan.plan_id != self.held_plan_id():
            self.n_pulled += 1
            self.get_logger().info(f"pulled plan {response.plan.plan_id}")
        self.on_plan(response.plan)  # validated and deduplicated like a plan on the topic

    # -- plan and queues ------------------------------------------------------------------

    def on_plan(self, msg: SitePlan) -> None:
        if not self.diagnostics.accept("site_plan", plan_problem(msg, self.site.name)):
            return
        # a plan from the global, on the topic or pulled, answers a pull that timed out: else
        # it stays "unanswered" until a verdict (seen: a pull sent while the global solved,
        # the plan then on the topic, and a healthy site restarted 21 s later, 4 blocks lost)
        self.liveness.pull_answered(time.monotonic())
        if superseded(msg.plan_id, self.held_plan_id()):
            self.get_logger().warn(f"plan {msg.plan_id} ignored: this site holds the later "
                                   f"{self.held_plan_id()}")
            return
        if not self.active:  # paused: dispatched on activation
            self.waiting_plan = msg
            return
        if self.progress is not None and msg.plan_id == self.progress.plan.plan_id:
            if msg.revision > self.progress.plan.revision:
                self.revise_plan(msg)
            return  # a revision not above the held one: stale or a repeat
        now = now_s(self)
        if now <= 0.0:  # no /clock yet: "now" would be 1970; dispatch at the first tick
            self.waiting_plan = msg
            return
        horizon = plan_horizon(msg)
        # on time within one block: in simulation the clock may run on for a moment before a
        # loaded process takes the latched plan; later plans dispatch from now, or -- a plan of
        # the day held -- from the next block boundary (take_over_instant)
        on_time = now < horizon.start + horizon.block_s
        start = horizon.start if on_time else now
        if (self.progress is not None
                and first_plan_id(msg.plan_id) == first_plan_id(self.progress.plan.plan_id)):
            start = self.take_over_at.setdefault(msg.plan_id, take_over_instant(horizon, now))
            if now < start:
                # a re-plan takes over at its start (a late one at the next block boundary):
                # the held plan runs to there (what is in hand ends, the block's work is done),
                # then this one is dispatched (at a tick)
                if self.waiting_plan is None or self.waiting_plan.plan_id != msg.plan_id:
                    late = "" if start == horizon.start else (
                        f" (heard {now - horizon.start:.0f} s after its start: the next block "
                        "boundary)")
                    self.get_logger().info(f"plan {msg.plan_id}: takes over from "
                                           f"{self.progress.plan.plan_id} at {start:.0f}{late}")
                self.waiting_plan = msg
                return
        self.waiting_plan = None
        held = self.progress
        state = take_over(
            None if held is None else held.state,
            self.site,
            [block_from_msg(b) for b in msg.blocks],
            horizon,
            available=self.in_service(),
            at=start,
            reserve_blocks=[block_from_msg(b) for b in msg.reserve_blocks],
            config=self.config.dispatch,
        )
        self.progress = PlanProgress(msg, horizon, state)
        if held is not None:
            self.progress.carry(held)
        else:
            self.count_stored(self.progress)
        if not self.dome_open:
            self.apply(close_site(state, start))
        line = (f"plan {msg.plan_id}: {len(msg.blocks)} blocks dispatched from "
                f"{'the horizon start' if on_time else f'{start - horizon.start:.0f} s after it'}"
                f" to {len(state.available)} telescopes")
        # one call site per severity: rclpy refuses a call site that changes it (ValueError)
        if on_time:
            self.get_logger().info(line)
        else:
            self.get_logger().warn(line)
        # stamped with the instant they apply from: a re-plan's take-over at its start, which
        # the sim clock holds just past (a visit the old queue began there never ran, as offline)
        self.publish_queues(at=start)

    def revise_plan(self, msg: SitePlan) -> None:
        """A new revision of the held plan: follow-up blocks pre-empt, history stays."""
        progress = self.progress
        assert progress is not None
        t0 = time.perf_counter()  # the site's share of a target's wall time (performance.md)
        now = max(now_s(self), progress.horizon.start)
        old = progress.plan.revision
        change = revise(progress.state, [block_from_msg(b) for b in msg.blocks], now)
        progress.plan = msg
        self.apply(change)
        if not self.dome_open:
            self.apply(close_site(progress.state, now))
        self.publish_queues()
        self.get_logger().info(
            f"plan {msg.plan_id} revision {old} -> {msg.revision}: "
            f"{len(change.moved)} follow-up task(s) placed, {len(change.missed)} survey task(s) "
            f"displaced and missed (revised and sent in {time.perf_counter() - t0:.3f} s wall)"
        )

    def in_service(self) -> list[str]:
        return [n for n in self.tel_names if self.tel_state[n] not in OUT_OF_SERVICE]

    def apply(self, change: Reassignment) -> None:
        assert self.progress is not None
        self.progress.state = change.queues
        self.progress.missed |= {t.block_id for t in change.missed if not t.reserve}

    def publish_queues(self, at: float | None = None) -> None:
        """Publish every telescope queue that changed (revision + 1), then a report.

        A queue is stamped with the instant it applies from, ``at`` (the fault or dome change
        that made it; default now): a driver that hears it late still ends a visit that left the
        queue there, as the offline run does, not when the message happened to arrive.
        While paused, nothing goes out: the changes do on activation, stamped then.
        """
        progress = self.progress
        assert progress is not None
        if not self.active:
            return
        for n in self.tel_names:
            tasks = tuple(progress.state.queues.get(n, ()))
            if self.sent.get(n) == tasks and self.revision[n]:
                continue
            self.sent[n] = tasks
            self.revision[n] += 1
            self.queued_ids.update(t.task_id for t in tasks)
            msg = TelescopeQueue(
                site=self.site.name,
                telescope=n,
                plan_id=progress.plan.plan_id,
                epoch=self.epoch,
                revision=self.revision[n],
                tasks=[task_to_msg(t) for t in tasks],
            )
            msg.header.stamp = to_time_msg(now_s(self) if at is None else at)
            msg.header.frame_id = self.site.name
            self.queue_pubs[n].publish(msg)
        self.publish_report(at)

    # -- events ---------------------------------------------------------------------------

    def on_status(self, name: str, msg: TelescopeStatus) -> None:
        problem = status_problem(msg, self.site.name, name)
        if not self.diagnostics.accept(f"{name}/status", problem):
            return
        was_closed = self.tel_state[name] == TelescopeStatus.CLOSED
        self.tel_state[name] = msg.state
        self.status_heard.add(name)
        progress = self.progress
        if progress is None:
            return
        # a driver stamps 0 before it heard /clock: then the change happened now
        t = from_time_msg(msg.header.stamp) or now_s(self)
        t0 = time.perf_counter()  # the site's share of fault -> new queue (performance.md)
        if msg.state in OUT_OF_SERVICE and name in progress.state.available:
            self.apply(reassign(progress.state, name, t))
            self.publish_queues(at=t)
            self.get_logger().warn(f"{name} out of service ({msg.reason}): reassigned and sent "
                                   f"in {time.perf_counter() - t0:.3f} s wall")
        elif msg.state not in OUT_OF_SERVICE and name not in progress.state.available:
            # any state in service brings it back (CLOSED too: a fault cleared while the dome
            # is shut); work the closed dome cannot do stays missed until it reopens
            progress.state = restore(progress.state, name, t)
            if not self.dome_open:
                self.apply(close_site(progress.state, t))
            self.publish_queues(at=t)
            self.get_logger().info(
                f"{name} back in service ({msg.reason or msg.state}): re-dispatched and sent "
                f"in {time.perf_counter() - t0:.3f} s wall"
            )
        elif was_closed != (msg.state == TelescopeStatus.CLOSED):
            self.publish_report(t)  # the driver took the dome in: the sim clock waits for it

    def on_conditions(self, msg: SiteConditions) -> None:
        """Follow the dome; a report older than the last is a repeat for a late reader."""
        if not self.diagnostics.accept("conditions", conditions_problem(msg, self.site.name)):
            return
        t = from_time_msg(msg.header.stamp)
        if t < self.conditions_stamp:
            return
        self.conditions_stamp = t
        was_open, self.dome_open = self.dome_open, bool(msg.dome_open)
        progress = self.progress
        if progress is None or was_open == self.dome_open:
            return
        if not self.dome_open:
            self.get_logger().info("dome closed: pending tasks missed")
            self.apply(close_site(progress.state, t))
        else:
            self.get_logger().info("dome open: re-dispatching")
            progress.state = reopen(progress.state, t)
        self.publish_queues(at=t)

    def on_result(self, name: str, msg: ObservationResult) -> None:
        """A driver's result: stored, forwarded and counted once, however often it comes.

        A result of a task of the held plan is known even if this run never queued it: a driver
        re-sends what it did before this process (or itself) started again.
        """
        progress = self.progress
        planned = progress is not None and self.task_of_plan(progress, msg)
        problem = result_problem(
            msg, {self.site.name: (name,)}, known_tasks=None if planned else self.queued_ids
        )
        if not self.diagnostics.accept(f"{name}/result", problem):
            return
        if progress is not None and msg.task_id in progress.reported:
            return  # a repeat: the store, the ledger and the report have it
        self.in_results_thread(self.store_and_forward, msg)
        self.n_forwarded += 1
        if progress is None:
            return
        progress.count(msg.task_id, msg.block_id, Outcome(msg.outcome), msg.quality_ok)
        self.publish_report()

    def count_stored(self, progress: PlanProgress) -> None:
        """A new run counts what the site's store kept of its plan: the results went out.

        Else its report says none of the plan's blocks completed (seen: "0 of 40 planned
        blocks completed, 40 missed" from a site restarted past its horizon's end whose store
        held 26 results), and a driver's re-send of a stored result is stored and sent twice.
        """
        records = self.results_worker.submit(
            self.results.records, since=progress.horizon.start).result()
        for r in records:
            if self.task_of_plan(progress, r) and r.task_id not in progress.reported:
                progress.count(r.task_id, r.block_id, r.outcome, r.quality_ok)

    @staticmethod
    def task_of_plan(progress: PlanProgress, msg: ObservationResult | ObservationRecord) -> bool:
        """Whether ``msg`` names a task a dispatch of the held plan makes (whatever run).

        A block's task on a telescope is ``<block>/<tel>``, a reserve's
        ``<site>/reserve/<field>/<tel>/<k>`` (:mod:`tasched_ros.core.site.dispatch`).
        """
        plan = progress.plan
        if any(b.block_id == msg.block_id for b in plan.blocks):
            return msg.task_id == f"{msg.block_id}/{msg.telescope}"
        reserve = f"{msg.site}/reserve/{msg.field_id}/{msg.telescope}/"
        return (msg.task_id.startswith(reserve)
                and any(b.block_id == msg.block_id for b in plan.reserve_blocks))

    def tick(self) -> None:
        if not self.active:
            return
        now = now_s(self)
        if self.waiting_plan is not None and now > 0.0:
            self.on_plan(self.waiting_plan)
        self.check_plan_arrived(now)
        progress = self.progress
        if progress is not None and not progress.final_sent:
            if report_is_final(now, progress.horizon):
                self.publish_report()

    # -- reports --------------------------------------------------------------------------

    def sign_of_life(self) -> None:
        """A SiteReport every ``report_period_s``: a new one, else the last one again.

        While a final report waits for the drivers' last results none can be made, and the
        global scheduler must still hear the site: a 20-site night's site whose telescopes the
        fault model repaired at its horizon's end went silent there, was left out of the
        heartbeat's sites and restarted itself.
        """
        if not self.publish_report() and self.active and self.last_report is not None:
            self.send_report(self.last_report)

    def publish_report(self, at: float | None = None) -> bool:
        """The SiteReport, stamped ``at``: the instant of the change it reports (default now).

        As a queue revision is stamped with its fault or dome change: the site's clock may be
        past it (seen: reports of a dome opening stamped 1 us after it, where the sim clock
        held for a re-plan, moved that re-plan a block later than the offline run's). False
        when none is sent (inactive, or a final report still waiting).
        """
        progress = self.progress
        assert progress is not None
        if not self.active:
            return False
        stamp = now_s(self) if at is None else at
        final = report_is_final(stamp, progress.horizon)
        if final and not progress.all_reported():
            return False  # a final report waits for the drivers' last results (they may lag)
        blocks = progress.plan.blocks
        # a block's result is published at its visit's end: give it one slot to arrive, but in
        # the final report, sent once every result is in, every block has passed
        grace = progress.horizon.slot_s
        passed = {b.block_id for b in blocks if final or from_time_msg(b.end) + grace <= stamp}
        missed = (passed | progress.missed) - progress.completed
        queued = sum(len(q) for q in progress.state.queues.values())
        # not CLOSED by its driver (SiteReport.msg), and under a shut dome only a driver heard
        # from that has not closed yet: the sim clock holds a dome change until every driver
        # took it in -- one that hears a closing late would complete the visit it aborts
        available = [n for n in self.in_service() if self.tel_state[n] != TelescopeStatus.CLOSED
                     and (self.dome_open or n in self.status_heard)]
        report = SiteReport(
            site=self.site.name,
            plan_id=progress.plan.plan_id,
            completed_block_ids=sorted(progress.completed),
            missed_block_ids=sorted(missed),
            telescopes_available=[n for n in available if n in progress.state.available],
            n_blocks_planned=len(blocks),
            n_tasks_queued=queued,
            n_completed=progress.outcomes[Outcome.COMPLETED],
            n_failed=progress.outcomes[Outcome.FAILED],
            n_aborted=progress.outcomes[Outcome.ABORTED],
            n_skipped=progress.outcomes[Outcome.SKIPPED],
        )
        report.header.stamp = to_time_msg(stamp)
        report.header.frame_id = self.site.name
        progress.final_sent = progress.final_sent or final
        self.send_report(report)
        return True

    def send_report(self, report: SiteReport) -> None:
        self.report_pub.publish(report)
        self.last_report = report
        self.report_wall = time.monotonic()
        self.liveness.reported(self.report_wall)

    def get_site_plan(self, request, response):
        response.found = self.progress is not None and request.site == self.site.name
        response.plan = self.progress.plan if response.found else SitePlan()
        return response

    def diagnose(self):
        progress = self.progress
        if progress is None:
            return WARN, "waiting for a site plan", {
                "results_forwarded": self.n_forwarded,
                "results_resent": self.n_resent,
                "plan_publishers": self.plan_sub.get_publisher_count(),
                **self.liveness_values(),
            }
        down = [n for n in self.tel_names if n not in progress.state.available]
        return (
            (WARN if down or not self.dome_open else OK),
            (f"plan {progress.plan.plan_id}" + (f", down: {', '.join(down)}" if down else "")),
            {
                "plan_id": progress.plan.plan_id,
                "blocks_planned": len(progress.plan.blocks),
                "blocks_completed": len(progress.completed),
                "blocks_missed": len(progress.missed),
                "dome_open": self.dome_open,
                "results_forwarded": self.n_forwarded,
                "results_resent": self.n_resent,
                "queue_revisions": ",".join(f"{n}:{r}" for n, r in self.revision.items()),
                **self.liveness_values(),
            },
        )

    def liveness_values(self) -> dict[str, object]:
        wall = time.monotonic()
        return {
            "plan_pulls": self.n_pulls,
            "plans_pulled": self.n_pulled,
            "heartbeat_silent_s": f"{self.liveness.silent_s(wall):.0f}",
            "clock_stuck_s": f"{self.liveness.clock_stuck_s():.0f}",
        }


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``tasched-site-scheduler`` (``-r __ns:=/<site>``)."""
    return run_nodes(lambda: [SiteScheduler()], args)


if __name__ == "__main__":
    raise SystemExit(main())
