"""``/<site>/<tel>/telescope_driver``: a mock telescope executing its queue on the ROS clock.

The queue runs in a :class:`~tasched_ros.core.telescope.session.TelescopeSession`, the
core stepper the offline site loop advances too: the node only advances it on the ROS clock
and turns its news into statuses and results. Every time in a result comes from the visit's
own instants (``next_visit`` on the queue, ``plan_visit`` timing, ``judge`` quality), never
from the moment a callback happened to run: a night through the graph then records exactly
what the offline simulator records. The ROS clock only decides *when* a result is published.

ExecuteObservation is a single-goal server (as the rclpy examples'): a goal is refused while
the telescope is busy (a queue visit or another goal running, or not IDLE); one lock orders the
goal's state changes with ``set_state`` and the dome, so a FAULT, OFFLINE or dome closing
during a goal ends it ABORTED and the state it set stands; a cancel ends it CANCELED. The goal
never holds an executor thread while it waits for sim time: its execute callback is a coroutine
that awaits the next phase instant (a ROS-time timer), a stop or a cancel. A callback that
blocked on sim time would starve the /clock callback it waits for whenever the executor has one
thread -- as every tasched_ros process's executor has, and rclpy's MultiThreadedExecutor on a
single CPU -- and the exposure would never end (docs/interfaces.md, driver rule 12).

With ``journal_dir`` set the driver keeps a journal there (``<site>_<telescope>.jsonl``)
(:mod:`tasched_ros.core.telescope.journal`): started again after a kill, it reports the
exposure the kill cut as ABORTED (once), does not repeat a task it has a result for, and sends
its results of the horizon again to a site-scheduler run it has not served yet (a queue of a
new epoch: the site itself restarted, or the driver did) -- nothing it did is lost.

A managed node (:mod:`tasched_ros.ros.managed`): configure connects the mock hardware and
creates the endpoints; deactivating it is an operator's pause -- the visit or goal in hand ends
ABORTED, the telescope reports OFFLINE (its site moves the work to the others), goals and
set_state are refused and nothing is published until it is activated again (IDLE).
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.clock import Clock
from rclpy.task import Future
from tasched_interfaces.action import ExecuteObservation
from tasched_interfaces.msg import ObservationResult, SiteConditions, TelescopeQueue
from tasched_interfaces.msg import TelescopeStatus as Status
from tasched_interfaces.srv import SetTelescopeState

from tasched_ros.core.errors import InputError
from tasched_ros.core.model import ObservationRecord
from tasched_ros.core.sky.astro import altaz_deg
from tasched_ros.core.telescope.execution import Conditions, Mount, plan_visit
from tasched_ros.core.telescope.journal import VisitJournal
from tasched_ros.core.telescope.session import Step, TelescopeSession
from tasched_ros.core.world.faults import FaultSchedule, fault_rates, simulate_faults
from tasched_ros.nodes.common import (
    OK,
    STEADY,
    TICK_S,
    WARN,
    Diagnostics,
    day_of,
    declare_run_config,
    endpoint_ids,
    horizon_of,
    now_s,
    reader_ids,
    steady_timer,
)
from tasched_ros.ros import names, qos
from tasched_ros.ros.convert import record_to_msg, task_from_msg
from tasched_ros.ros.managed import ManagedNode
from tasched_ros.ros.params import ParameterError, declare
from tasched_ros.ros.runner import run_nodes
from tasched_ros.ros.timeconv import from_time_msg, to_time_msg
from tasched_ros.ros.validate import conditions_problem, queue_problem, task_problem

STATE_NAMES = {v: k for k, v in vars(Status).items() if k.isupper() and isinstance(v, int)}
OUT_OF_SERVICE = (Status.FAULT, Status.OFFLINE)
#: The contract (docs/interfaces.md, driver rule 7): a status at least this often, wall seconds.
STATUS_PERIOD_S = 10.0


class TelescopeDriver(ManagedNode):
    """Mock driver of one telescope; see the module docstring and docs/interfaces.md."""

    def __init__(self, **kwargs) -> None:
        super().__init__(names.TELESCOPE_DRIVER_NODE, **kwargs)

    def configure(self) -> None:
        """Read the parameters, connect the mock hardware, create the endpoints."""
        self.config = declare_run_config(
            self, ("inputs", "horizon", "visibility", "quality", "weather", "follow_up", "faults",
                   "simulation"))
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
        self.weather_timeout_s = declare(
            self, "weather_timeout_s", 10.0,
            "wall seconds without a SiteConditions report after which the driver stops waiting "
            "for each slot's report and goes on with the last conditions it heard (a weather "
            "station that died must not stall the telescope)", float_range=(0.1, 3600.0))
        self.status_period_s = declare(
            self, "status_period_s", STATUS_PERIOD_S,
            "wall seconds between the periodic statuses (a steady timer: they go out while the "
            "clock is held too); the contract's longest period is the most allowed",
            float_range=(0.1, STATUS_PERIOD_S))
        self.expect_weather = declare(
            self, "expect_weather", self.config.simulation.weather,
            "a weather station reports: wait for its first SiteConditions before judging a "
            "visit (up to weather_timeout_s from the first visit that needs it), not the "
            "default sky (default: simulation.weather)")
        self.conditions_heard_at = -math.inf  # steady clock of the last report
        self.weather_needed_at = -math.inf  # steady clock of the first need of a report
        self.weather_silent = False
        self.missing_slots: deque[float] = deque(maxlen=100)  # reported once each
        self.n_missing_slots = 0
        self.limits = self.config.sky_limits(self.site)  # checked before exposing
        # the queue, mount and done-set: the core stepper the offline run advances too
        self.session = TelescopeSession(
            self.site, self.telescope, limits=self.limits, quality=self.config.quality
        )
        self.open_journal()
        self.epoch = 0  # (epoch, revision) of the queue held: queues are ordered by the pair
        self.revision = 0
        self.waiting_queues: list[TelescopeQueue] = []  # stamped ahead of the clock, in order
        self.waiting_conditions: list[SiteConditions] = []  # the same for the weather's reports
        self.sequence = 0  # status messages published
        self.plan_id = ""
        self.horizon_start = math.nan
        self.state = Status.IDLE
        self.reason = "waiting for a queue"
        self.paused = False  # deactivated while in service: OFFLINE until activated
        self.conditions: list[tuple[float, Conditions]] = []
        self.dome_open = True
        # ExecuteObservation is a single-goal server: ``lock`` orders the goal's state changes
        # with set_state and the dome; ``goal`` is the goal running, ``goal_stop`` why it must
        # end (FAULT, OFFLINE, dome closed) with the instant
        self.lock = threading.RLock()
        self.goal: Step | None = None
        self.goal_stop: tuple[str, float] | None = None
        self.goal_wake: Future | None = None  # what the goal's coroutine awaits now
        self.cancelling = None  # the goal handle whose cancel was accepted (server may lag)
        self.n_results = 0
        # the mock hardware's random faults: the simulator's, drawn for this telescope alone
        self.fault_schedule = FaultSchedule()
        self.fault_horizon = -math.inf  # start of the horizon the schedule was drawn for
        self.model_fault = False  # the FAULT held now is the fault model's (not set_state's)
        self.wake_timer = None  # a ROS-time timer at the next instant to act at
        self.wake_instant: float | None = None

        site, tel = self.site.name, self.telescope.name
        self.status_pub = self.create_publisher(
            Status, names.status_topic(site, tel), qos.TELESCOPE_STATUS_QOS
        )
        self.result_pub = self.create_publisher(
            ObservationResult, names.result_topic(site, tel), qos.TELESCOPE_RESULT_WRITER_QOS
        )
        serial = MutuallyExclusiveCallbackGroup()  # queue execution: one callback at a time
        self.create_subscription(
            TelescopeQueue,
            names.queue_topic(site, tel),
            self.on_queue,
            qos.TELESCOPE_QUEUE_READER_QOS,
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
        self.status_timer = steady_timer(self, self.status_period_s, self.publish_status)
        self.action_server = ActionServer(
            self,
            ExecuteObservation,
            names.execute_observation_action(site, tel),
            self.execute,
            goal_callback=self.on_goal,
            cancel_callback=self.on_cancel,
            callback_group=ReentrantCallbackGroup(),
        )
        self.goal_timers = ReentrantCallbackGroup()  # the goal's wake-ups (set a future only)
        self.diagnostics = Diagnostics(self, self.diagnose)
        self.get_logger().info(f"driver of {site}/{tel} ready")

    def open_journal(self) -> None:
        """Reopen the journal a previous run of this driver left: what a kill cut, what is done."""
        folder = declare(
            self, "journal_dir", "",
            "folder of the drivers' journals (<site>_<telescope>.jsonl: the exposure in hand and "
            "the results of the horizon; '' = none): a driver started again reports a cut "
            "exposure ABORTED, repeats no task done and re-sends its results to a restarted "
            "site scheduler")
        path = (Path(folder) / f"{self.site.name}_{self.telescope.name}.jsonl") if folder else None
        try:
            self.journal = VisitJournal.open(path)
        except InputError as exc:
            raise ParameterError(self.get_name(), "journal_dir", str(exc)) from exc
        self.resources.callback(self.journal.close)
        self.alive_wall = -math.inf  # when the journal last heard the driver was alive
        self.resend_from: float | None = None  # re-send the results since then, when heard
        self.served_readers: set[bytes] = set()  # result subscriptions of the runs served
        cut = self.journal.cut()
        if cut is not None:
            self.get_logger().warn(f"{cut.task_id}: {cut.reason}; reported ABORTED")
        self.session.done.update(self.journal.done)  # never run again
        if self.journal.done:
            self.get_logger().info(f"journal {path}: {len(self.journal.done)} result(s) kept, "
                                   "sent again with the first queue")

    def activate(self) -> None:
        """Say the state; after a pause, back in service as ``set_state(IDLE)`` brings it."""
        with self.lock:
            if self.paused:
                self.paused = False
                self.back_in_service("activated: back in service")
            else:
                self.publish_status()

    def deactivate(self) -> None:
        """An operator's pause: what runs ends ABORTED, the telescope OFFLINE (a FAULT stands)."""
        with self.lock:
            self.run_fault_model(now_s(self))
            if self.state not in OUT_OF_SERVICE:
                self.out_of_service(Status.OFFLINE, "paused (deactivated)")
                self.paused = True

    # -- inputs ---------------------------------------------------------------------------

    def on_queue(self, msg: TelescopeQueue) -> None:
        """A queue revision: taken in at the instant it applies from (its stamp).

        One stamped ahead of this driver's clock (the site heard /clock first: at 5000x a
        step is 500 sim s) waits for it: the held queue runs up to there first, as offline
        -- applied at once, a 5-site night's telescope never tried the held queue's last task
        of the block (offline: SKIPPED, its window too short), ending that night's identity.
        """
        problem = queue_problem(msg, self.site.name, self.telescope.name, self.telescope.filters)
        latest = self.waiting_queues[-1] if self.waiting_queues else self  # newest accepted
        epoch, revision = latest.epoch, latest.revision
        if not problem and (msg.epoch, msg.revision) <= (epoch, revision):
            problem = (  # a stale latched copy, or a repeat
                f"revision={msg.revision} of epoch={msg.epoch} is not after the held "
                f"revision {revision} of epoch {epoch}"
            )
        if not self.diagnostics.accept("queue", problem):
            return
        with self.lock:
            self.waiting_queues.append(msg)
            self.tick()

    def due(self, msg: TelescopeQueue) -> bool:
        """Whether revision ``msg`` is taken in now: the held queue ran up to its instant.

        The clock reached its stamp and the sky up to it is known: a visit of the held queue
        that ends before ``at`` but waits for its slot's SiteConditions (a 500 s clock step
        brings the clock before the weather's reports) must be judged, and the task after it
        tried, first -- taken in at once, the visit in hand yielded to the new queue and the
        held queue's next task was never tried (a 5-site night's last difference to offline).
        """
        at = from_time_msg(msg.header.stamp)
        if not at:  # unstamped: from now, as it came
            return True
        return at <= now_s(self) and self.condition_at(at - 1e-6) is not None

    def queue_instant(self, msg: TelescopeQueue) -> float:
        """Where ``msg`` applies from: its stamp (unstamped: now)."""
        return from_time_msg(msg.header.stamp) or now_s(self)

    def take_queue(self, msg: TelescopeQueue) -> None:
        """Take in ``msg``, due now: the held queue ran up to now (:meth:`tick`)."""
        tasks = [task_from_msg(t) for t in msg.tasks]
        new_run = msg.epoch != self.epoch  # a site-scheduler run this driver has not served
        session = self.session
        if tasks:
            start = horizon_of(self.config, min(t.start for t in tasks)).start
            if start != self.horizon_start:  # a new horizon: the simulator starts afresh
                self.horizon_start = start
                session.mount = Mount(free_at=start)
                self.journal.forget_before(start - horizon_of(self.config, start).duration_s)
        self.plan_id = msg.plan_id
        self.epoch, self.revision = msg.epoch, msg.revision
        # at the instant the revision applies from, however late it came
        at = min(self.queue_instant(msg), now_s(self))
        record = session.take_queue(tasks, at, self.sky_at, f"queue revision {msg.revision}")
        if record is not None:
            self.publish_result(record)
        self.journal.undone(session.done)
        if session.current is not None and session.current.condition is not None:
            self.journal.reshaped(session.records([session.current])[0])
        since = self.resend_start() if new_run else math.nan
        if not math.isnan(since):
            self.resend_from = since
        elif self.resend_from is None:
            self.served_readers = reader_ids(
                self, names.result_topic(self.site.name, self.telescope.name))

    def resend_start(self) -> float:
        """Whence a new site-scheduler run gets the journal's results (nan: nothing to send).

        The held horizon's start, else that of the journal's latest result: a site back after
        its last block queues nothing, and a restarted driver that had no queue since knows no
        horizon (seen: a chaos night whose two cut exposures' results stayed in the journals).
        """
        if not math.isnan(self.horizon_start):
            return self.horizon_start
        done = self.journal.results(-math.inf)
        return math.nan if not done else horizon_of(self.config, done[-1].start).start

    def resend_due(self) -> None:
        """Send the journal's results of the horizon again to a new site-scheduler run.

        Once the new run's result subscription is matched: a result published before it
        matched would be lost to it (it reads volatile). The graph still lists a killed run's
        subscription, under the same node name and matched, until its lease ends (seen: the
        re-send went to the dead reader only, and the visit's result never reached the
        restarted site) -- so the new run's reader is one this driver has not served, and the
        writer must be matched to every reader the graph lists (all are compatible with its
        reliable, transient_local offer).
        """
        if self.resend_from is None:
            return
        site, tel = self.site.name, self.telescope.name
        senders = {(i.node_namespace, i.node_name)
                   for i in self.get_publishers_info_by_topic(names.queue_topic(site, tel))}
        readers = self.get_subscriptions_info_by_topic(names.result_topic(site, tel))
        fresh = [i for i in readers if (i.node_namespace, i.node_name) in senders
                 and bytes(i.endpoint_gid) not in self.served_readers]
        if not fresh or self.result_pub.get_subscription_count() < len(readers):
            return
        self.served_readers = endpoint_ids(readers)
        records, self.resend_from = self.journal.results(self.resend_from), None
        for record in records:
            self.send(record)
        if records:
            self.get_logger().info(f"a new site-scheduler run: re-sent {len(records)} result(s)")

    def on_conditions(self, msg: SiteConditions) -> None:
        """A weather report: taken in once the clock reaches its stamp (:meth:`tick`).

        The weather hears /clock first as often as not (a step is 500 sim s at 5000x): a dome
        closing taken in at once aborted the visit in hand at the closing though it had ended
        before, and the task after it, which offline ran before the closing, was never tried.
        """
        if not self.diagnostics.accept("conditions", conditions_problem(msg, self.site.name)):
            return
        with self.lock:
            self.conditions_heard_at = time.monotonic()
            if self.weather_silent:
                self.weather_silent = False
                self.get_logger().info("the weather station reports again")
            self.waiting_conditions.append(msg)
            self.tick()

    def take_conditions(self, msg: SiteConditions) -> None:
        """Take in a report whose instant the held queue has run up to; follow the dome.

        One older than the last taken in, or the same again, is a repeat the station sent a
        late reader of the topic (nodes/weather.py): ignored, the dome it shows is past.
        """
        stamp = from_time_msg(msg.header.stamp)
        cond = Conditions(bool(msg.dome_open), msg.cloud_fraction, msg.seeing_arcsec)
        if self.conditions and (stamp < self.conditions[-1][0]
                                or self.conditions[-1] == (stamp, cond)):
            return
        self.run_fault_model(stamp)  # the faults before this report act before it
        self.conditions = [c for c in self.conditions if c[0] < stamp][-500:] + [(stamp, cond)]
        was_open, self.dome_open = self.dome_open, cond.dome_open
        if was_open and not cond.dome_open:
            self.stop_goal("dome closed", stamp)
            self.abort("dome closed", at=stamp)
            if self.state not in OUT_OF_SERVICE:  # a fault outlasts the dome: CLOSED would
                self.set_state(Status.CLOSED, "dome closed", at=stamp)  # be in service
        elif cond.dome_open and self.state == Status.CLOSED:
            self.set_state(Status.IDLE, "dome open", at=stamp)

    def condition_at(self, t: float) -> Conditions | None:
        """The conditions of ``t``'s slot; None until that slot's report came.

        Once a weather station was heard it reports every slot, however late a loaded process
        hears it: waiting for the report (not for a sim-time deadline) is what keeps a dome
        closing from arriving after the visit it aborts was judged. Never heard: the default,
        or with ``expect_weather`` None until the first report (a driver that matched the
        station late must not judge the first visits under a sky it never had); silent for
        ``weather_timeout_s`` wall seconds: the last conditions heard.
        """
        if not self.conditions:
            return None if self.awaiting_first_report() else self.default_conditions
        horizon = horizon_of(self.config, t)
        slot = horizon.start + (t - horizon.start) // horizon.slot_s * horizon.slot_s
        latest = [(s, c) for s, c in self.conditions if s <= t]
        if self.conditions[-1][0] < slot and not self.weather_gone():
            return None  # the report of this slot is on its way (the weather reports each)
        if latest and latest[-1][0] < slot <= self.conditions[-1][0]:
            self.note_missing_slot(slot, latest[-1][0])
        return latest[-1][1] if latest else self.default_conditions

    def note_missing_slot(self, slot: float, used: float) -> None:
        """A later report came, this slot's never did: say so once (never silently).

        The contract asks a station for a report every slot; one that skipped a slot leaves
        its visits judged under the report before (the mock weather did at a horizon's last
        slot until 2026-12-25, and only the comparison of quality values showed it).
        """
        if slot in self.missing_slots:
            return
        self.missing_slots.append(slot)
        self.n_missing_slots += 1
        self.get_logger().warn(
            f"no SiteConditions of the slot at {slot:.0f} (a later one came): its visits are "
            f"judged with the report of {used:.0f}")

    def awaiting_first_report(self) -> bool:
        """``expect_weather``, nothing heard yet, and not given up on (``weather_timeout_s``).

        The wait starts once ROS time reaches a horizon: no report is due before the first
        slot (a night at 1x starts a minute ahead of it).
        """
        if self.conditions or not self.expect_weather:
            return False
        now = now_s(self)
        return now < horizon_of(self.config, now).start or not self.weather_gone()

    def weather_gone(self) -> bool:
        """No report for ``weather_timeout_s`` wall seconds: the station is taken as down.

        Before the first report the wait counts from the first need of one, not from the
        process's start: it can wait longer than that for its graph before the night begins.
        """
        if self.weather_needed_at == -math.inf:
            self.weather_needed_at = time.monotonic()
        since = max(self.conditions_heard_at, self.weather_needed_at)
        gone = time.monotonic() - since > self.weather_timeout_s
        if gone and not self.weather_silent:
            self.weather_silent = True
            self.get_logger().warn(f"no SiteConditions for {self.weather_timeout_s:g} s: going on "
                                   "with the last conditions heard")
        return gone

    def sky_at(self, t: float) -> Conditions:
        """The conditions of ``t`` as known now; the last heard while its slot's is on its way.

        An abort mid-slew meets the sky of a start the telescope never reached: its dome is
        likelier as last reported than as the default's open. Nothing heard: the default.
        """
        if (known := self.condition_at(t)) is not None:
            return known
        return self.conditions[-1][1] if self.conditions else self.default_conditions

    # -- execution ------------------------------------------------------------------------

    def tick(self) -> None:
        """Advance the queue's session to the current ROS time; publish what finished.

        The weather reports and queue revisions due by then are taken in on the way, each once
        the held queue ran up to its instant (the faults that came first act first).
        """
        with self.lock:
            reports = self.waiting_conditions
            while reports and (at := from_time_msg(reports[0].header.stamp)) <= now_s(self):
                if self.executing():  # the held queue up to the report's instant, not past it
                    self.advance(until=at)
                self.take_conditions(reports.pop(0))
            self.run_fault_model(now_s(self))
            waiting = self.waiting_queues
            while waiting and self.due(waiting[0]):
                if self.executing():
                    self.advance()
                self.take_queue(waiting.pop(0))
            self.resend_due()  # a new run's queue: its results again
            if self.executing():
                self.advance()
            self.wake_at(self.next_instant())

    def executing(self) -> bool:
        """Whether the queue runs by itself now (not inactive, under a goal, down or closed)."""
        return (self.active and self.goal is None
                and self.state not in (*OUT_OF_SERVICE, Status.CLOSED))

    def advance(self, until: float | None = None) -> None:
        """Carry the session to ``until`` (default: now), publishing what finished."""
        session = self.session
        session.advance(now_s(self) if until is None else until, self.condition_at,
                        listener=self.on_phase)
        if self.journal.path is not None and time.monotonic() - self.alive_wall >= 1.0:
            self.alive_wall = time.monotonic()
            self.journal.alive(now_s(self))
        step = session.current
        if step is None:
            self.set_state(Status.IDLE, "queue done" if session.tasks else "no queue")
        elif not step.started:
            self.set_state(Status.IDLE, f"next task {step.task.task_id} at {step.begin:.0f}")

    def next_instant(self) -> float | None:
        """The next instant ahead the driver must act at (``None``: none ahead).

        A modelled fault or repair, or a phase of the visit in hand: its result is out at its
        end, not a periodic tick later (the sim clock may hold just past that end for a
        re-plan, which must read it).
        """
        ahead = [self.fault_schedule.next_at(), *map(self.queue_instant, self.waiting_queues),
                 *(from_time_msg(m.header.stamp) for m in self.waiting_conditions)]
        if self.executing():
            ahead.append(self.session.next_instant())
        now = now_s(self)
        return min((t for t in ahead if t is not None and t > now), default=None)

    # -- the fault model (mock hardware) -------------------------------------------------

    def run_fault_model(self, until: float) -> None:
        """Fail and repair at the instants the seeded fault model gives (``faults`` section).

        The schedule is :func:`simulate_faults` of this telescope for the horizon and seed the
        offline simulator uses, so both runs meet the same faults; each acts at its own instant
        (the visit in hand is aborted there, the status is stamped with it), however late the
        clock callback that notices it runs.
        """
        if fault_rates(self.config.faults, self.telescope)[0] <= 0.0:
            return
        if (until := self.reported_until(until)) is None:
            return
        events = self.fault_schedule.due(until)
        horizon = horizon_of(self.config, until)
        # a later horizon draws its own faults (a late report of an earlier one replays none)
        if horizon.start > self.fault_horizon:
            self.fault_horizon = horizon.start
            day, seed = day_of(self.config, until), self.config.simulation.seed
            mine = replace(self.site, telescopes=(self.telescope,))
            self.fault_schedule = FaultSchedule(
                tuple(simulate_faults([mine], horizon, self.config.faults, seed + day)))
            events += self.fault_schedule.due(until)
        for at, down in events:
            if down:
                self.fail(at)
            else:
                self.repair(at)

    def reported_until(self, t: float) -> float | None:
        """``t``, or less: the end of the last slot whose SiteConditions report came.

        A fault waits for the report of its slot as a visit's judgement does: the visits before
        it are decided under their own conditions first (the sim clock holds at the fault, so
        the report comes). Never heard, or silent for ``weather_timeout_s``: ``t``; None while
        the first report is awaited (``expect_weather``).
        """
        if self.awaiting_first_report():
            return None
        if not self.conditions or self.weather_gone():
            return t
        last = self.conditions[-1][0]
        return min(t, last + horizon_of(self.config, last).slot_s - 1e-6)

    def wake_at(self, at: float | None) -> None:
        """Tick at ``at`` on the ROS clock (:meth:`next_instant`).

        The sim clock holds at a modelled instant until the site has answered, and just past a
        re-plan's until it is out: the driver must act there, not at its next periodic tick.
        """
        if at == self.wake_instant:
            return
        if self.wake_timer is not None:
            self.destroy_timer(self.wake_timer)
        self.wake_timer, self.wake_instant = None, at
        if at is not None:
            self.wake_timer = self.create_timer(max(at - now_s(self), 1e-6), self.tick,
                                                callback_group=self.tick_timer.callback_group)

    def fail(self, at: float) -> None:
        """A modelled fault begins at ``at``: the queue runs up to it, then as set_state(FAULT)."""
        if self.state in OUT_OF_SERVICE:
            return  # already out of service by set_state: that state stands
        if self.active and self.goal is None and self.state != Status.CLOSED:
            self.session.advance(at, self.condition_at, listener=self.on_phase)
        why = f"telescope {self.telescope.name} fault: fault model"
        self.stop_goal(why, at)
        self.abort(why, at=at)
        self.set_state(Status.FAULT, "fault model: failed", at=at)
        self.model_fault = True

    def repair(self, at: float) -> None:
        """The modelled fault ends at ``at``: back in service, as set_state(IDLE) at ``at``."""
        if not self.model_fault or self.state != Status.FAULT:
            return  # an operator's set_state took over
        self.model_fault = False
        mount = self.session.mount
        mount.free_at = max(mount.free_at, at)
        self.set_state(Status.IDLE if self.dome_open else Status.CLOSED,
                       "fault model: repaired", at=at)

    def on_phase(self, phase: str, step: Step) -> None:
        """The session's news of a queue visit: its state, its result."""
        if phase == "slew":  # announced even when the clock jumped past the slew
            self.set_state(Status.SLEWING, f"slewing to field {step.task.field_id}")
        elif phase == "expose":
            self.journal.begin(self.session.records([step])[0], now_s(self))
            self.set_state(Status.EXPOSING, f"exposing field {step.task.field_id}")
        else:
            self.publish_result(self.session.records([step])[0])

    def abort(self, reason: str, at: float | None = None) -> None:
        """Stop the visit in hand at ``at`` (default now): an ABORTED result if it had begun."""
        at = now_s(self) if at is None else at
        record = self.session.abort(at, reason, self.sky_at)
        if record is not None:
            self.publish_result(record)
        self.journal.undone(self.session.done)

    def publish_result(self, record: ObservationRecord) -> ObservationResult:
        """Journal the result (the task is done), then send it."""
        self.journal.finished(record)
        return self.send(record)

    def send(self, record: ObservationRecord) -> ObservationResult:
        msg = record_to_msg(record)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.site.name
        self.result_pub.publish(msg)
        self.n_results += 1
        return msg

    # -- state ----------------------------------------------------------------------------

    def set_state(self, state: int, reason: str, at: float | None = None) -> None:
        """Change state and say so; the status is stamped ``at`` (default now).

        Inactive, the state stays what the pause made it (OFFLINE) until activated.
        """
        with self.lock:
            if self.active and (state, reason) != (self.state, self.reason):
                self.state, self.reason = state, reason
                self.publish_status(at)

    def current_task_id(self) -> str:
        step = self.goal or self.session.current
        return step.task.task_id if step is not None and step.started else ""

    def publish_status(self, at: float | None = None) -> None:
        """The status now; stamped ``at`` when it reports a change of that instant (a fault)."""
        with self.lock:  # the periodic status and a change never share a sequence number
            if not self.active:
                return
            ra, dec = self.session.mount.pointing
            alt = az = math.nan
            if not math.isnan(ra):
                alt_a, az_a = altaz_deg(self.site, ra, dec, now_s(self))
                alt, az = float(alt_a), float(az_a)
            self.sequence += 1
            msg = Status(
                site=self.site.name,
                telescope=self.telescope.name,
                state=self.state,
                current_task_id=self.current_task_id(),
                ra_deg=float(ra),
                dec_deg=float(dec),
                alt_deg=alt,
                az_deg=az,
                queue_epoch=self.epoch,
                queue_revision=self.revision,
                sequence=self.sequence,
                reason=self.reason,
            )
            msg.header.stamp = self.get_clock().now().to_msg() if at is None else to_time_msg(at)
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
        if not self.active:
            response.reason = f"the driver is {self.lifecycle_state} (paused): activate it first"
            return response
        with self.lock:
            self.run_fault_model(now_s(self))
            response.previous_state = self.state
            if request.state == Status.IDLE and self.state not in OUT_OF_SERVICE:
                response.reason = (
                    f"telescope is {STATE_NAMES[self.state]}, already in service: IDLE clears "
                    "FAULT or OFFLINE only (OFFLINE aborts an exposure)"
                )
                return response
            reason = request.reason or f"set_state {name}"
            self.model_fault = False  # the operator's state replaces the model's
            if request.state in OUT_OF_SERVICE:
                self.out_of_service(request.state, reason)
            else:
                self.back_in_service(reason)
            response.success = True
            response.reason = f"now {STATE_NAMES[self.state]}"
            return response

    def out_of_service(self, state: int, reason: str) -> None:
        """FAULT or OFFLINE now: the goal and the visit in hand end ABORTED with ``reason``."""
        why = f"telescope {self.telescope.name} {STATE_NAMES[state].lower()}: {reason}"
        self.stop_goal(why, now_s(self))
        self.abort(why)
        self.set_state(state, reason)

    def back_in_service(self, reason: str) -> None:
        """IDLE now (CLOSED under a shut dome): the queue goes on from here."""
        mount = self.session.mount
        mount.free_at = max(mount.free_at, now_s(self))
        self.set_state(Status.IDLE if self.dome_open else Status.CLOSED, reason)
        self.tick()

    # -- ExecuteObservation: a single-goal server -----------------------------------------

    def on_goal(self, goal) -> GoalResponse:
        problem = task_problem(
            goal.task, self.site.name, self.telescope.name, self.telescope.filters
        )
        if not self.diagnostics.accept("execute_observation goal", problem):
            return GoalResponse.REJECT
        with self.lock:
            queue_step = self.session.current
            if not self.active:
                busy = f"driver {self.lifecycle_state} (paused)"
            elif self.goal is not None:
                busy = f"goal {self.goal.task.task_id} running"
            elif queue_step is not None and queue_step.started:
                busy = f"queue task {queue_step.task.task_id} running"
            elif self.state != Status.IDLE:
                busy = f"telescope {STATE_NAMES[self.state]}"
            else:
                task = task_from_msg(goal.task)
                visit = plan_visit(task, self.telescope, self.session.mount.pointing,
                                   now=now_s(self), limits=self.limits)
                self.goal, self.goal_stop = Step(task, visit, started=True), None
                return GoalResponse.ACCEPT
        self.get_logger().warn(f"goal {goal.task.task_id} refused: {busy}")
        return GoalResponse.REJECT

    def stop_goal(self, reason: str, at: float) -> None:
        """Make the running goal end ABORTED at ``at`` (FAULT, OFFLINE, the dome closing)."""
        if self.goal is not None and self.goal_stop is None:
            self.goal_stop = (reason, at)
            self.wake_goal()

    def on_cancel(self, goal_handle) -> CancelResponse:
        """Accept, and wake the goal: it ends at the cancel, not at its next phase."""
        with self.lock:
            self.cancelling = goal_handle
            self.wake_goal()
        return CancelResponse.ACCEPT

    def wake_goal(self) -> None:
        """Resume the goal's coroutine (a phase instant came, or it must end)."""
        with self.lock:
            if self.goal_wake is not None and not self.goal_wake.done():
                self.goal_wake.set_result(None)

    def goal_wake_after(self, seconds: float, clock: Clock | None = None) -> Future:
        """A future done ``seconds`` from now on ``clock`` (default ROS time) or at a wake_goal.

        Its done callback (dropping the timer) runs as an executor task: creating that task
        wakes the executor's wait, which then resumes the coroutine awaiting the future.
        """
        wake = Future(executor=self.executor)
        timer = self.create_timer(max(seconds, 1e-6), self.wake_goal, clock=clock,
                                  callback_group=self.goal_timers)
        wake.add_done_callback(lambda _done: self.destroy_timer(timer))
        self.goal_wake = wake
        return wake

    async def execute(self, goal_handle):
        """Run the accepted goal's visit on the ROS clock, with phase feedback."""
        try:
            return await self._execute(goal_handle, self.goal)
        finally:
            with self.lock:
                self.goal = self.goal_stop = self.goal_wake = self.cancelling = None

    async def _execute(self, goal_handle, step: Step):
        """The goal's loop: act on what is due, then await the next instant that matters.

        Between wake-ups it holds no thread and no lock, so queue, /clock, set_state and the
        cancel run meanwhile however many threads the executor has.
        """
        last_phase = ""
        while True:
            with self.lock:
                now = now_s(self)
                if self.goal_stop is None and goal_handle.is_cancel_requested:
                    record = self.session.abort_record(step, now, "cancelled", self.sky_at)
                    goal_handle.canceled()
                    self.set_state(Status.IDLE, f"action {step.task.task_id} cancelled")
                    return ExecuteObservation.Result(result=self.publish_result(record))
                if self.goal_stop is not None:  # the state is FAULT, OFFLINE or CLOSED now
                    reason, at = self.goal_stop
                    record = self.session.abort_record(step, at, reason, self.sky_at)
                    goal_handle.abort()
                    return ExecuteObservation.Result(result=self.publish_result(record))
                if self.cancelling is goal_handle:  # accepted; marked CANCELING right after
                    wake = self.goal_wake_after(0.005, Clock(clock_type=STEADY))
                elif now >= step.visit.end:
                    break
                else:
                    phase, progress = self.session.phase_at(step, now)
                    if phase != last_phase:
                        last_phase = phase
                        state = (Status.SLEWING if phase in ("slew", "settle")
                                 else Status.EXPOSING)
                        self.set_state(state, f"action: {phase} field {step.task.field_id}")
                        goal_handle.publish_feedback(ExecuteObservation.Feedback(
                            progress=progress, state=state, phase=phase))
                    edge = min(m for m in self.session.phase_marks(step) if m > now)
                    wake = self.goal_wake_after(edge - now)
            await wake
        with self.lock:
            self.session.meet(step, self.sky_at(step.visit.start))
            msg = self.publish_result(self.session.records([step])[0])
            goal_handle.succeed()
            self.set_state(Status.IDLE, f"action {step.task.task_id} done")
            return ExecuteObservation.Result(result=msg)

    def diagnose(self):
        level = WARN if self.state in OUT_OF_SERVICE else OK
        return (
            level,
            f"{STATE_NAMES[self.state]}: {self.reason}",
            {
                "queue_revision": self.revision,
                "queue_revisions_waiting": ",".join(str(m.revision) for m in self.waiting_queues),
                "plan_id": self.plan_id,
                "tasks_in_queue": len(self.session.tasks),
                "tasks_done": len(self.session.done),
                "results_published": self.n_results,
                "weather_silent": self.weather_silent,
                "weather_slots_missing": self.n_missing_slots,
            },
        )


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``tasched-telescope-driver`` (``-r __ns:=/<site>/<tel>``)."""
    return run_nodes(lambda: [TelescopeDriver()], args)


if __name__ == "__main__":
    raise SystemExit(main())
