"""The sim clock holds a horizon's start until the plan is out *and* every site holds it.

A site process that discovers the global scheduler one wall second late would otherwise dispatch
2000 s late at 2000x (a CI night lost Cerro Tololo's first block that way). The probe plays the
global scheduler (PlanStatistics) and the site schedulers (SiteReports).
"""

from __future__ import annotations

import time

import pytest
from nodegraph import CONFIG, HORIZON, node_params
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from tasched_interfaces.msg import PlanStatistics, SiteReport

from tasched_ros.core.config import parse_utc
from tasched_ros.core.loop.survey_loop import plan_id_for
from tasched_ros.core.world.faults import FaultConfig, fault_events, simulate_faults
from tasched_ros.core.world.weather import dome_events, simulate_weather
from tasched_ros.nodes import sim_clock
from tasched_ros.nodes.sim_clock import SimClock
from tasched_ros.ros import names, qos
from tasched_ros.ros.params import ParameterError
from tasched_ros.ros.timeconv import from_time_msg, to_time_msg

SITES = [s.name for s in CONFIG.sites()]
PLAN_ID = plan_id_for(HORIZON)


def start_clock(graph, timeout_s: float) -> tuple[list, dict]:
    graph.add(SimClock, parameter_overrides=node_params(
        Parameter("speed", value=2000.0),
        Parameter("site_report_timeout_s", value=timeout_s), sim_time=False))
    ticks = graph.ros.collect(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)
    reports = {s: graph.ros.publisher(SiteReport, names.site_report_topic(s), qos.SITE_REPORT_QOS)
               for s in SITES}
    stats = graph.ros.publisher(PlanStatistics, names.PLAN_STATISTICS_TOPIC,
                                qos.PLAN_STATISTICS_QOS)
    graph.ros.wait_for(lambda: ticks and now(ticks) == HORIZON.start, 10.0,
                       "the clock at the horizon start")
    msg = PlanStatistics(plan_id=PLAN_ID)
    msg.header.stamp = to_time_msg(HORIZON.start)
    stats.publish(msg)
    return ticks, reports


def now(ticks: list) -> float:
    return from_time_msg(ticks[-1].clock)


def report(publisher, site: str) -> None:
    msg = SiteReport(site=site, plan_id=PLAN_ID)
    msg.header.stamp = to_time_msg(HORIZON.start)
    publisher.publish(msg)


def test_the_clock_holds_until_every_site_reported_the_plan(graph):
    assert len(SITES) == 2
    ticks, reports = start_clock(graph, timeout_s=600.0)
    report(reports[SITES[0]], SITES[0])
    time.sleep(1.5)  # 3000 sim s at 2000x if it did not hold
    assert now(ticks) == HORIZON.start, "the clock moved before the second site had its plan"
    report(reports[SITES[1]], SITES[1])
    graph.ros.wait_for(lambda: now(ticks) > HORIZON.start, 10.0, "the clock past the hold")


def test_a_site_that_never_reports_holds_the_clock_only_for_the_timeout(graph):
    ticks, reports = start_clock(graph, timeout_s=1.0)
    report(reports[SITES[0]], SITES[0])
    graph.ros.wait_for(lambda: now(ticks) > HORIZON.start, 10.0, "the clock past the timeout")


def plan_out_at_the_start(graph, ticks: list) -> None:
    """Once the clock holds the horizon start, the horizon's plan is out (PlanStatistics)."""
    stats = graph.ros.publisher(PlanStatistics, names.PLAN_STATISTICS_TOPIC,
                                qos.PLAN_STATISTICS_QOS)
    graph.ros.wait_for(lambda: ticks and now(ticks) == HORIZON.start, 10.0, "the plan hold")
    msg = PlanStatistics(plan_id=PLAN_ID)
    msg.header.stamp = to_time_msg(HORIZON.start)
    stats.publish(msg)


def taken_in(fault) -> SiteReport:
    """The report of ``fault``'s site once it took the fault in, stamped at its instant."""
    msg = SiteReport(site=fault.site, plan_id=PLAN_ID, telescopes_available=[
        t.name for s in CONFIG.sites() if s.name == fault.site for t in s.telescopes
        if t.name != fault.telescope])
    msg.header.stamp = to_time_msg(fault.at)
    return msg


def first_fault():
    return fault_events(simulate_faults(CONFIG.sites(), HORIZON, FaultConfig(mtbf_h=1.0),
                                        CONFIG.simulation.seed), HORIZON)[0]


def first_dome_change():
    trace = simulate_weather([s.name for s in CONFIG.sites()], HORIZON, CONFIG.weather,
                             CONFIG.simulation.seed)
    return dome_events(trace)[0]


@pytest.mark.parametrize(("parameter", "first", "taken_in"), [
    (Parameter("faults.mtbf_h", value=1.0), first_fault,
     lambda event, tels: [t for t in tels if t != event.telescope]),
    (Parameter("simulation.weather", value=True), first_dome_change, lambda event, tels: []),
], ids=["fault", "dome closing"])
def test_the_clock_holds_each_modelled_event_until_its_site_took_it_in(graph, parameter, first,
                                                                       taken_in):
    """No sim time passes between a modelled FAULT or dome closing and the site's answer.

    As offline: no other telescope begins a visit the new queues would not hold, no driver
    that hears the closing late completes the visit it aborts.
    """
    graph.add(SimClock, parameter_overrides=node_params(
        Parameter("speed", value=2000.0), Parameter("site_report_timeout_s", value=600.0),
        Parameter("hold_for_sites", value=False), parameter, sim_time=False))
    ticks = graph.ros.collect(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)
    event = first()
    report_pub = graph.ros.publisher(SiteReport, names.site_report_topic(event.site),
                                  qos.SITE_REPORT_QOS)
    stats = graph.ros.publisher(PlanStatistics, names.PLAN_STATISTICS_TOPIC,
                                qos.PLAN_STATISTICS_QOS)
    telescopes = {s.name: [t.name for t in s.telescopes] for s in CONFIG.sites()}
    assert event.label.endswith(("fault", "closing"))
    graph.ros.wait_for(lambda: ticks and now(ticks) == HORIZON.start, 10.0, "the plan hold")
    msg = PlanStatistics(plan_id=PLAN_ID)
    msg.header.stamp = to_time_msg(HORIZON.start)
    stats.publish(msg)
    graph.ros.wait_for(lambda: now(ticks) >= event.at, 20.0, f"the clock at {event.label}")
    assert now(ticks) == pytest.approx(event.at, abs=1e-5)  # at it, not a step past it
    def site_report(available: list[str]) -> SiteReport:
        msg = SiteReport(site=event.site, plan_id=PLAN_ID, telescopes_available=available)
        msg.header.stamp = to_time_msg(event.at)
        return msg

    # a report from before the site (its drivers) took it in: it still lists the telescopes
    report_pub.publish(site_report(telescopes[event.site]))
    time.sleep(1.0)  # 2000 sim s at 2000x if it did not hold
    assert now(ticks) == pytest.approx(event.at, abs=1e-5)
    report_pub.publish(site_report(taken_in(event, telescopes[event.site])))
    graph.ros.wait_for(lambda: now(ticks) > event.at + 1.0, 10.0, f"the clock past {event.label}")


def test_a_hold_times_out_from_the_clock_s_arrival_not_from_a_hold_it_came_from(graph):
    """The clock goes from the plan's hold straight to a fault one step later: held anew.

    A 20-site night with weather and faults holds at an instant every few hundred sim seconds,
    often the next within one step of the last. The wait counted from the first hold of such a
    chain, so every hold after 20 s of chain timed out at once and the night left offline's.
    """
    timeout_s = 4.0
    graph.add(SimClock, parameter_overrides=node_params(
        Parameter("speed", value=2000.0), Parameter("rate_hz", value=5.0),  # 400 sim s a step
        Parameter("site_report_timeout_s", value=timeout_s),
        Parameter("faults.mtbf_h", value=1.0), sim_time=False))
    ticks = graph.ros.collect(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)
    event = first_fault()
    assert 0.0 < event.at - HORIZON.start < 400.0, "the fault is one step after the plan hold"
    reports = {s: graph.ros.publisher(SiteReport, names.site_report_topic(s), qos.SITE_REPORT_QOS)
               for s in SITES}
    plan_out_at_the_start(graph, ticks)
    time.sleep(timeout_s - 1.0)  # the sites report their plan late, but in time
    for site in SITES:
        report(reports[site], site)
    graph.ros.wait_for(lambda: now(ticks) >= event.at, 10.0, f"the clock at {event.label}")
    assert now(ticks) == pytest.approx(event.at, abs=1e-5)
    time.sleep(timeout_s / 2)
    assert now(ticks) == pytest.approx(event.at, abs=1e-5), "the fault's hold timed out early"
    reports[event.site].publish(taken_in(event))
    graph.ros.wait_for(lambda: now(ticks) > event.at + 1.0, 10.0, f"the clock past {event.label}")


def at_the_first_fault(graph):
    """A clock re-planning at once on any telescope out, held at the first modelled fault:
    the clock, the fault, a SiteReport publisher per site."""
    clock = graph.add(SimClock, parameter_overrides=node_params(
        Parameter("speed", value=2000.0), Parameter("site_report_timeout_s", value=600.0),
        Parameter("hold_for_sites", value=False), Parameter("faults.mtbf_h", value=1.0),
        Parameter("replan.enabled", value=True), Parameter("replan.min_interval_s", value=0.0),
        Parameter("replan.out_of_service_after_s", value=0.0), sim_time=False))
    ticks = graph.ros.collect(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)
    event = first_fault()
    pubs = {s: graph.ros.publisher(SiteReport, names.site_report_topic(s), qos.SITE_REPORT_QOS)
            for s in SITES}
    plan_out_at_the_start(graph, ticks)
    graph.ros.wait_for(lambda: now(ticks) >= event.at, 20.0, f"the clock at {event.label}")
    return clock, event, pubs


def held_for_the_first_faults_replan(graph):
    """:func:`at_the_first_fault`, held for the re-plan that the fault's report makes due."""
    clock, event, pubs = at_the_first_fault(graph)
    pubs[event.site].publish(taken_in(event))
    graph.ros.wait_for(lambda: clock.replan_wait is not None, 10.0, "the re-plan's hold")
    return clock, event, pubs


def test_a_replan_a_held_event_s_report_makes_due_is_held_for_at_the_event_s_instant(graph):
    """The clock waits 1 us past a modelled fault; the site's report of it, stamped at the
    fault, makes a re-plan due there -- at the fault's instant, as offline, not at the clock's
    own time 1 us later (the re-plans after it count their rate limit from it: a 20-site
    night's last re-plan, due at a block boundary, was looked for 1 us past it, a block later,
    and never held for)."""
    clock, event, _ = held_for_the_first_faults_replan(graph)
    assert clock.replan_wait[2] == event.at, "the re-plan fell due after the fault's instant"


def test_a_held_replan_counts_as_made_for_what_the_instant_s_reports_all_say(graph):
    """The clock foresees a re-plan at a fault's report; more reports of that instant come while
    it holds (the site's telescope back, the other site's one out). Released, it must count on
    what the global scheduler planned for, which read them all -- not on its foresight: a
    5-site night's clock, counting a telescope out that the dome's closing at the same instant
    had made part of a closure, later held 20 s for an "alma back" re-plan no one made."""
    clock, event, pubs = held_for_the_first_faults_replan(graph)
    other = next(s for s in CONFIG.sites() if s.name != event.site)
    assert clock.replan_wait[3][event.site] == 1, "foreseen: the faulty telescope out"

    def at_the_instant(site, available) -> SiteReport:
        msg = SiteReport(site=site.name, plan_id=PLAN_ID, telescopes_available=available)
        msg.header.stamp = to_time_msg(event.at)
        return msg

    site = next(s for s in CONFIG.sites() if s.name == event.site)
    pubs[site.name].publish(at_the_instant(site, [t.name for t in site.telescopes]))
    pubs[other.name].publish(at_the_instant(other, [other.telescopes[0].name]))
    graph.ros.wait_for(lambda: len(clock.watch.heard.get(other.name, ())) == 1
                       and len(clock.watch.heard[site.name]) == site.n_telescopes, 10.0,
                       "the instant's other reports")
    stats = graph.ros.publisher(PlanStatistics, names.PLAN_STATISTICS_TOPIC,
                                qos.PLAN_STATISTICS_QOS)
    msg = PlanStatistics(plan_id=clock.replan_wait[1])
    msg.header.stamp = to_time_msg(event.at)
    stats.publish(msg)
    graph.ros.wait_for(lambda: clock.replans == 1, 10.0, "the re-plan's release")
    assert clock.watch.assumed == {site.name: site.n_telescopes, other.name: 1}
    assert clock.replan_wait is None, "it foresaw a re-plan nothing made due"


def test_no_replan_is_foreseen_on_some_of_a_held_event_s_reports(graph):
    """At a held fault the site's reports of the instant come one by one (each driver's status
    makes one): one that has not taken the fault in yet, but lists another telescope out, must
    not make the clock foresee a re-plan for it -- a 5-site night's clock so held 20 s at a dome
    opening for "alma/t2 out for 35 min", which the global scheduler, reading them all, never
    planned. Once the fault is taken in, the re-plan it makes due is held for."""
    clock, event, pubs = at_the_first_fault(graph)
    site = next(s for s in CONFIG.sites() if s.name == event.site)
    assert site.n_telescopes == 2
    pub = pubs[site.name]
    some = SiteReport(site=site.name, plan_id=PLAN_ID, telescopes_available=[event.telescope])
    some.header.stamp = to_time_msg(event.at)
    pub.publish(some)  # the faulty telescope still in, the other one not (yet)
    graph.ros.wait_for(lambda: len(clock.watch.heard.get(site.name, ())) == 1, 10.0,
                       "the first report of the instant")
    time.sleep(1.0)
    assert clock.replan_wait is None, "foreseen on some of the instant's reports"
    pub.publish(taken_in(event))
    graph.ros.wait_for(lambda: clock.replan_wait is not None, 10.0, "the re-plan's hold")
    assert clock.replan_wait[2] == event.at
    assert clock.replan_wait[3][site.name] == 1


def test_after_its_end_the_clock_repeats_the_end_time_for_late_joiners(graph):
    """A process restarted after the night's last /clock step still learns the time."""
    graph.add(SimClock, parameter_overrides=node_params(
        Parameter("speed", value=2000.0), Parameter("hold_for_plans", value=False),
        Parameter("start_time", value="2026-03-21T01:59:00Z"),
        Parameter("end_time", value="2026-03-21T02:00:00Z"), sim_time=False))
    time.sleep(1.0)  # 60 sim s at 2000x: long over
    late = graph.ros.collect(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)
    graph.ros.wait_for(lambda: late, 5.0, "the end time, repeated")
    assert now(late) == parse_utc("2026-03-21T02:00:00Z", "end_time")


def test_the_clock_starts_once_the_named_nodes_subscribed_whatever_the_count(graph, monkeypatch):
    """Five other /clock subscriptions (a site process mid-build has one per node) are not it.

    Until it starts, the clock logs which of its nodes it still waits for.
    """
    monkeypatch.setattr(sim_clock, "WAITING_LOG_S", 0.5)
    logs = graph.ros.collect(Log, "/rosout", qos.reliable_stream(100))
    waited = Parameter("wait_for_nodes", value=["/site_x/site_scheduler"])
    graph.add(SimClock, parameter_overrides=node_params(waited, sim_time=False))
    ticks = graph.ros.collect(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)
    for k in range(4):
        decoy = graph.add(Node, f"telescope_driver_{k}", namespace="/site_x")
        decoy.create_subscription(Clock, names.CLOCK_TOPIC, lambda m: None, qos.CLOCK_QOS)
    time.sleep(2.0)
    assert ticks == []
    assert any(m.name == "sim_clock" and m.msg.endswith(": /site_x/site_scheduler")
               for m in list(logs)), [m.msg for m in list(logs)]
    scheduler = graph.add(Node, "site_scheduler", namespace="/site_x")
    scheduler.create_subscription(Clock, names.CLOCK_TOPIC, lambda m: None, qos.CLOCK_QOS)
    graph.ros.wait_for(lambda: ticks, 10.0, "the clock's start")


def test_a_wait_for_a_name_that_is_not_a_full_node_name_is_refused(graph):
    waited = Parameter("wait_for_nodes", value=["site_scheduler"])
    with pytest.raises(ParameterError, match=r"wait_for_nodes.*\['site_scheduler'\]"):
        graph.add(SimClock, parameter_overrides=node_params(waited, sim_time=False))


def test_a_new_speed_applies_mid_night_and_one_out_of_range_is_refused(graph):
    """``ros2 param set /sim_clock speed``: the steps grow from the next one on; 0 is refused."""
    clock = graph.add(SimClock, parameter_overrides=node_params(
        Parameter("speed", value=100.0), Parameter("rate_hz", value=10.0),
        Parameter("hold_for_plans", value=False), sim_time=False))
    ticks = graph.ros.collect(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)

    def steps() -> set[float]:
        times = [from_time_msg(t.clock) for t in ticks[-4:]]
        return {round(b - a, 6) for a, b in zip(times, times[1:])}
    graph.ros.wait_for(lambda: len(ticks) >= 4 and steps() == {10.0}, 10.0, "10 s steps")
    assert clock.set_parameters([Parameter("speed", value=1000.0)])[0].successful
    graph.ros.wait_for(lambda: steps() == {100.0}, 10.0, "100 s steps")
    refused = clock.set_parameters([Parameter("speed", value=0.0)])[0]
    assert not refused.successful, refused.reason
    graph.ros.wait_for(lambda: len(ticks) >= 4 and steps() == {100.0}, 10.0, "still 100 s steps")
