"""Site scheduler: SitePlan -> queues; a FAULT moves work; latched queues; GetSitePlan."""

from __future__ import annotations

import time
from dataclasses import replace

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nodegraph import OVERRIDES, node_params, site_plan
from rclpy.parameter import Parameter
from tasched_interfaces.msg import (
    ObservationResult,
    SiteConditions,
    SitePlan,
    SiteReport,
    TelescopeQueue,
    TelescopeStatus,
)
from tasched_interfaces.srv import GetSitePlan

from tasched_ros.core.config import load_run_config
from tasched_ros.core.model import Mode, ObservationRecord, Outcome, SchedulingBlock
from tasched_ros.core.planning.follow_up import carry_over
from tasched_ros.nodes.common import now_s
from tasched_ros.nodes.site_scheduler import SiteScheduler, plan_horizon
from tasched_ros.nodes.telescope_driver import TelescopeDriver
from tasched_ros.ros import names, qos
from tasched_ros.ros.convert import block_to_msg, record_from_msg, record_to_msg, task_from_msg
from tasched_ros.ros.timeconv import from_time_msg, to_time_msg

pytestmark = pytest.mark.ros

CONFIG = load_run_config(None, OVERRIDES)
HORIZON = CONFIG.horizon_at(0)
SITE = CONFIG.sites()[0]
TELS = [t.name for t in SITE.telescopes]


def start_site(graph) -> tuple[SiteScheduler, dict[str, list[TelescopeQueue]]]:
    """The site scheduler under test and the queues it publishes, per telescope."""
    site = graph.add(
        SiteScheduler,
        namespace=names.site_ns(SITE.name),
        parameter_overrides=node_params(Parameter("site", value=SITE.name)),
    )
    queues = {
        n: graph.ros.collect(
            TelescopeQueue, names.queue_topic(SITE.name, n), qos.TELESCOPE_QUEUE_QOS
        )
        for n in TELS
    }
    return site, queues


def test_plan_to_queues_fault_moves_work_latched_and_get_site_plan(graph):
    _, queues = start_site(graph)
    graph.set_time(HORIZON.start)
    graph.run_clock(HORIZON.start, lambda t: True)
    plan = site_plan()
    graph.ros.publisher(SitePlan, names.site_plan_topic(SITE.name), qos.SITE_PLAN_QOS).publish(
        plan
    )
    graph.ros.wait_for(lambda: all(queues[n] for n in TELS), 10, "a queue per telescope")
    first = {n: queues[n][-1] for n in TELS}
    assert {q.revision for q in first.values()} == {1}
    planned = {t.block_id for q in first.values() for t in q.tasks if not t.reserve}
    assert planned == {b.block_id for b in plan.blocks}
    victim = max(TELS, key=lambda n: sum(not t.reserve for t in first[n].tasks))
    other = next(n for n in TELS if n != victim)
    moved = {t.block_id for t in first[victim].tasks if not t.reserve}

    status = TelescopeStatus(
        site=SITE.name, telescope=victim, state=TelescopeStatus.FAULT, reason="test fault"
    )
    status.header.stamp = to_time_msg(HORIZON.start + 60.0)
    graph.ros.publisher(
        TelescopeStatus, names.status_topic(SITE.name, victim), qos.TELESCOPE_STATUS_QOS
    ).publish(status)
    graph.ros.wait_for(lambda: queues[other][-1].revision == 2, 10, "revision 2")
    assert queues[victim][-1].revision == 2 and not queues[victim][-1].tasks
    now_on_other = {t.block_id for t in queues[other][-1].tasks if not t.reserve}
    assert moved and moved <= now_on_other  # block 1's field shares the other telescope

    late = graph.ros.collect(
        TelescopeQueue, names.queue_topic(SITE.name, other), qos.TELESCOPE_QUEUE_QOS
    )
    graph.ros.wait_for(lambda: late, 10, "the latched queue on a late joiner")
    assert late[-1].revision == 2 and late[-1].tasks == queues[other][-1].tasks

    service = names.get_site_plan_service(SITE.name)
    got = graph.ros.call(GetSitePlan, service, GetSitePlan.Request(site=SITE.name))
    assert got.found and got.plan.plan_id == "plan-test" and got.plan.blocks == plan.blocks
    assert not graph.ros.call(GetSitePlan, service, GetSitePlan.Request(site="nowhere")).found


def test_no_plan_a_slot_into_the_horizon_is_pulled_and_dispatched_from_its_start(graph):
    """Nothing on the plan topic: the site pulls from the global's get_site_plan in time."""
    plan = site_plan()
    asked: list[str] = []

    def serve(request, response):
        asked.append(request.site)
        response.found, response.plan = True, plan
        return response

    graph.ros.node.create_service(GetSitePlan, names.GLOBAL_GET_SITE_PLAN_SERVICE, serve)
    _, queues = start_site(graph)
    graph.run_clock(HORIZON.start, lambda t: all(queues[n] for n in TELS), step_s=30.0)
    assert asked == [SITE.name]
    assert_dispatched(queues, plan)


def assert_dispatched(queues: dict[str, list[TelescopeQueue]], plan: SitePlan) -> None:
    """The first queues of every telescope hold all of ``plan``'s blocks, sent in block 0."""
    first = [queues[n][0] for n in TELS]
    assert {q.plan_id for q in first} == {plan.plan_id}
    dispatched = {t.block_id for q in first for t in q.tasks if not t.reserve}
    assert dispatched == {b.block_id for b in plan.blocks}  # from the horizon start, not now
    assert all(from_time_msg(q.header.stamp) < HORIZON.start + HORIZON.block_s for q in first)


def test_a_plan_published_after_the_horizon_start_still_reaches_dispatch(graph):
    """No plan at the start, no global to pull from: the plan arriving late is dispatched."""
    _, queues = start_site(graph)
    t = graph.run_clock(HORIZON.start, lambda t: t >= HORIZON.start + 2 * HORIZON.slot_s,
                        step_s=30.0)
    assert not any(queues.values())
    plan = site_plan()
    graph.ros.publisher(SitePlan, names.site_plan_topic(SITE.name), qos.SITE_PLAN_QOS).publish(
        plan
    )
    graph.run_clock(t, lambda t: all(queues[n] for n in TELS), step_s=10.0)
    assert_dispatched(queues, plan)


def conditions(dome_open: bool, t: float) -> SiteConditions:
    msg = SiteConditions(site=SITE.name, dome_open=dome_open, cloud_fraction=0.0,
                         seeing_arcsec=1.0)
    msg.header.stamp = to_time_msg(t)
    return msg


def test_no_dispatch_before_the_clock_and_a_fault_cleared_under_a_closed_dome(graph):
    """A plan before the first /clock waits; a telescope back as CLOSED is restored."""
    site, queues = start_site(graph)
    plan = site_plan()
    graph.ros.publisher(SitePlan, names.site_plan_topic(SITE.name), qos.SITE_PLAN_QOS).publish(
        plan
    )
    graph.ros.wait_for(lambda: site.waiting_plan is not None, 10, "the plan, held")
    assert site.progress is None and not any(queues.values())  # "now" is 0: nothing went out
    graph.run_clock(HORIZON.start, lambda t: all(queues[n] for n in TELS), step_s=0.0)
    first = {n: queues[n][-1] for n in TELS}
    assert {(q.epoch, q.revision) for q in first.values()} == {(site.epoch, 1)}
    assert site.epoch > 1.7e18  # wall-clock ns: a restarted scheduler's epoch is larger
    planned = {t.block_id for q in first.values() for t in q.tasks if not t.reserve}
    assert planned == {b.block_id for b in plan.blocks}  # from the horizon start, not 1970

    victim = max(TELS, key=lambda n: sum(not t.reserve for t in first[n].tasks))
    status_pub = graph.ros.publisher(
        TelescopeStatus, names.status_topic(SITE.name, victim), qos.TELESCOPE_STATUS_QOS
    )
    weather_pub = graph.ros.publisher(
        SiteConditions, names.site_conditions_topic(SITE.name), qos.SITE_CONDITIONS_QOS
    )

    def status(state: int, t: float) -> None:
        msg = TelescopeStatus(site=SITE.name, telescope=victim, state=state, reason="test")
        msg.header.stamp = to_time_msg(t)
        status_pub.publish(msg)

    status(TelescopeStatus.FAULT, HORIZON.start + 60.0)
    graph.ros.wait_for(lambda: victim not in site.progress.state.available, 10, "the fault")
    weather_pub.publish(conditions(False, HORIZON.start + 120.0))
    graph.ros.wait_for(lambda: not site.dome_open, 10, "the dome closing")
    status(TelescopeStatus.CLOSED, HORIZON.start + 180.0)  # the fault cleared, dome shut
    graph.ros.wait_for(lambda: victim in site.progress.state.available, 10, "the restore")
    assert not queues[victim][-1].tasks or all(
        from_time_msg(t.end) <= HORIZON.start + 180.0 for t in queues[victim][-1].tasks
    )  # nothing pending while the dome is closed
    weather_pub.publish(conditions(True, HORIZON.start + 240.0))
    graph.ros.wait_for(
        lambda: any(not t.reserve for t in queues[victim][-1].tasks), 10, "work after reopening"
    )
    assert site.diagnostics.rejected == {}


def test_an_older_weather_report_sent_again_for_a_late_reader_is_ignored(graph):
    """The station sends its recent reports again when a reader joins the topic: the site
    that took in a closing since must not reopen on the old report and re-dispatch."""
    site, queues = start_site(graph)
    graph.ros.publisher(SitePlan, names.site_plan_topic(SITE.name), qos.SITE_PLAN_QOS).publish(
        site_plan())
    graph.run_clock(HORIZON.start, lambda t: all(queues[n] for n in TELS), step_s=0.0)
    weather_pub = graph.ros.publisher(
        SiteConditions, names.site_conditions_topic(SITE.name), qos.SITE_CONDITIONS_QOS
    )
    weather_pub.publish(conditions(True, HORIZON.start))
    weather_pub.publish(conditions(False, HORIZON.start + 300.0))
    graph.set_time(HORIZON.start + 310.0)
    graph.ros.wait_for(lambda: not site.dome_open, 10, "the dome closing")
    sent = {n: len(queues[n]) for n in TELS}
    weather_pub.publish(conditions(True, HORIZON.start))  # the repeat for a late reader
    time.sleep(1.0)
    assert not site.dome_open
    assert {n: len(queues[n]) for n in TELS} == sent  # nothing re-dispatched


def test_a_report_is_stamped_with_the_instant_of_the_change_it_reports(graph):
    """The site's clock is often past a dome change or a fault when it hears it (1 us where
    the sim clock holds for a re-plan): its report, like the queue revision it goes out with,
    carries the change's instant, as the offline run's reports do (a report stamped 1 us late
    moved a re-plan a block later than offline's)."""
    site, queues = start_site(graph)
    graph.ros.publisher(SitePlan, names.site_plan_topic(SITE.name), qos.SITE_PLAN_QOS).publish(
        site_plan())
    reports = graph.ros.collect(SiteReport, names.site_report_topic(SITE.name),
                                qos.SITE_REPORT_QOS)
    graph.run_clock(HORIZON.start, lambda t: all(queues[n] for n in TELS), step_s=0.0)
    shut = HORIZON.start + 300.0
    graph.set_time(shut + 1e-6)  # the clock, held just past the instant
    graph.ros.wait_for(lambda: now_s(site) > shut, 10, "the site at the hold")
    graph.ros.publisher(SiteConditions, names.site_conditions_topic(SITE.name),
                        qos.SITE_CONDITIONS_QOS).publish(conditions(False, shut))
    assert reports and list(reports[-1].telescopes_available) == TELS  # the plan's
    graph.ros.wait_for(lambda: not reports[-1].telescopes_available, 10, "the closing's report")
    closing = reports[-1]
    assert from_time_msg(closing.header.stamp) == shut
    assert from_time_msg(queues[TELS[0]][-1].header.stamp) == shut


def test_a_restarted_site_scheduler_is_obeyed_by_a_driver_holding_a_higher_revision(graph):
    """Queues are ordered by (epoch, revision): the new run's revision 1 beats revision 2."""
    params = node_params(Parameter("site", value=SITE.name))
    first = graph.add(SiteScheduler, namespace=names.site_ns(SITE.name),
                      parameter_overrides=params)
    tel, other = TELS
    driver = graph.add(
        TelescopeDriver, namespace=names.telescope_ns(SITE.name, tel),
        parameter_overrides=node_params(Parameter("site", value=SITE.name),
                                        Parameter("telescope", value=tel)))
    graph.run_clock(HORIZON.start, lambda t: True)
    graph.ros.publisher(SitePlan, names.site_plan_topic(SITE.name), qos.SITE_PLAN_QOS).publish(
        site_plan())
    graph.ros.wait_for(lambda: driver.revision == 1, 10, "the first queue at the driver")
    status = TelescopeStatus(site=SITE.name, telescope=other, state=TelescopeStatus.FAULT,
                             reason="test fault")
    status.header.stamp = to_time_msg(HORIZON.start + 60.0)
    graph.ros.publisher(TelescopeStatus, names.status_topic(SITE.name, other),
                        qos.TELESCOPE_STATUS_QOS).publish(status)
    # the revision applies from the fault's instant: the driver takes it in there
    graph.run_clock(HORIZON.start, lambda t: driver.revision == 2, step_s=30.0)
    assert driver.epoch == first.epoch

    graph.ros.executor.remove_node(first)  # the site scheduler process dies ...
    graph.nodes.remove(first)
    first.destroy_node()
    second = graph.add(SiteScheduler, namespace=names.site_ns(SITE.name),
                       parameter_overrides=params)  # ... and comes back
    # The new run may revise its first queue at once (the latched FAULT of the other
    # telescope): wait until the driver holds the new run's latest revision, whichever it is.
    graph.run_clock(HORIZON.start + 120.0, lambda t: driver.epoch == second.epoch
                    and driver.revision == second.revision[tel], step_s=30.0)
    assert second.epoch > first.epoch and driver.revision == second.revision[tel]
    assert {t.block_id for t in driver.session.tasks} == {
        t.block_id for t in second.progress.state.queues[tel]}


def heartbeat(started: str, plan_id: str) -> DiagnosticArray:
    """The global scheduler's heartbeat as docs/interfaces.md describes it."""
    msg = DiagnosticArray(status=[DiagnosticStatus(name="global_scheduler", values=[
        KeyValue(key="plan_id", value=plan_id), KeyValue(key="started", value=started)])])
    msg.header.stamp = to_time_msg(HORIZON.start)
    return msg


def test_results_are_kept_at_the_site_and_sent_again_to_a_new_global_run(graph, tmp_path):
    """A restarted global scheduler (a new ``started`` in its heartbeat) gets the site's stored
    results again, and so does it from a restarted site process, which kept them on disk."""
    path = tmp_path / "site_results.sqlite"
    params = node_params(Parameter("site", value=SITE.name),
                         Parameter("results_path", value=str(path)))
    site = graph.add(SiteScheduler, namespace=names.site_ns(SITE.name),
                     parameter_overrides=params)
    forwarded = graph.ros.collect(ObservationResult, names.OBSERVATION_RESULTS_TOPIC,
                                  qos.OBSERVATION_RESULTS_QOS)
    beat = graph.ros.publisher(DiagnosticArray, names.HEARTBEAT_TOPIC, qos.HEARTBEAT_QOS)
    plan = site_plan()
    beat.publish(heartbeat("run-1", plan.plan_id))
    queue = graph.ros.collect(TelescopeQueue, names.queue_topic(SITE.name, TELS[0]),
                              qos.TELESCOPE_QUEUE_QOS)
    graph.run_clock(HORIZON.start, lambda t: True)
    graph.ros.publisher(SitePlan, names.site_plan_topic(SITE.name), qos.SITE_PLAN_QOS).publish(
        plan)
    graph.ros.wait_for(lambda: queue and queue[-1].tasks, 10, "a queue with a task")
    task = task_from_msg(queue[-1].tasks[0])
    result = record_to_msg(ObservationRecord(
        task.task_id, task.block_id, task.field_id, task.site, task.telescope, task.start,
        task.end, Outcome.ABORTED, reason="test: the dome closed"))
    result.header.stamp = to_time_msg(task.end)
    from_driver = graph.ros.publisher(ObservationResult, names.result_topic(SITE.name, TELS[0]),
                                      qos.TELESCOPE_RESULT_QOS)
    from_driver.publish(result)
    graph.ros.wait_for(lambda: len(forwarded) == 1, 10, "the forwarded result")
    beat.publish(heartbeat("run-2", plan.plan_id))  # the global scheduler restarted
    graph.ros.wait_for(lambda: len(forwarded) == 2, 10, "the result sent again")
    assert site.n_resent == 1

    graph.ros.executor.remove_node(site)  # the site process dies and comes back
    graph.nodes.remove(site)
    site.destroy_node()
    graph.add(SiteScheduler, namespace=names.site_ns(SITE.name), parameter_overrides=params)
    graph.ros.wait_for(lambda: len(forwarded) == 3, 10, "the result from the site's store")
    again = [record_from_msg(m) for m in forwarded]
    assert {r.task_id for r in again} == {task.task_id}
    assert {(r.outcome, r.reason) for r in again} == {(Outcome.ABORTED, "test: the dome closed")}
    # the new run counts what its store kept of the plan; its driver re-sends its journal to
    # the new run (twice here): the stored result is a repeat, a result the store lacks is
    # counted, stored and forwarded once, and a made-up task id of a planned block is refused
    restarted = graph.nodes[-1]
    graph.set_time(HORIZON.start + 1.0)
    graph.ros.wait_for(lambda: restarted.progress is not None, 10, "the plan, again")
    assert restarted.progress.reported == {task.task_id}
    assert restarted.progress.outcomes[Outcome.ABORTED] == 1
    block = next(b for b in plan.blocks if b.block_id != task.block_id)
    other = ObservationRecord(
        f"{block.block_id}/{TELS[0]}", block.block_id, block.field.id, SITE.name, TELS[0],
        from_time_msg(block.start), from_time_msg(block.end), Outcome.COMPLETED,
        reason="test: done while the site was down")
    unstored = record_to_msg(other)
    made_up = record_to_msg(replace(record_from_msg(result), task_id="never-queued"))
    for msg in (result, unstored, result, unstored, made_up):
        from_driver.publish(msg)
    graph.ros.wait_for(lambda: len(forwarded) == 4, 10, "the result the store lacked")
    time.sleep(1.0)
    assert len(forwarded) == 4 and forwarded[-1].task_id == other.task_id
    assert restarted.progress.outcomes == {Outcome.ABORTED: 1, Outcome.COMPLETED: 1}
    assert restarted.progress.completed == {other.block_id}


def dispatched_site_reports(graph) -> list[SiteReport]:
    """A site scheduler reporting every 0.5 s, its plan dispatched at the horizon start."""
    graph.add(SiteScheduler, namespace=names.site_ns(SITE.name), parameter_overrides=node_params(
        Parameter("site", value=SITE.name), Parameter("report_period_s", value=0.5)))
    reports = graph.ros.collect(SiteReport, names.site_report_topic(SITE.name),
                                qos.SITE_REPORT_QOS)
    graph.run_clock(HORIZON.start, lambda t: True)
    graph.ros.publisher(SitePlan, names.site_plan_topic(SITE.name), qos.SITE_PLAN_QOS).publish(
        site_plan())
    graph.ros.wait_for(lambda: reports, 10, "the report of the dispatch")
    return reports


def test_a_site_with_nothing_to_say_still_reports_every_report_period(graph):
    """Its SiteReport is the global scheduler's sign that the site is there (silent sites)."""
    reports = dispatched_site_reports(graph)
    first = len(reports)
    time.sleep(3.0)  # the clock stands still: no result, no change
    assert len(reports) - first >= 2  # the watchdog looks once a wall second
    assert {r.plan_id for r in reports} == {"plan-test"}


def test_a_site_whose_final_report_waits_still_gives_a_sign_of_life(graph):
    """Past the horizon end the final report waits for the drivers' last results; the site
    must still be heard. Before, nothing went out while it waited: in a 20-site night a site
    whose telescopes the fault model repaired at the horizon end was taken as silent, left out
    of the heartbeat's sites, and restarted itself."""
    reports = dispatched_site_reports(graph)
    graph.set_time(HORIZON.end + 1.0)  # no driver ever reported: the final report waits
    time.sleep(1.0)
    first = len(reports)
    time.sleep(3.0)
    assert len(reports) - first >= 2, "nothing heard from the site while its final report waits"
    assert all(from_time_msg(r.header.stamp) < HORIZON.end for r in reports), "not final"


def test_a_replan_heard_more_than_a_block_late_takes_over_at_the_next_boundary(graph):
    """The re-plan (from block 1) is heard 40 min after its start, while block 2's visit runs:
    the held plan runs on to block 3's boundary, where that visit ends with its block, and the
    re-plan's queues apply from there -- taken over from the instant it was heard, they would
    cut the visit (its task is not in the re-plan)."""
    _, queues = start_site(graph)
    graph.set_time(HORIZON.start)
    graph.run_clock(HORIZON.start, lambda t: True)
    pub = graph.ros.publisher(SitePlan, names.site_plan_topic(SITE.name), qos.SITE_PLAN_QOS)
    first = site_plan()
    pub.publish(first)
    graph.ros.wait_for(lambda: all(queues[n] for n in TELS), 10, "the first plan's queues")
    replan = site_plan()
    replan.plan_id = "plan-test-replan1"
    replan.horizon_start = to_time_msg(HORIZON.block_start(1))
    replan.blocks = [b for b in replan.blocks if b.block_index == 2]
    for b in replan.blocks:
        b.block_id = b.block_id.replace("plan-test/", "plan-test-replan1/")
    (running,) = [b.block_id for b in first.blocks if b.block_index == 2]
    heard, boundary = HORIZON.block_start(2) + 600.0, HORIZON.block_start(3)
    t = graph.run_clock(HORIZON.start, lambda t: t >= heard, step_s=30.0)
    sent = {n: len(queues[n]) for n in TELS}
    pub.publish(replan)
    t = graph.run_clock(t, lambda t: t >= boundary - 60.0, step_s=30.0)
    assert all(q.plan_id == first.plan_id for n in TELS for q in queues[n])
    assert [task.block_id for n in TELS for task in queues[n][-1].tasks
            if task.block_id == running] == [running]  # block 2's visit still queued
    graph.run_clock(t, lambda t: t >= boundary + 60.0, step_s=30.0)  # a tick past it
    graph.ros.wait_for(lambda: all(queues[n][-1].plan_id == replan.plan_id for n in TELS), 10,
                       "the replan's queues")
    for n in TELS:
        later = [q for q in queues[n][sent[n]:] if q.plan_id == replan.plan_id]
        assert later and all(from_time_msg(q.header.stamp) == boundary for q in later)


def test_a_replan_replaces_the_plan_and_the_older_plan_arriving_again_is_ignored(graph):
    """Plan, its replan (taking over at its start), then the first plan again: one plan runs.

    Every queue sent after the replan names it and none of the first plan's blocks, whatever
    came after it -- but the target's visit begun before the take-over, which the replan
    carries (``carry_over``): its task stays as it began, once; queue revisions only grow, so
    a driver drops the first plan's queue.
    """
    _, queues = start_site(graph)
    graph.set_time(HORIZON.start)
    graph.run_clock(HORIZON.start, lambda t: True)
    pub = graph.ros.publisher(SitePlan, names.site_plan_topic(SITE.name), qos.SITE_PLAN_QOS)
    first = site_plan()
    takeover = HORIZON.block_start(1)
    s0 = HORIZON.slots_per_block - 3  # 15 min before the take-over, 30 min long
    too = SchedulingBlock("too/at1/x/v1", -7, 200.0, -30.0, SITE.name, 0,
                          takeover - 900.0, takeover + 900.0, tuple(range(s0, s0 + 12)),
                          10.0, 1e7, Mode.FOLLOW_UP, "r", 60.0)
    first.blocks.append(block_to_msg(too))
    pub.publish(first)
    graph.ros.wait_for(lambda: all(queues[n] for n in TELS), 10, "the first plan's queues")
    replan = site_plan()
    replan.plan_id = "plan-test-replan1"
    replan.horizon_start = to_time_msg(takeover)
    replan.blocks = [b for b in replan.blocks if b.block_index == 2]
    for b in replan.blocks:
        b.block_id = b.block_id.replace("plan-test/", "plan-test-replan1/")
    replan.blocks.append(block_to_msg(carry_over(too, HORIZON, plan_horizon(replan))))
    t = graph.run_clock(HORIZON.start, lambda t: t >= HORIZON.start + 60.0, step_s=30.0)
    pub.publish(replan)
    # it takes over at its start: until then the first plan's queues run on
    t = graph.run_clock(t, lambda t: t >= takeover - 60.0, step_s=30.0)
    assert all(queues[n][-1].plan_id == first.plan_id for n in TELS)
    (begun,) = [task for n in TELS for task in queues[n][-1].tasks
                if task.block_id == too.block_id]
    t = graph.run_clock(t, lambda t: t >= takeover, step_s=30.0)
    graph.ros.wait_for(lambda: all(queues[n][-1].plan_id == replan.plan_id for n in TELS), 10,
                       "the replan's queues")
    assert all(from_time_msg(queues[n][-1].header.stamp) == takeover for n in TELS)
    assert [task for n in TELS for task in queues[n][-1].tasks
            if task.block_id == too.block_id] == [begun]  # goes on as it began, once
    sent = {n: len(queues[n]) for n in TELS}
    pub.publish(first)  # stale: the site holds its replan
    graph.run_clock(t, lambda t: t >= takeover + 600.0, step_s=30.0)
    for n in TELS:
        later = queues[n][sent[n] - 1:]
        assert {q.plan_id for q in later} == {replan.plan_id}
        assert not {task.block_id for q in later for task in q.tasks} & {
            b.block_id for b in first.blocks} - {too.block_id}
        revisions = [q.revision for q in queues[n]]
        assert revisions == sorted(set(revisions))
    planned = {task.block_id for n in TELS for task in queues[n][-1].tasks if not task.reserve}
    assert planned == {b.block_id for b in replan.blocks}
