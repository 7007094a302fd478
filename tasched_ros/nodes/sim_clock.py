"""``/sim_clock``: publishes ``/clock`` for a simulated night, holding while the global plans.

Sim time advances ``speed`` x wall time in ``rate_hz`` steps (``speed`` may be set mid-night:
:meth:`SimClock.on_parameters_set`). With ``hold_for_plans`` it stops at each horizon start
until a PlanStatistics stamped at or after it arrives: no sim time passes while the global
level solves, which keeps a night deterministic and the plan inside its first
slot whatever the solver's wall time. With ``hold_for_sites`` it also stays there until every
site of the run config has reported (SiteReport) that it holds that horizon's plan: a plan is only
out once it has arrived, and at 2000x a site whose discovery of the global scheduler takes one
more wall second would otherwise dispatch 2000 s late. A site that has not reported after
``site_report_timeout_s`` wall seconds is named in a warning and the clock goes on without it.

With the fault model on (``faults.mtbf_h`` > 0) it holds the same way at each modelled fault's
start and end (core/world/faults.py, the draw of every telescope of the run) until the site's
SiteReport shows the telescope out (or back): no sim time passes between the driver's FAULT
(or IDLE) and the queues the site sends in answer, as none passes offline, so no other
telescope begins a visit the new queues would not hold. With ``simulation.weather`` it holds
so at each dome change of the weather node's trace (core/world/weather.py, the same day and seed)
until the site's SiteReport lists none of its telescopes (closing) or again those a modelled fault
leaves in service (opening): every driver has then taken in the dome's state, so no visit the
offline run aborts at the closing ends COMPLETED because a loaded driver heard it late.

With automatic re-plans on (``replan.enabled``) it also feeds a
:class:`~tasched_ros.core.loop.replan.ReplanWatch` from the SiteReports, as the global
scheduler does, and holds just past each instant the watch finds a re-plan due
(:meth:`ReplanWatch.next_due`, the offline run's instants) until that re-plan's
PlanStatistics came, and again just past its start (where it takes over at the sites) until
every site reported holding it: no sim time passes while the global level re-plans or the sites
take the new plan, as none passes offline.
"""

from __future__ import annotations

import math
import time
from collections.abc import Collection, Sequence
from dataclasses import replace
from functools import partial
from typing import Protocol

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from tasched_interfaces.msg import PlanStatistics, SiteReport

from tasched_ros.core.config import parse_utc
from tasched_ros.core.errors import InputError
from tasched_ros.core.loop.replan import ReplanWatch, replan_horizon, replan_id
from tasched_ros.core.loop.survey_loop import day_weather, plan_id_for
from tasched_ros.core.world.faults import fault_events, faults_modelled, simulate_faults
from tasched_ros.core.world.weather import dome_events
from tasched_ros.nodes.common import (
    OK,
    WARN,
    Diagnostics,
    declare_run_config,
    declare_strings,
    steady_timer,
)
from tasched_ros.ros import names, qos
from tasched_ros.ros.event_handlers import WithoutEventHandlers
from tasched_ros.ros.params import ParameterError, declare
from tasched_ros.ros.runner import run_nodes
from tasched_ros.ros.timeconv import ns_to_time_msg, time_msg_to_ns
from tasched_ros.ros.validate import report_problem, stats_problem

NS = 1_000_000_000
HELD_REPEAT_S = 1.0  # wall seconds between repeats of a held time
WAITING_LOG_S = 10.0  # wall seconds between the lines naming the nodes the start waits for
LEAD_S = 60.0  # default start: this long before the first horizon
TAIL_S = 900.0  # default end: after the last horizon, past its final site reports


def hold_of(at: float) -> int:
    """The clock time (ns) that holds instant ``at``: 1 us past it, every node's clock there."""
    return math.ceil(at * NS) + 1000


class ModelledEvent(Protocol):
    """A modelled fault, repair or dome change the clock holds at (FaultEvent, DomeEvent)."""

    at: float
    site: str

    @property
    def label(self) -> str: ...

    def taken_in(self, telescopes_available: Collection[str]) -> bool: ...


def clock_subscribers(node: Node) -> set[str]:
    """The full names of the nodes with a /clock subscription, as ``node`` discovered them.

    Names, not a count: a node that starts with ``use_sim_time`` subscribes /clock before its
    process can hand its clock to a shared time source (ros/shared_time.py), so while a site
    process is being built it holds up to one subscription per node, and a count was met
    with processes still missing (seen: a 20-site night whose clock started before nine sites
    existed).
    """
    return {f"{i.node_namespace.rstrip('/')}/{i.node_name}"
            for i in node.get_subscriptions_info_by_topic(names.CLOCK_TOPIC)}


class SimClock(WithoutEventHandlers, Node):
    """The simulation clock; see the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__("sim_clock", **kwargs)
        cfg = declare_run_config(self, ("inputs", "horizon", "simulation", "faults", "weather",
                                        "replan"))
        days = declare(self, "days", 0, "horizons (0 = simulation.days)", int_range=(0, 3660))
        speed = declare(
            self, "speed", 1000.0, "sim seconds per wall second (settable mid-night)",
            float_range=(0.1, 1e5)
        )
        self.rate_hz = rate_hz = declare(
            self, "rate_hz", 50.0, "/clock messages per wall second", float_range=(1.0, 1000.0)
        )
        start = declare(self, "start_time", "", "ISO start ('' = first horizon - 60 s)")
        end = declare(self, "end_time", "", "ISO end ('' = last horizon end + 60 s)")
        self.hold = declare(self, "hold_for_plans", True, "hold at horizon starts until planned")
        hold_sites = declare(self, "hold_for_sites", True,
                             "also hold until every site reported the horizon's plan")
        self.report_timeout_s = declare(
            self, "site_report_timeout_s", 20.0,
            "wall seconds a held clock waits for the sites' reports", float_range=(0.0, 3600.0)
        )
        self.wait_nodes = frozenset(declare_strings(
            self, "wait_for_nodes",
            "start once these nodes (full names, e.g. /alma/site_scheduler) subscribe /clock"))
        if bad := sorted(n for n in self.wait_nodes if not n.startswith("/")):
            raise ParameterError(self.get_name(), "wait_for_nodes",
                                 f"{bad} are not full node names (/namespace/name)")
        self.exit_at_end = declare(self, "exit_at_end", False, "exit when end_time is reached")
        starts = [cfg.horizon_at(d).start for d in range(days or cfg.simulation.days)]
        last = cfg.horizon_at(len(starts) - 1).end
        self.t_ns = self.instant("start_time", start, starts[0] - LEAD_S)
        self.end_ns = self.instant("end_time", end, last + TAIL_S)
        if self.end_ns <= self.t_ns:
            raise ParameterError(self.get_name(), "end_time", "must be after start_time")
        self.set_speed(speed)
        self.holds = [round(s * NS) for s in starts]
        self.sites = frozenset(s.name for s in cfg.sites()) if hold_sites else frozenset()
        self.hold_of_plan = {plan_id_for(cfg.horizon_at(d)): h for d, h in enumerate(self.holds)}
        self.reported = {h: set() for h in self.holds}  # sites holding each horizon's plan
        self.released: set[int] = set()  # holds let go without every site's report
        self.config = cfg
        # modelled event instants (ns, 1 us after the instant: the drivers' clock is then at or
        # past it) -> the events there that no SiteReport has shown taken in yet
        self.event_holds: dict[int, set[ModelledEvent]] = {}
        # a hold (ns) -> the instant it stands for (the clock waits 1 us past it)
        self.instant_of: dict[int, float] = {}
        if self.hold:
            for day in range(len(starts)):
                for event in self.modelled_events(day):
                    self.event_holds.setdefault(self.hold_ns(event.at), set()).add(event)
        # automatic re-plans: the watch, the running day, the re-plan held for (docstring)
        self.watch = ReplanWatch(cfg.sites()) if self.hold and cfg.replan.enabled else None
        self.day = -1
        self.replans = 0  # of the running day
        self.replan_wait: tuple[int, str, float, dict[str, int]] | None = None  # ns, id, at, tel
        self.switch_wait: tuple[int, str] | None = None  # ns, id: a re-plan's take-over
        self.holding_plan: dict[str, set[str]] = {}  # plan id -> sites that reported it
        self.stats_heard: set[str] = set()  # plan ids of the PlanStatistics heard
        self.planned_ns = -1
        self.held_since: float | None = None
        self.hold_log: list[float] = []
        self.started = self.ended = False
        self.waiting_logged = time.monotonic()  # a start that never comes names what it lacks
        self.published_wall = -math.inf
        self.pub = self.create_publisher(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)
        self.waiting_pub = self.create_publisher(DiagnosticStatus, names.CLOCK_WAITING_TOPIC,
                                                 qos.CLOCK_WAITING_QOS)
        self.waiting_for: list[str] | None = None  # as last published
        self.create_subscription(
            PlanStatistics, names.PLAN_STATISTICS_TOPIC, self.on_stats, qos.PLAN_STATISTICS_QOS
        )
        heard = {e.site for events in self.event_holds.values() for e in events}
        heard |= {s.name for s in cfg.sites()} if self.watch is not None else set()  # re-plans
        for site in sorted(self.sites | heard):
            self.create_subscription(SiteReport, names.site_report_topic(site),
                                     partial(self.on_report, site), qos.SITE_REPORT_QOS)
        self.timer = steady_timer(self, 1.0 / rate_hz, self.step)
        self.diagnostics = Diagnostics(self, self.diagnose)
        self.add_post_set_parameters_callback(self.on_parameters_set)

    def on_parameters_set(self, parameters) -> None:
        """A new ``speed`` (``ros2 param set /sim_clock speed 100``) applies from the next step.

        Watching a night slowly, or hurrying through its uneventful rest, needs no restart of
        the graph (rclpy has checked the value against the declared range already).
        """
        for p in parameters:
            if p.name == "speed":
                self.set_speed(float(p.value))
                self.get_logger().info(f"speed now x{self.speed:g}")

    def set_speed(self, speed: float) -> None:
        """Sim seconds per wall second, and so the sim time each step adds."""
        self.speed = speed
        self.step_ns = round(speed * NS / self.rate_hz)

    def modelled_events(self, day: int) -> list[ModelledEvent]:
        """The day's modelled faults, repairs and (with simulated weather) dome changes."""
        cfg, sites, horizon = self.config, self.config.sites(), self.config.horizon_at(day)
        seed = cfg.simulation.seed + day
        drawn = (simulate_faults(sites, horizon, cfg.faults, seed)
                 if faults_modelled(cfg.faults, sites) else [])
        events: list[ModelledEvent] = list(fault_events(drawn, horizon))
        trace = day_weather(cfg, sites, day, horizon)[0]
        for dome in dome_events(trace) if trace is not None else []:
            out = {f.telescope for f in drawn
                   if f.site == dome.site and f.start <= dome.at < f.end}
            site = next(s for s in sites if s.name == dome.site)
            events.append(replace(dome, telescopes=frozenset(
                t.name for t in site.telescopes if t.name not in out)))
        return events

    def instant(self, name: str, text: str, default_s: float) -> int:
        try:
            return round((parse_utc(text, name) if text else default_s) * NS)
        except InputError as exc:
            raise ParameterError(self.get_name(), name, str(exc)) from exc

    def on_stats(self, msg: PlanStatistics) -> None:
        if not self.diagnostics.accept("plan_statistics", stats_problem(msg)):
            return
        self.planned_ns = max(self.planned_ns, time_msg_to_ns(msg.header.stamp))
        self.stats_heard.add(msg.plan_id)

    def on_report(self, site: str, msg: SiteReport) -> None:
        if not self.diagnostics.accept(f"{site}/site_report", report_problem(msg, (site,))):
            return
        hold = self.hold_of_plan.get(msg.plan_id)
        if hold is not None:
            self.reported[hold].add(site)
        if self.watch is not None:
            self.watch.report(site, msg.telescopes_available,
                              time_msg_to_ns(msg.header.stamp) / NS)
            self.holding_plan.setdefault(msg.plan_id, set()).add(site)
        available = set(msg.telescopes_available)
        stamp = time_msg_to_ns(msg.header.stamp)
        for at, waiting in self.event_holds.items():
            # only reports heard once the clock is at the event, or made at its instant (the
            # hold is 1 us past it: a dome shut at a horizon start is reported with the plan,
            # while the clock still holds the start) count
            if at <= self.t_ns or stamp + 2000 >= at:
                waiting -= {e for e in waiting if e.site == site and e.taken_in(available)}

    def ready(self, hold: int) -> bool:
        """The horizon starting at ``hold`` is planned and every site has its plan (or is late)."""
        if hold > self.planned_ns:
            return False
        if hold in self.released or self.reported[hold] >= self.sites:
            return True
        if (self.t_ns != hold or self.held_since is None
                or time.monotonic() - self.held_since < self.report_timeout_s):
            return False  # only a wait at the hold itself times out (not one before it)
        self.released.add(hold)
        self.get_logger().warn(
            f"no report of the plan from {', '.join(sorted(self.sites - self.reported[hold]))} "
            f"after {self.report_timeout_s:g} s: the clock goes on without them"
        )
        return True

    def event_ready(self, at: int) -> bool:
        """Every site concerned has taken in the modelled events of instant ``at`` (or is late)."""
        waiting = self.event_holds[at]
        if not waiting:
            return True
        if (self.t_ns != at or self.held_since is None
                or time.monotonic() - self.held_since < self.report_timeout_s):
            return False
        late = ", ".join(sorted(e.label for e in waiting))
        self.get_logger().warn(f"no SiteReport taking in the modelled {late} at {at / NS:.0f} "
                               f"after {self.report_timeout_s:g} s: the clock goes on")
        waiting.clear()
        return True

    def late(self, at_ns: int, what: str) -> bool:
        """Held at ``at_ns`` for ``what`` longer than ``site_report_timeout_s`` (warned)."""
        late = (self.t_ns == at_ns and self.held_since is not None
                and time.monotonic() - self.held_since >= self.report_timeout_s)
        if late:
            self.get_logger().warn(f"{what} not seen after {self.report_timeout_s:g} s: the "
                                   "clock goes on")
        return late

    def replan_hold(self, target: int) -> int | None:
        """The instant (ns) held for a re-plan due by ``target``, until it is out (docstring)."""
        cfg, watch = self.config, self.watch
        assert watch is not None
        if self.replan_wait is not None:  # held where it fell due, until it is out
            at_ns, plan_id, at, in_service = self.replan_wait
            if plan_id not in self.stats_heard and not self.late(at_ns, f"re-plan {plan_id}"):
                return at_ns
            # planned for what the global scheduler found, with the instant's reports all in:
            # the hold was foreseen before those that came with it (a site closing its dome at
            # the instant), and counted on, that foresight made re-plans no one else made
            trigger = watch.due(at, cfg.replan)
            watch.planned(in_service if trigger is None else trigger.in_service, at)
            self.replan_wait, self.replans = None, self.replans + 1
            start = replan_horizon(cfg.horizon_at(self.day), at).start
            self.switch_wait = (self.hold_ns(start), plan_id)
        if self.switch_wait is not None and self.switch_wait[0] <= target:
            # held where it takes over, until every site dispatched it (a later one instead)
            at_ns, plan_id = self.switch_wait
            if (self.holding_plan.get(plan_id, set()) < self.sites
                    and not self.late(at_ns, f"the sites' take-over of {plan_id}")):
                return at_ns
            self.switch_wait = None
        day = next((d for d, h in enumerate(self.holds)
                    if h <= self.t_ns < round(cfg.horizon_at(d).end * NS)), None)
        if day is None or not self.ready(self.holds[day]):
            return None
        horizon = cfg.horizon_at(day)
        if day != self.day:  # its first plan is out: the watch counts from its start
            self.day, self.replans = day, 0
            watch.planned({}, horizon.start)
            watch.forecast(horizon, day_weather(cfg, cfg.sites(), day, horizon)[1])
        # from the instant the clock stands for: a report of a held event makes a re-plan due
        # at the event's instant, as offline -- from the clock's own time (1 us past) it fell
        # due 1 us late, and one due at a block boundary was looked for a block later (seen:
        # a 20-site night's last re-plan of day 2, at its rate-limit gate, never held for)
        now = self.instant_of.get(self.t_ns, self.t_ns / NS)
        at = watch.next_due(now, min(target / NS, horizon.end), cfg.replan)
        trigger = None if at is None else watch.due(at, cfg.replan)
        if trigger is None:
            return None
        if replan_horizon(horizon, at) is None:  # the last block: the global plans nothing
            watch.planned(trigger.in_service, at)
            return None
        if self.switch_wait is not None and self.switch_wait[0] <= hold_of(at):
            return None  # the held take-over first
        plan_id = replan_id(plan_id_for(horizon), self.replans + 1)
        self.replan_wait = (self.hold_ns(at), plan_id, at, trigger.in_service)
        self.get_logger().info(f"holding at {at:.0f} for {plan_id} ({trigger.reason})")
        return self.replan_wait[0]

    def before_instant(self, hold: int) -> int:
        """The clock time (ns) just before the instant ``hold`` stands for."""
        return math.floor(self.instant_of.get(hold, hold / NS) * NS) - 1

    def hold_ns(self, at: float) -> int:
        """The clock time (ns) that holds instant ``at`` (remembered: it still reads as ``at``).

        1 us past it: every node's clock is then at or past the instant.
        """
        ns = hold_of(at)
        self.instant_of[ns] = at
        return ns

    def publish_waiting(self, missing: list[str]) -> None:
        """Say which nodes the start waits for, when that changes (latched: sites read it)."""
        if missing == self.waiting_for:
            return
        self.waiting_for = missing
        status = DiagnosticStatus(
            level=WARN if missing else OK, name=self.get_fully_qualified_name(),
            message=f"waiting for {len(missing)} node(s) on {names.CLOCK_TOPIC}" if missing
            else "started",
            values=[KeyValue(key=n, value="no /clock subscription seen") for n in missing])
        self.waiting_pub.publish(status)

    def step(self) -> None:
        if not self.started:
            missing = sorted(self.wait_nodes - clock_subscribers(self))
            self.publish_waiting(missing)
            if missing:
                if time.monotonic() - self.waiting_logged >= WAITING_LOG_S:
                    self.waiting_logged = time.monotonic()
                    self.get_logger().warn(f"clock waits for {len(missing)} node(s) on "
                                           f"{names.CLOCK_TOPIC}: {', '.join(missing)}")
                return
            self.started = True
            self.get_logger().info(f"clock starts at {self.t_ns / NS:.0f} x{self.speed:g}")
        if self.ended:  # the end time once a second: a process restarted late still hears it
            if time.monotonic() - self.published_wall >= HELD_REPEAT_S:
                self.pub.publish(Clock(clock=ns_to_time_msg(self.t_ns)))
                self.published_wall = time.monotonic()
            return
        target = min(self.t_ns + self.step_ns, self.end_ns)
        blocked = None
        if self.hold:
            for at in [at for at in self.event_holds if at < self.t_ns]:  # passed
                del self.event_holds[at]
            plan = next((h for h in self.holds if not self.ready(h)), None)
            event = next((at for at in sorted(self.event_holds) if not self.event_ready(at)),
                         None)
            # a re-plan is looked for only before the first hold not ready: the reports of its
            # plan or event are still to come, and the watch must not decide on the old ones (a
            # closure the dome's pending reopening ends would fall due "later", sticky) nor on
            # some of the instant's (a dome opening's first driver back: "alma/t2 out for 35
            # min", which no one else saw, and a 5-site night's clock held 20 s for it)
            ahead = min((h for h in (plan, event) if h is not None), default=None)
            limit = target if ahead is None else min(target, self.before_instant(ahead))
            replan = None if self.watch is None else self.replan_hold(limit)
            blocked = min((h for h in (plan, event, replan) if h is not None), default=None)
        if blocked is not None and target >= blocked >= self.t_ns:
            if blocked != self.t_ns:  # straight on to the next hold: this one is over
                self.end_hold()
            target = blocked
            if self.t_ns == blocked and self.held_since is None:
                self.held_since = time.monotonic()
        else:
            self.end_hold()
        moved, self.t_ns = target != self.t_ns, target
        # While held, every node would wake at rate_hz for nothing and starve the planner:
        # repeat the held time only once a second (for late joiners).
        if moved or time.monotonic() - self.published_wall >= HELD_REPEAT_S:
            self.pub.publish(Clock(clock=ns_to_time_msg(target)))
            self.published_wall = time.monotonic()
        if target >= self.end_ns:
            self.ended = True
            self.get_logger().info(
                f"clock reached the end {target / NS:.0f}; holds (wall s): "
                f"{', '.join(f'{h:.2f}' for h in self.hold_log)}; total {sum(self.hold_log):.2f}"
            )
            if self.exit_at_end:
                rclpy.try_shutdown(context=self.context)

    def end_hold(self) -> None:
        """The clock leaves the instant it held: log how long it stood there (wall).

        Each hold's wait is its own: the clock often goes from one hold straight to the next
        (a fault one step after a plan), and that one's ``site_report_timeout_s`` counts
        from its own start, not from the first hold of the chain.
        """
        if self.held_since is None:
            return
        self.hold_log.append(time.monotonic() - self.held_since)
        self.held_since = None
        self.get_logger().info(
            f"held {self.hold_log[-1]:.2f} s wall at {self.t_ns / NS:.0f} for the plan "
            f"or a modelled event and the sites' reports"
        )

    def diagnose(self):
        held = self.held_since is not None
        return (
            (WARN if held or not self.started else OK),
            "waiting for its nodes" if not self.started else
            "holding for a plan" if held else "running",
            {
                "sim_time": f"{self.t_ns / NS:.0f}",
                "speed": self.speed,
                "holds": len(self.hold_log),
                "ended": self.ended,
            },
        )


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``tasched-sim-clock``."""
    return run_nodes(lambda: [SimClock()], args)


if __name__ == "__main__":
    raise SystemExit(main())
