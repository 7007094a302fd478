"""The driver conformance rules: drive a running driver node through docs/interfaces.md.

The kit plays the site scheduler and the world: it owns ``/clock`` (so the driver under test
runs with ``use_sim_time:=true``), publishes SiteConditions at every slot boundary, sends
queues, calls ``set_state`` and the optional action, and watches ``status`` and ``result``.
Each rule is one numbered point of the contract; the rules run in one fixed order on one
simulated timeline (a driver cannot go back in time), each on tasks of its own, so a failing
rule does not make the later ones fail. Rules that depend on wall time (a status at least
every 10 s) wait that long.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from rclpy.action import ActionClient
from rosgraph_msgs.msg import Clock
from tasched_interfaces.action import ExecuteObservation
from tasched_interfaces.msg import ObservationResult, SiteConditions, TelescopeQueue
from tasched_interfaces.msg import TelescopeStatus as Status
from tasched_interfaces.srv import SetTelescopeState

from tasched_ros.conformance.scene import Scene
from tasched_ros.core.model import ObservationTask
from tasched_ros.ros import names, qos
from tasched_ros.ros.convert import task_to_msg
from tasched_ros.ros.harness import RosHarness, RosTimeout
from tasched_ros.ros.timeconv import from_time_msg, to_time_msg
from tasched_ros.ros.validate import result_problem

CLOCK_STEP_S = 10.0  # sim seconds per /clock message
CLOCK_PAUSE_S = 0.003  # wall seconds between them (the driver keeps up)
SETTLE_S = 0.5  # wall seconds for a queue the driver should ignore to have been seen
CLOCK_REPEAT_S = 0.05  # wall seconds between repeats of the clock's time while the kit waits
STATUS_PERIOD_S = 10.0  # the contract: a status at least this often (wall)


@dataclass
class RuleResult:
    """One rule's verdict, with what was seen."""

    rule: str
    passed: bool
    detail: str

    def line(self) -> str:
        return f"{'PASS' if self.passed else 'FAIL'} {self.rule}: {self.detail}"


#: The rules in the order they run: name -> the contract point it checks.
RULES = {
    "status_latched": "a late joiner gets the driver's status: its site, telescope, a state",
    "waits_for_window": "nothing slews or exposes before a task's start",
    "result_fields": "one result per task, with the task's ids and valid values",
    "within_window": "the visit starts at or after start and ends (readout included) by end",
    "fills_window": "the visit fills the window with exposure + readout cycles",
    "skips_short_window": "a window too short for one exposure is reported SKIPPED with a reason",
    "finished_not_repeated": "a finished task repeated in a new revision is not run again",
    "skips_below_limits": "a field under the horizon is reported SKIPPED (not FAILED) with a "
                          "reason",
    "lower_revision_ignored": "a queue with a lower revision of the same epoch is ignored",
    "equal_revision_ignored": "a repeat of the held revision is ignored",
    "new_epoch_taken": "a new epoch's revision 1 replaces the held queue",
    "reserve_when_idle": "a reserve runs in idle time, ends by the next task's start; "
                         "an unused one is not reported",
    "status_every_change": "every status reaches a TELESCOPE_STATUS_QOS reader, numbered "
                           "1, 2, 3 without a gap; SLEWING and EXPOSING are seen",
    "set_state": "IDLE refused while exposing; other telescope, unknown state refused; "
                 "FAULT aborts; IDLE from FAULT back in service; previous_state right",
    "dome_closing": "the dome closing aborts the exposure and makes the driver CLOSED; "
                    "reopening makes it IDLE",
    "bad_queue_ignored": "a queue with an invalid task (empty filter) is not taken",
    "status_periodic": "a status at least every 10 s of wall time",
    "action": "(optional) ExecuteObservation: feedback in [0, 1], the result also on "
              "`result`; cancelling aborts",
}


@dataclass
class DriverSession:
    """The kit's side of the graph for one driver; see the module docstring."""

    ros: RosHarness
    scene: Scene
    timeout_s: float = 30.0
    epoch: int = field(default_factory=time.time_ns)
    dome_open: bool = True

    def __post_init__(self) -> None:
        site, tel = self.scene.site.name, self.scene.telescope.name
        node = self.ros.node
        self.statuses = self.ros.collect(Status, names.status_topic(site, tel),
                                         qos.TELESCOPE_STATUS_QOS)
        self.results = self.ros.collect(ObservationResult, names.result_topic(site, tel),
                                        qos.TELESCOPE_RESULT_QOS)
        self.clock_pub = node.create_publisher(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)
        self.queue_pub = node.create_publisher(TelescopeQueue, names.queue_topic(site, tel),
                                               qos.TELESCOPE_QUEUE_QOS)
        self.weather_pub = node.create_publisher(SiteConditions,
                                                 names.site_conditions_topic(site),
                                                 qos.SITE_CONDITIONS_QOS)
        self.slot_s = 300.0
        self.now = self.scene.start - self.slot_s
        self.n_tasks = 0

    # -- the world ------------------------------------------------------------------------

    def connect(self) -> None:
        """Wait for the driver's queue subscription and /clock subscription, start time."""
        self.ros.wait_for(lambda: self.queue_pub.get_subscription_count() >= 1,
                          self.timeout_s, "the driver's queue subscription")
        self.ros.wait_for(lambda: self.clock_pub.get_subscription_count() >= 1,
                          self.timeout_s, "a /clock subscription (use_sim_time:=true)")
        self.publish_conditions(self.now)
        self.clock_pub.publish(Clock(clock=to_time_msg(self.now)))

    def publish_conditions(self, stamp: float) -> None:
        msg = SiteConditions(site=self.scene.site.name, dome_open=self.dome_open,
                             cloud_fraction=0.0, seeing_arcsec=1.0, wind_speed_m_s=3.0,
                             humidity_percent=30.0)
        msg.header.stamp = to_time_msg(stamp)
        self.weather_pub.publish(msg)

    def advance(self, to: float) -> None:
        """Run the clock to ``to``; conditions go out at each slot boundary, as a station's."""
        while self.now < to:
            nxt = min(self.now + CLOCK_STEP_S, to)
            boundary = math.floor(nxt / self.slot_s) * self.slot_s
            if boundary > self.now:
                self.publish_conditions(boundary)
            self.now = nxt
            self.clock_pub.publish(Clock(clock=to_time_msg(self.now)))
            time.sleep(CLOCK_PAUSE_S)

    def at(self, offset_s: float) -> float:
        return self.scene.start + offset_s

    def task(self, start: float, end: float, *, reserve: bool = False, field_k: int = 0,
             **change) -> ObservationTask:
        """A task of the kit's on field ``field_k`` of the scene (-1: the one below)."""
        self.n_tasks += 1
        ra, dec = self.scene.below if field_k < 0 else self.scene.fields[field_k]
        values = dict(task_id=f"conformance-{self.n_tasks}", block_id=f"cblock-{self.n_tasks}",
                      field_id=900000 + self.n_tasks, ra_deg=ra, dec_deg=dec,
                      site=self.scene.site.name, telescope=self.scene.telescope.name,
                      start=start, end=end, reserve=reserve, filter=self.scene.filter,
                      exposure_s=self.scene.exposure_s, **change)
        return ObservationTask(**values)

    def send(self, tasks: list[ObservationTask], revision: int, epoch: int | None = None,
             broken: Callable[[TelescopeQueue], None] | None = None) -> TelescopeQueue:
        msg = TelescopeQueue(site=self.scene.site.name, telescope=self.scene.telescope.name,
                             plan_id="conformance", epoch=self.epoch if epoch is None else epoch,
                             revision=revision, tasks=[task_to_msg(t) for t in tasks])
        if broken is not None:
            broken(msg)
        msg.header.stamp = to_time_msg(self.now)
        pair, seen = (msg.epoch, msg.revision), len(self.statuses)
        fresh = not self.statuses or pair != (self.statuses[-1].queue_epoch,
                                              self.statuses[-1].queue_revision)
        self.queue_pub.publish(msg)
        # The driver's queue reader keeps one message: one queue at a time. The next may go
        # once a status shows this one taken, or SETTLE_S later (one the driver must ignore,
        # or one that repeats what it holds, shows nothing).
        self.wait(lambda: fresh and self.holding(*pair, since=seen), "the queue taken", SETTLE_S)
        return msg

    def exposing(self, task: ObservationTask, revision: int) -> bool:
        """Queue ``task`` alone and run the clock into its exposures; True once EXPOSING."""
        self.send([task], revision)
        self.advance(task.start + 3 * self.scene.cycle_s)
        return self.wait(lambda: self.state() == Status.EXPOSING, "exposing")

    def holding(self, epoch: int, revision: int, since: int = 0) -> bool:
        """Whether a status (from the ``since``-th on) shows the driver holding that queue."""
        return any((s.queue_epoch, s.queue_revision) == (epoch, revision)
                   for s in self.statuses[since:])

    def wait(self, predicate: Callable[[], object], what: str,
             timeout_s: float | None = None) -> bool:
        """True once ``predicate`` holds; False after the timeout (a rule fails, not the kit).

        Meanwhile the clock's time goes out again every CLOCK_REPEAT_S: rclpy reads /clock
        best effort, and a loaded driver that lost the last message would wait for a time
        that already came (a goal's end, a result).
        """
        repeat_at = time.monotonic() + CLOCK_REPEAT_S

        def done() -> object:
            nonlocal repeat_at
            if time.monotonic() >= repeat_at:
                repeat_at += CLOCK_REPEAT_S
                self.clock_pub.publish(Clock(clock=to_time_msg(self.now)))
            return predicate()

        try:
            self.ros.wait_for(done, timeout_s or self.timeout_s, what)
        except RosTimeout:
            return False
        return True

    def state(self) -> int | None:
        """The driver's latest state (None before its first status)."""
        return self.statuses[-1].state if self.statuses else None

    def results_of(self, task: ObservationTask) -> list[ObservationResult]:
        return [r for r in self.results if r.task_id == task.task_id]

    def set_state(self, state: int, telescope: str | None = None):
        req = SetTelescopeState.Request(site=self.scene.site.name,
                                        telescope=telescope or self.scene.telescope.name,
                                        state=state, reason="conformance")
        service = names.set_state_service(self.scene.site.name, self.scene.telescope.name)
        return self.ros.call(SetTelescopeState, service, req, self.timeout_s)


def run_driver_rules(session: DriverSession, *, action: bool = True) -> list[RuleResult]:
    """Every rule, in order, against the driver the session talks to."""
    out: list[RuleResult] = []
    for name, passed, detail in _rules(session, action):
        out.append(RuleResult(name, bool(passed), detail))
    return out


def _rules(s: DriverSession, action: bool) -> Iterator[tuple[str, bool, str]]:
    scene = s.scene
    cycle = scene.cycle_s
    s.connect()
    got = s.wait(lambda: s.statuses, "the latched status")
    last = s.statuses[-1] if s.statuses else None
    yield ("status_latched", got and last.site == scene.site.name
           and last.telescope == scene.telescope.name and last.state in (Status.IDLE,),
           f"{len(s.statuses)} status(es); last {last.state if last else None}")

    # one task, its window and its result
    a = s.task(s.at(300), s.at(900))
    s.send([a], 1)
    accepted = s.wait(lambda: s.holding(s.epoch, 1), "revision 1 in the status")
    n_before = len(s.statuses)
    s.advance(a.start - 2 * CLOCK_STEP_S)
    time.sleep(SETTLE_S)
    early = [st.state for st in s.statuses[n_before:] if st.state in (Status.SLEWING,
                                                                     Status.EXPOSING)]
    yield ("waits_for_window", accepted and not early and not s.results_of(a),
           f"queue taken: {accepted}; states before start: {early or 'none'}")
    s.advance(a.end + cycle)
    s.wait(lambda: s.results_of(a), "the result of the first task")
    res = s.results_of(a)
    r = res[0] if res else None
    telescopes = {scene.site.name: (scene.telescope.name,)}
    problem = result_problem(r, telescopes) if r else "no result"
    ok_ids = r is not None and (r.block_id, r.field_id) == (a.block_id, a.field_id)
    yield ("result_fields", len(res) == 1 and not problem and ok_ids
           and r.outcome == ObservationResult.COMPLETED,
           f"{len(res)} result(s); {problem or 'fields valid'}; outcome "
           f"{r.outcome if r else None}")
    r0, r1 = (from_time_msg(r.start), from_time_msg(r.end)) if r else (math.nan, math.nan)
    yield ("within_window", a.start <= r0 <= r1 <= a.end + 1e-6,
           f"visit [{r0 - a.start:+.1f}, {r1 - a.start:+.1f}] s in window [0, "
           f"{a.end - a.start:.0f}]")
    n = (r1 - r0) / cycle
    yield ("fills_window", a.end - r1 < cycle + 1e-6 and abs(n - round(n)) < 1e-3,
           f"{n:.2f} cycles of {cycle:.0f} s, ends {a.end - r1:.1f} s before the window end")

    # a short window, the finished task repeated as history
    b = s.task(s.at(1000), s.at(1000 + cycle / 2))
    s.send([a, b], 2)
    s.advance(b.end + 2 * cycle)
    s.wait(lambda: s.results_of(b), "the short task's result")
    rb = s.results_of(b)
    yield ("skips_short_window", len(rb) == 1 and rb[0].outcome == ObservationResult.SKIPPED
           and bool(rb[0].reason), f"{[(x.outcome, x.reason) for x in rb]}")
    yield ("finished_not_repeated", len(s.results_of(a)) == 1,
           f"{len(s.results_of(a))} result(s) for the task repeated as history")
    low = s.task(s.at(1100), s.at(1250), field_k=-1)
    s.send([low], 3)
    s.advance(low.end + cycle)
    s.wait(lambda: s.results_of(low), "the result of the task below the horizon")
    rl = s.results_of(low)
    yield ("skips_below_limits", len(rl) == 1 and rl[0].outcome == ObservationResult.SKIPPED
           and bool(rl[0].reason), f"{[(x.outcome, x.reason) for x in rl]}")

    # stale revisions, then a new epoch
    c = s.task(s.at(1300), s.at(1500))
    s.send([c], 1)
    d = s.task(s.at(1300), s.at(1500))
    s.send([d], 3)
    s.advance(s.at(1500) + cycle)
    time.sleep(SETTLE_S)
    yield ("lower_revision_ignored", not s.results_of(c), f"{len(s.results_of(c))} result(s)")
    yield ("equal_revision_ignored", not s.results_of(d), f"{len(s.results_of(d))} result(s)")
    s.epoch += 1
    e = s.task(s.at(1700), s.at(2000))
    s.send([e], 1)
    s.advance(e.end + cycle)
    got_e = s.wait(lambda: s.results_of(e), "the new epoch's task")
    yield ("new_epoch_taken", got_e and s.holding(s.epoch, 1),
           f"result: {got_e}; status holds ({s.epoch}, 1): {s.holding(s.epoch, 1)}")

    # reserves: from here on revisions start at 10, above anything a driver may still hold
    rev = 10
    regular = s.task(s.at(2700), s.at(3000), field_k=1)
    spare = s.task(s.at(2100), s.at(3300), reserve=True)
    unused = s.task(s.at(2100), s.at(2100 + cycle / 2), reserve=True)
    s.send([regular, spare, unused], rev)
    s.advance(regular.end + cycle)
    s.wait(lambda: s.results_of(regular), "the regular task after the reserve")
    rs = s.results_of(spare)
    ends = from_time_msg(rs[0].end) if rs else math.nan
    yield ("reserve_when_idle", len(rs) == 1 and ends <= regular.start + 1e-6
           and not s.results_of(unused) and len(s.results_of(regular)) == 1,
           f"reserve results {len(rs)}, ends {ends - regular.start:+.1f} s from the next "
           f"start; unused reported {len(s.results_of(unused))}")

    seqs = [st.sequence for st in s.statuses]
    states = {st.state for st in s.statuses}
    gapless = bool(seqs) and seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    yield ("status_every_change", gapless and {Status.SLEWING, Status.EXPOSING} <= states,
           f"{len(seqs)} statuses, sequence {seqs[:1]}..{seqs[-1:]}, gapless {gapless}; "
           f"states seen {sorted(states)}")

    # set_state while exposing
    rev += 1
    t = s.task(s.at(3400), s.at(4000), field_k=0)
    exposing = s.exposing(t, rev)
    n_before = len(s.statuses)
    idle = s.set_state(Status.IDLE)
    no_idle = all(st.state != Status.IDLE for st in s.statuses[n_before:])
    other = s.set_state(Status.FAULT, telescope="no_such_telescope")
    odd = s.set_state(42)
    fault = s.set_state(Status.FAULT)
    aborted = s.wait(lambda: s.results_of(t), "the aborted result")
    faulted = s.wait(lambda: s.state() == Status.FAULT, "FAULT")
    back = s.set_state(Status.IDLE)
    idle_again = s.wait(lambda: s.state() == Status.IDLE, "IDLE after the fault")
    rt = s.results_of(t)
    yield ("set_state", exposing and not idle.success and no_idle
           and idle.previous_state == Status.EXPOSING and not other.success
           and not odd.success and fault.success and aborted and faulted
           and rt[0].outcome == ObservationResult.ABORTED and back.success
           and back.previous_state == Status.FAULT and idle_again,
           f"IDLE while exposing -> {idle.success} ({idle.reason}); other telescope -> "
           f"{other.success}; state 42 -> {odd.success}; FAULT -> {fault.success}, result "
           f"{[x.outcome for x in rt]}; IDLE -> {back.success}")

    # the dome
    rev += 1
    u = s.task(s.at(4100), s.at(4700), field_k=1)
    exposing = s.exposing(u, rev)
    s.dome_open = False
    s.publish_conditions(s.now)
    closed = s.wait(lambda: s.state() == Status.CLOSED, "CLOSED")
    s.wait(lambda: s.results_of(u), "the aborted result")
    ru = s.results_of(u)
    s.dome_open = True
    s.publish_conditions(s.now)
    opened = s.wait(lambda: s.state() == Status.IDLE, "IDLE after the dome opened")
    yield ("dome_closing", exposing and closed and opened and len(ru) == 1
           and ru[0].outcome == ObservationResult.ABORTED,
           f"exposing {exposing}, CLOSED {closed}, result {[x.outcome for x in ru]}, "
           f"IDLE after {opened}")

    # a malformed queue
    held = (s.statuses[-1].queue_epoch, s.statuses[-1].queue_revision)
    w = s.task(s.at(4800), s.at(5000))

    def empty_filter(msg: TelescopeQueue) -> None:
        msg.tasks[0].filter = ""

    s.send([w], rev + 1, broken=empty_filter)
    s.advance(w.end + cycle)
    time.sleep(SETTLE_S)
    now_held = (s.statuses[-1].queue_epoch, s.statuses[-1].queue_revision)
    yield ("bad_queue_ignored", not s.results_of(w) and now_held == held,
           f"results {len(s.results_of(w))}; held {held} -> {now_held}")

    n_before = len(s.statuses)
    periodic = s.wait(lambda: len(s.statuses) > n_before, "a periodic status",
                      STATUS_PERIOD_S * 1.5)
    yield ("status_periodic", periodic, f"a status within {STATUS_PERIOD_S * 1.5:.0f} s: "
           f"{periodic}")

    if action:
        yield ("action", *_action_rule(s))


def _action_rule(s: DriverSession) -> tuple[bool, str]:
    name = names.execute_observation_action(s.scene.site.name, s.scene.telescope.name)
    client = ActionClient(s.ros.node, ExecuteObservation, name)
    try:
        if not client.wait_for_server(timeout_sec=2.0):
            return True, "no action server (optional): not checked"
        seen = []
        for cancel in (False, True):
            job, record, feedback = _run_goal(s, client, cancel)
            progress_ok = bool(feedback) and all(0.0 <= f.progress <= 1.0 for f in feedback)
            published = any(r.task_id == job.task_id for r in s.results)
            outcome = record.outcome if record is not None else None
            seen.append(f"{'cancelled' if cancel else 'full'} goal: outcome {outcome}, "
                        f"{len(feedback)} feedback, progress in [0, 1] {progress_ok}, "
                        f"also on result {published}")
            wanted = ObservationResult.ABORTED if cancel else ObservationResult.COMPLETED
            if not (progress_ok and published and outcome == wanted):
                return False, "; ".join(seen)
        return True, "; ".join(seen)
    finally:
        client.destroy()


def _run_goal(s: DriverSession, client: ActionClient, cancel: bool):
    """One goal run on the kit's clock: (task, its result or None, feedback)."""
    job = s.task(s.now + 60.0, s.now + 660.0)
    feedback: list = []
    sent = client.send_goal_async(ExecuteObservation.Goal(task=task_to_msg(job)),
                                  feedback_callback=lambda m: feedback.append(m.feedback))
    if not s.wait(sent.done, "goal acceptance") or not sent.result().accepted:
        return job, None, feedback
    handle = sent.result()
    result = handle.get_result_async()
    cancel_sent = False
    while not result.done() and s.now < job.end + 120.0:
        s.advance(s.now + CLOCK_STEP_S)
        if cancel and not cancel_sent and feedback:
            # cancel once the goal runs, and let the driver answer before the clock moves on
            # (else a loaded driver may reach the visit's end first and complete it)
            s.wait(handle.cancel_goal_async().done, "the cancel response")
            cancel_sent = True
    if not s.wait(result.done, "the action result"):
        return job, None, feedback
    return job, result.result().result.result, feedback
