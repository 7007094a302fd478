"""The mock driver executes a queue on a sim clock exactly like core.execution; faults abort."""

from __future__ import annotations

import json
import os
import signal
import time
import warnings
from contextlib import contextmanager
from dataclasses import replace
from functools import partial
from types import SimpleNamespace

import astropy.units as u
import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from astropy.coordinates import AltAz, EarthLocation, SkyCoord, get_body, get_sun
from astropy.time import Time
from nodegraph import OVERRIDES, Graph, node_params, site_plan
from rclpy.action import ActionClient
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter
from tasched_interfaces.action import ExecuteObservation
from tasched_interfaces.msg import (
    ObservationResult,
    SiteConditions,
    SitePlan,
    TelescopeQueue,
    TelescopeStatus,
)
from tasched_interfaces.srv import SetTelescopeState

from tasched_ros.core.config import load_run_config
from tasched_ros.core.model import ObservationTask, Outcome
from tasched_ros.core.telescope.execution import UNKNOWN_POINTING, SkyLimits, plan_visit
from tasched_ros.core.world.faults import FaultConfig, simulate_faults
from tasched_ros.nodes.sim_clock import SimClock
from tasched_ros.nodes.telescope_driver import TelescopeDriver
from tasched_ros.ros import names, qos
from tasched_ros.ros.convert import record_from_msg, task_to_msg
from tasched_ros.ros.harness import (
    RosHarness,
    RosTimeout,
    console_script,
    start_process,
    stop_process,
)
from tasched_ros.ros.params import ParameterError
from tasched_ros.ros.timeconv import from_time_msg, to_time_msg

pytestmark = pytest.mark.ros

CONFIG = load_run_config(None, OVERRIDES)
H0 = CONFIG.horizon_at(0).start
SITE = CONFIG.sites()[0]
TEL = SITE.telescopes[0]


def task(k: int, start: float, end: float, ra: float, dec: float) -> ObservationTask:
    return ObservationTask(
        f"task{k}",
        f"block{k}",
        100 + k,
        ra,
        dec,
        SITE.name,
        TEL.name,
        H0 + start,
        H0 + end,
        exposure_s=30.0,
    )


def start_driver(graph, *extra: Parameter):
    graph.add(
        TelescopeDriver,
        namespace=names.telescope_ns(SITE.name, TEL.name),
        parameter_overrides=node_params(
            Parameter("site", value=SITE.name), Parameter("telescope", value=TEL.name), *extra
        ),
    )
    results = graph.ros.collect(
        ObservationResult, names.result_topic(SITE.name, TEL.name), qos.TELESCOPE_RESULT_QOS
    )
    # the site scheduler's own profile: every change must reach it, however fast
    status = graph.ros.collect(
        TelescopeStatus, names.status_topic(SITE.name, TEL.name), qos.TELESCOPE_STATUS_QOS
    )
    queue_pub = graph.ros.publisher(
        TelescopeQueue, names.queue_topic(SITE.name, TEL.name), qos.TELESCOPE_QUEUE_QOS
    )
    return results, status, queue_pub


def send(queue_pub, tasks, revision=1, epoch=0, stamp=None):
    msg = TelescopeQueue(
        site=SITE.name,
        telescope=TEL.name,
        plan_id="p",
        epoch=epoch,
        revision=revision,
        tasks=[task_to_msg(t) for t in tasks],
    )
    if stamp is not None:
        msg.header.stamp = to_time_msg(stamp)
    queue_pub.publish(msg)


def sky(conditions, t: float, dome_open: bool = True, seeing_arcsec: float = 1.0) -> None:
    """Publish the weather's report of instant ``t`` on ``conditions``."""
    report = SiteConditions(site=SITE.name, dome_open=dome_open, seeing_arcsec=seeing_arcsec)
    report.header.stamp = to_time_msg(t)
    conditions.publish(report)


def astropy_outcome(rec, job: ObservationTask) -> Outcome:
    """The outcome a record must have, from astropy alone: COMPLETED when the field is above
    the altitude limit, the sun below twilight and the moon far enough at every exposure edge
    and every <= 60 s between; SKIPPED (nothing exposed) otherwise."""
    cycle = job.exposure_s + TEL.readout_s
    n = round((rec.end - rec.start) / cycle)
    if n == 0:
        return Outcome.SKIPPED
    t = np.linspace(rec.start, rec.end, max(2, int((rec.end - rec.start) // 60) + 2))
    loc = EarthLocation.from_geodetic(SITE.lon_deg * u.deg, SITE.lat_deg * u.deg,
                                      SITE.height_m * u.m)
    frame = AltAz(obstime=Time(t, format="unix"), location=loc, pressure=0 * u.hPa)
    target = SkyCoord(job.ra_deg * u.deg, job.dec_deg * u.deg)
    alt = target.transform_to(frame).alt.deg
    sun = get_sun(frame.obstime).transform_to(frame).alt.deg
    moon = get_body("moon", frame.obstime, loc).transform_to(frame)
    vis = CONFIG.visibility
    ok = ((alt >= vis.min_altitude_deg).all() and (sun <= vis.twilight_deg).all()
          and (moon.separation(target.transform_to(frame)).deg
               >= vis.min_moon_separation_deg).all())
    return Outcome.COMPLETED if ok else Outcome.SKIPPED


def test_queue_results_match_plan_visit_and_astropy(graph):
    results, status, queue_pub = start_driver(graph)
    tasks = [task(0, 600, 1200, 150.0, 20.0), task(1, 1200, 1800, 170.0, -10.0),
             task(9, 1800, 2400, 150.0, -80.0)]  # the last never rises at Subaru
    graph.set_time(H0)
    send(queue_pub, tasks)
    graph.ros.wait_for(lambda: any(s.queue_revision == 1 for s in status), 10, "revision 1")
    graph.run_clock(H0, lambda t: len(results) >= 3)
    limits = SkyLimits(SITE, CONFIG.visibility)
    first = plan_visit(tasks[0], TEL, UNKNOWN_POINTING, now=H0, limits=limits)
    second = plan_visit(tasks[1], TEL, (150.0, 20.0), now=first.end, limits=limits)
    third = plan_visit(tasks[2], TEL, (170.0, -10.0), now=second.end, limits=limits)
    got = [record_from_msg(r) for r in results]
    assert [r.task_id for r in got] == ["task0", "task1", "task9"]
    for rec, visit in zip(got, (first, second, third)):
        assert (rec.start, rec.end) == pytest.approx((visit.start, visit.end), abs=1e-6)
    expected = [astropy_outcome(r, job) for r, job in zip(got, tasks)]
    assert expected == [Outcome.COMPLETED, Outcome.COMPLETED, Outcome.SKIPPED]
    assert [r.outcome for r in got] == expected
    assert second.slew_s > 0  # the second visit slewed from the first field
    states = [s.state for s in status]
    assert TelescopeStatus.SLEWING in states and TelescopeStatus.EXPOSING in states


def test_a_weather_station_that_falls_silent_does_not_stall_the_telescope(graph):
    """Once heard, the driver waits for each slot's report; a silent station is given up."""
    results, status, queue_pub = start_driver(graph, Parameter("weather_timeout_s", value=1.0))
    conditions = graph.ros.publisher(SiteConditions, names.site_conditions_topic(SITE.name),
                                     qos.SITE_CONDITIONS_QOS)
    graph.ros.wait_for(lambda: conditions.get_subscription_count() > 0, 10, "the driver")
    report = SiteConditions(site=SITE.name, dome_open=True, cloud_fraction=0.0,
                            seeing_arcsec=1.0)
    report.header.stamp = to_time_msg(H0)
    conditions.publish(report)  # the only report: the station dies after it
    graph.set_time(H0)
    send(queue_pub, [task(0, 600, 1200, 150.0, 20.0)])
    graph.ros.wait_for(lambda: any(s.queue_revision == 1 for s in status), 10, "revision 1")
    graph.run_clock(H0, lambda t: len(results) >= 1, step_s=30.0)
    assert record_from_msg(results[0]).outcome == Outcome.COMPLETED


def test_a_driver_expecting_weather_judges_its_first_visit_under_the_first_report(graph):
    """``expect_weather``: nothing is judged before the station's first report, however far
    the clock ran (a driver that matched the station late judged its first visits under the
    default sky: a weather night's first record differed from offline in its quality)."""
    results, _, queue_pub = start_driver(graph, Parameter("expect_weather", value=True),
                                         Parameter("weather_timeout_s", value=60.0))
    conditions = graph.ros.publisher(SiteConditions, names.site_conditions_topic(SITE.name),
                                     qos.SITE_CONDITIONS_QOS)
    send(queue_pub, [task(0, 600, 1200, 150.0, 20.0)])
    graph.run_clock(H0, lambda t: t >= H0 + 1500, step_s=100.0)
    time.sleep(0.5)
    assert not results, "judged before any report"
    for k in range(6):  # the station's reports of 0 .. 1500 s: seeing far past the cut
        sky(conditions, H0 + 300.0 * k, seeing_arcsec=4.0)
    graph.ros.wait_for(lambda: results, 10, "the visit's result")
    record = record_from_msg(results[0])
    assert record.outcome == Outcome.COMPLETED and not record.quality_ok
    assert record.seeing_arcsec >= 4.0


def test_an_older_report_sent_again_for_a_late_reader_changes_nothing(graph):
    """The station sends its recent reports again when a reader joins the topic: a driver
    that took them in already ignores the old open dome and stays CLOSED."""
    _, status, _ = start_driver(graph)
    driver = graph.nodes[-1]
    conditions = graph.ros.publisher(SiteConditions, names.site_conditions_topic(SITE.name),
                                     qos.SITE_CONDITIONS_QOS)
    graph.set_time(H0)
    graph.ros.wait_for(lambda: conditions.get_subscription_count() > 0, 10, "the driver")
    sky(conditions, H0)
    sky(conditions, H0 + 300.0, dome_open=False)
    graph.run_clock(H0, lambda t: t >= H0 + 400, step_s=50.0)
    graph.ros.wait_for(lambda: status and status[-1].state == TelescopeStatus.CLOSED, 10,
                       "CLOSED")
    n = len(status)
    sky(conditions, H0)  # the repeats for a late reader
    sky(conditions, H0 + 300.0, dome_open=False)
    graph.set_time(H0 + 450.0)
    time.sleep(1.0)
    assert not driver.dome_open
    assert [s.reason for s in status[n:] if s.state != TelescopeStatus.CLOSED] == []
    assert [s for s, _ in driver.conditions] == [H0, H0 + 300.0]


def driver_told(graph, reports: list[tuple[float, bool, float]], until: float):
    """A driver that took in the station's ``reports`` (stamp, dome open, seeing), its clock
    run to ``until``."""
    start_driver(graph, Parameter("weather_timeout_s", value=60.0))
    driver = graph.nodes[-1]
    conditions = graph.ros.publisher(SiteConditions, names.site_conditions_topic(SITE.name),
                                     qos.SITE_CONDITIONS_QOS)
    graph.set_time(H0)
    graph.ros.wait_for(lambda: conditions.get_subscription_count() > 0, 10, "the driver")
    for stamp, dome_open, seeing in reports:
        sky(conditions, stamp, dome_open=dome_open, seeing_arcsec=seeing)
    graph.run_clock(H0, lambda t: t >= until, step_s=50.0)
    graph.ros.wait_for(lambda: len(driver.conditions) == len(reports), 10, "the reports")
    return driver


def test_a_slot_not_reported_yet_takes_the_last_sky_heard_not_the_default(graph):
    """An abort mid-slew meets the sky of a start the telescope never reached, whose slot may
    not be reported yet: the dome as last reported (closed), not the default's open -- else a
    spare cut by the dome closing left an ABORTED record where the offline run left none."""
    driver = driver_told(graph, [(H0, True, 1.0), (H0 + 300.0, False, 2.5)], until=H0 + 400)
    assert driver.condition_at(H0 + 650.0) is None  # slot H0 + 600 is on its way
    ahead = driver.sky_at(H0 + 650.0)
    assert not ahead.dome_open and ahead.seeing_arcsec == 2.5
    assert driver.sky_at(H0 + 100.0).dome_open  # a reported slot: its own report


def test_a_slot_the_station_never_reported_is_said_once_not_judged_silently(graph):
    """A station that skipped a slot (the mock weather did at a horizon's last one): a visit
    of it is judged under the report before, and the driver warns and counts it once."""
    driver = driver_told(graph, [(H0, True, 0.9), (H0 + 600.0, True, 1.7)],  # none of H0 + 300
                         until=H0 + 700)
    assert driver.n_missing_slots == 0  # nothing judged in that slot yet
    assert driver.condition_at(H0 + 350.0).seeing_arcsec == 0.9
    assert driver.condition_at(H0 + 400.0).seeing_arcsec == 0.9
    assert driver.n_missing_slots == 1
    assert driver.condition_at(H0 + 650.0).seeing_arcsec == 1.7 and driver.n_missing_slots == 1
    assert driver.diagnose()[2]["weather_slots_missing"] == 1


def test_fault_mid_visit_aborts_and_bad_requests_are_refused(graph):
    results, status, queue_pub = start_driver(graph)
    graph.set_time(H0)
    send(queue_pub, [task(2, 600, 3600, 150.0, 20.0)])
    graph.ros.wait_for(lambda: any(s.queue_revision == 1 for s in status), 10, "revision 1")
    t = graph.run_clock(H0, lambda t: t >= H0 + 900)
    graph.ros.wait_for(lambda: status[-1].state == TelescopeStatus.EXPOSING, 5, "exposing")
    service = names.set_state_service(SITE.name, TEL.name)
    wrong = graph.ros.call(
        SetTelescopeState,
        service,
        SetTelescopeState.Request(site=SITE.name, telescope="t9", state=TelescopeStatus.FAULT),
    )
    assert not wrong.success and "t9" in wrong.reason
    odd = graph.ros.call(
        SetTelescopeState,
        service,
        SetTelescopeState.Request(site=SITE.name, telescope=TEL.name, state=42),
    )
    assert not odd.success and "42" in odd.reason
    answer = graph.ros.call(
        SetTelescopeState,
        service,
        SetTelescopeState.Request(
            site=SITE.name, telescope=TEL.name, state=TelescopeStatus.FAULT, reason="test fault"
        ),
    )
    assert answer.success and answer.previous_state == TelescopeStatus.EXPOSING
    graph.ros.wait_for(lambda: results, 10, "the aborted result")
    rec = record_from_msg(results[0])
    assert rec.outcome == Outcome.ABORTED and "test fault" in rec.reason
    assert rec.start == H0 + 600 and H0 + 600 < rec.end <= t + 1e-6
    assert status[-1].state == TelescopeStatus.FAULT


def test_a_dome_closing_during_a_fault_leaves_the_fault_standing(graph):
    """A fault outlasts the dome: the closing must not turn FAULT into CLOSED, which the site
    counts as in service (seen: a 5-site weather night with modelled faults, where the site
    gave a re-plan's block to its faulted telescope and the graph parted from offline). The
    repair under the shut dome brings it back CLOSED, the opening IDLE."""
    results, status, queue_pub = start_driver(graph)
    driver = graph.nodes[-1]
    conditions = graph.ros.publisher(SiteConditions, names.site_conditions_topic(SITE.name),
                                     qos.SITE_CONDITIONS_QOS)
    graph.ros.wait_for(lambda: conditions.get_subscription_count() > 0, 10, "the driver")

    def dome(t: float, is_open: bool) -> None:
        report = SiteConditions(site=SITE.name, dome_open=is_open, seeing_arcsec=1.0)
        report.header.stamp = to_time_msg(t)
        conditions.publish(report)

    def now_in(state: int) -> None:
        graph.ros.wait_for(lambda: status and status[-1].state == state, 10,
                           f"state {state}, not {status[-1].state if status else None}")

    graph.set_time(H0)
    dome(H0, True)
    send(queue_pub, [task(0, 600, 1200, 150.0, 20.0)])
    graph.ros.wait_for(lambda: any(s.queue_revision == 1 for s in status), 10, "revision 1")
    service = names.set_state_service(SITE.name, TEL.name)
    fault = graph.ros.call(SetTelescopeState, service, SetTelescopeState.Request(
        site=SITE.name, telescope=TEL.name, state=TelescopeStatus.FAULT, reason="test fault"))
    assert fault.success
    now_in(TelescopeStatus.FAULT)
    graph.set_time(H0 + 300.0)
    dome(H0 + 300.0, False)
    graph.set_time(H0 + 330.0)
    time.sleep(1.0)  # the driver takes the report in at once (a CLOSED would come now)
    assert status[-1].state == TelescopeStatus.FAULT, status[-1].reason
    dome(H0 + 360.0, True)  # the dome opens again: still out with the fault
    graph.set_time(H0 + 390.0)
    time.sleep(1.0)  # the driver takes the report in at once (a CLOSED would come now)
    assert status[-1].state == TelescopeStatus.FAULT, status[-1].reason
    dome(H0 + 420.0, False)
    graph.set_time(H0 + 450.0)  # taken in once the driver's clock reaches it
    graph.ros.wait_for(lambda: not driver.dome_open, 10, "the closing taken in")
    repaired = graph.ros.call(SetTelescopeState, service, SetTelescopeState.Request(
        site=SITE.name, telescope=TEL.name, state=TelescopeStatus.IDLE, reason="repaired"))
    assert repaired.success and repaired.previous_state == TelescopeStatus.FAULT
    now_in(TelescopeStatus.CLOSED)
    dome(H0 + 480.0, True)
    graph.set_time(H0 + 500.0)
    now_in(TelescopeStatus.IDLE)


def test_out_of_range_parameters_are_refused(graph):
    with pytest.raises(ParameterError, match="'speed'.*0.1"):
        graph.add(
            SimClock,
            parameter_overrides=node_params(Parameter("speed", value=0.0), sim_time=False),
        )
    with pytest.raises(ParameterError, match="'telescope'.*t9"):
        graph.add(
            TelescopeDriver,
            parameter_overrides=node_params(
                Parameter("site", value=SITE.name), Parameter("telescope", value="t9")
            ),
        )
    # the contract: a status at least every 10 s, so no longer period (nor a default above it)
    with pytest.raises(ParameterError, match="'status_period_s'.*10"):
        graph.add(
            TelescopeDriver,
            parameter_overrides=node_params(
                Parameter("site", value=SITE.name), Parameter("telescope", value=TEL.name),
                Parameter("status_period_s", value=10.5)
            ),
        )


@contextmanager
def action_rig(ros_domain_id):
    """A driver, its topics and an ExecuteObservation client, the clock at H0.

    All on ONE executor thread -- what rclpy's MultiThreadedExecutor() gets on a one-CPU host:
    a goal that held its thread while waiting for sim time would starve the /clock callback
    and never end (these tests then time out).
    """
    one_cpu = partial(MultiThreadedExecutor, num_threads=1)
    with warnings.catch_warnings():  # "used with a single thread": that is the point here
        warnings.simplefilter("ignore", UserWarning)
        ros = RosHarness(f"action_probe_{os.getpid()}", domain_id=ros_domain_id,
                         executor_type=one_cpu)
    graph = Graph(ros)
    try:
        results, status, _ = start_driver(graph)
        graph.set_time(H0)
        graph.ros.wait_for(lambda: status, 10, "the driver's first status")
        client = ActionClient(ros.node, ExecuteObservation,
                              names.execute_observation_action(SITE.name, TEL.name))
        assert client.wait_for_server(timeout_sec=10)
        yield SimpleNamespace(graph=graph, client=client, results=results, status=status,
                              driver=graph.nodes[-1])
        client.destroy()
    finally:
        ros.executor.shutdown(timeout_sec=2.0)
        for node in graph.nodes:
            node.destroy_node()
        ros.close()


def send_goal(rig, job: ObservationTask):
    """(goal handle once answered, the feedback list it fills)."""
    feedback: list = []
    sent = rig.client.send_goal_async(ExecuteObservation.Goal(task=task_to_msg(job)),
                                      feedback_callback=lambda m: feedback.append(m.feedback))
    handle = rig.graph.ros.wait_for(lambda: sent.done() and sent.result(), 10, "the answer")
    return handle, feedback


def goal_under_way(rig, job: ObservationTask, for_s: float):
    """Send ``job`` at H0 and run the clock ``for_s`` into it: (handle, result future, time)."""
    handle, feedback = send_goal(rig, job)
    assert handle.accepted
    done = handle.get_result_async()
    t = rig.graph.run_clock(H0, lambda t: t >= H0 + for_s and feedback, step_s=10.0)
    assert feedback[-1].phase == "expose"
    return handle, done, t


def set_state(rig, state: int, reason: str = ""):
    return rig.graph.ros.call(
        SetTelescopeState,
        names.set_state_service(SITE.name, TEL.name),
        SetTelescopeState.Request(site=SITE.name, telescope=TEL.name, state=state,
                                  reason=reason),
    )


def run_action(rig, job: ObservationTask, step_s: float = 20.0):
    """Run ``job`` as a goal from H0 to its end: (goal result, record, feedback)."""
    handle, feedback = send_goal(rig, job)
    assert handle.accepted
    done = handle.get_result_async()
    rig.graph.run_clock(H0, lambda t: done.done(), step_s=step_s, timeout=120.0)
    rig.graph.ros.wait_for(lambda: rig.results, 10, "the result on the result topic")
    return done.result(), record_from_msg(done.result().result.result), feedback


def test_execute_observation_action_gives_phase_feedback_and_the_result(ros_domain_id):
    job = task(7, 0, 600, 170.0, 20.0)
    with action_rig(ros_domain_id) as rig:
        rig.driver.session.mount.pointing = (150.0, 20.0)  # pointing elsewhere: it slews
        result, rec, feedback = run_action(rig, job, step_s=2.0)
        results = list(rig.results)
    visit = plan_visit(job, TEL, (150.0, 20.0), now=H0)
    assert result.status == GoalStatus.STATUS_SUCCEEDED
    assert rec.task_id == "task7" and rec.end == pytest.approx(visit.end, abs=1e-6)
    assert rec.outcome == Outcome.COMPLETED and visit.n_exposures == 14 and visit.slew_s > 5
    assert [r.task_id for r in results] == ["task7"]  # also published on the result topic
    assert [f.phase for f in feedback] == ["slew", "settle", "expose", "readout"]
    # each phase's progress is the visit's elapsed fraction within that phase's interval
    begin, span = H0, visit.end - H0
    edges = [H0, visit.start - TEL.settle_s, visit.start, visit.end - TEL.readout_s, visit.end]
    for f, lo, hi in zip(feedback, edges, edges[1:]):
        assert (lo - begin) / span <= f.progress < (hi - begin) / span, (f.phase, f.progress)
    assert [f.state for f in feedback] == [TelescopeStatus.SLEWING] * 2 + [
        TelescopeStatus.EXPOSING] * 2


def test_a_fault_during_a_goal_aborts_it_and_the_fault_stands(ros_domain_id):
    with action_rig(ros_domain_id) as rig:
        _, done, t = goal_under_way(rig, task(10, 0, 600, 150.0, 20.0), 120.0)
        second, _ = send_goal(rig, task(11, 0, 600, 160.0, 20.0))
        assert not second.accepted  # one goal at a time
        answer = set_state(rig, TelescopeStatus.FAULT, "test fault")
        assert answer.success and answer.previous_state == TelescopeStatus.EXPOSING
        rig.graph.ros.wait_for(done.done, 10, "the goal's end")
        assert done.result().status == GoalStatus.STATUS_ABORTED
        rec = record_from_msg(done.result().result.result)
        assert rec.outcome == Outcome.ABORTED and "test fault" in rec.reason
        assert rec.start == H0 and rec.end == pytest.approx(t, abs=1e-6)
        rig.graph.run_clock(t, lambda t: t >= H0 + 700, step_s=50.0)  # past the visit's end
        driver = rig.driver
        rig.graph.ros.wait_for(lambda: rig.status[-1].sequence == driver.sequence, 5, "status")
        assert rig.status[-1].state == TelescopeStatus.FAULT == driver.state
        assert [r.task_id for r in rig.results] == ["task10"]


def test_a_cancelled_goal_ends_aborted_at_the_cancel_and_the_telescope_is_idle(ros_domain_id):
    with action_rig(ros_domain_id) as rig:
        handle, done, t = goal_under_way(rig, task(12, 0, 600, 150.0, 20.0), 60.0)
        cancel = handle.cancel_goal_async()
        rig.graph.ros.wait_for(lambda: cancel.done() and done.done(), 10, "the cancel")
        assert done.result().status == GoalStatus.STATUS_CANCELED
        rec = record_from_msg(done.result().result.result)
        assert rec.outcome == Outcome.ABORTED and rec.reason == "cancelled"
        assert rec.end == pytest.approx(t, abs=1e-6)
        rig.graph.ros.wait_for(lambda: rig.status[-1].state == TelescopeStatus.IDLE, 5, "IDLE")
        after, _ = send_goal(rig, task(13, 0, 600, 150.0, 20.0))
        assert after.accepted  # free again
        ended = after.get_result_async()
        after.cancel_goal_async()
        rig.graph.ros.wait_for(ended.done, 10, "the second cancel")


def test_an_action_for_a_field_below_the_limit_exposes_nothing_and_says_why(ros_domain_id):
    """Work from outside the plan is checked like a queue's: every constraint, every exposure."""
    with action_rig(ros_domain_id) as rig:
        _, rec, _ = run_action(rig, task(8, 0, 600, 150.0, -80.0))  # never rises
        results = list(rig.results)
    assert rec.outcome == Outcome.SKIPPED and rec.start == rec.end
    assert rec.reason.startswith("field at -") and "(limit 30.00)" in rec.reason
    assert [r.task_id for r in results] == ["task8"]


def test_queues_by_epoch_then_revision_idle_refused_while_exposing_no_status_lost(graph):
    results, status, queue_pub = start_driver(graph)
    driver = graph.nodes[-1]
    graph.set_time(H0)

    def holding(epoch: int, revision: int) -> bool:
        return any((s.queue_epoch, s.queue_revision) == (epoch, revision) for s in status)

    send(queue_pub, [task(3, 600, 1200, 150.0, 20.0)], revision=5, epoch=100)
    graph.ros.wait_for(lambda: holding(100, 5), 10, "epoch 100 revision 5")
    send(queue_pub, [task(4, 600, 3600, 160.0, 20.0)], revision=1, epoch=200)  # site restarted
    graph.ros.wait_for(lambda: holding(200, 1), 10, "the restarted site's revision 1")
    send(queue_pub, [task(5, 600, 3600, 170.0, 20.0)], revision=9, epoch=100)  # stale copy
    graph.ros.wait_for(lambda: driver.diagnostics.rejected["queue"] == 1, 10, "the refusal")
    send(queue_pub, [task(6, 600, 3600, 170.0, 20.0)], revision=1, epoch=200)  # a repeat
    graph.ros.wait_for(lambda: driver.diagnostics.rejected["queue"] == 2, 10, "the refusal")
    assert [t.task_id for t in driver.session.tasks] == ["task4"]

    graph.run_clock(H0, lambda t: t >= H0 + 900)
    graph.ros.wait_for(lambda: status[-1].state == TelescopeStatus.EXPOSING, 5, "exposing")
    answer = graph.ros.call(
        SetTelescopeState,
        names.set_state_service(SITE.name, TEL.name),
        SetTelescopeState.Request(site=SITE.name, telescope=TEL.name,
                                  state=TelescopeStatus.IDLE),
    )
    assert not answer.success and "EXPOSING" in answer.reason
    assert answer.previous_state == TelescopeStatus.EXPOSING
    assert driver.state == TelescopeStatus.EXPOSING and not results
    assert all(s.state != TelescopeStatus.IDLE for s in status[-1:])
    # every status reached a TELESCOPE_STATUS_QOS reader, numbered without a gap
    graph.ros.wait_for(lambda: status[-1].sequence == driver.sequence, 5, "the last status")
    assert [s.sequence for s in status] == list(range(1, driver.sequence + 1))


def test_the_fault_model_fails_and_repairs_the_telescope_at_its_own_instants(graph):
    """faults.mtbf_h > 0: the driver fails at each modelled start and is back at its end, the
    visit aborted and the statuses stamped at those instants (not when the clock noticed), and
    a late report of a passed horizon replays none of its faults."""
    model = [Parameter("faults.mtbf_h", value=0.5), Parameter("faults.mttr_h", value=0.25)]
    results, status, queue_pub = start_driver(graph, *model)
    conditions = graph.ros.publisher(SiteConditions, names.site_conditions_topic(SITE.name),
                                     qos.SITE_CONDITIONS_QOS)
    horizon = CONFIG.horizon_at(0)
    faults = simulate_faults([replace(SITE, telescopes=(TEL,))], horizon,
                             FaultConfig(mtbf_h=0.5, mttr_h=0.25), CONFIG.simulation.seed)
    first = faults[0]
    assert H0 + 1200 < first.start < first.end < H0 + 3000  # seed 0: 2317 s to 2919 s
    graph.set_time(H0)
    send(queue_pub, [task(0, 600, 3000, 150.0, 20.0), task(1, 3000, 3600, 150.0, 20.0)])
    graph.ros.wait_for(lambda: any(s.queue_revision == 1 for s in status), 10, "revision 1")
    t = graph.run_clock(H0, lambda t: len(results) >= 2, step_s=50.0)
    cut, after = (record_from_msg(r) for r in results)
    assert cut.outcome == Outcome.ABORTED and cut.end == first.start  # not the clock's step
    assert "fault model" in cut.reason
    assert after.task_id == "task1" and after.start == H0 + 3000  # in service again

    def stamps(state: int) -> list[float]:
        return [from_time_msg(s.header.stamp) for s in status
                if s.state == state and s.reason.startswith("fault model")]
    assert stamps(TelescopeStatus.FAULT)[:1] == [first.start]
    assert stamps(TelescopeStatus.IDLE)[:1] == [first.end]

    t = graph.run_clock(t, lambda t: t > horizon.end + 60.0, step_s=600.0)
    late = SiteConditions(site=SITE.name, dome_open=True, seeing_arcsec=1.0)
    late.header.stamp = to_time_msg(horizon.end - 60.0)
    conditions.publish(late)
    graph.run_clock(t, lambda u: u > t + 200.0, step_s=50.0)
    here = [f.start for f in faults]
    assert [s for s in stamps(TelescopeStatus.FAULT) if s < horizon.end] == here


def test_a_revision_heard_late_ends_the_visit_that_left_it_at_the_revisions_stamp(graph):
    """The site closed at 1200 s; its empty revision reaches a driver that is at 1500 s."""
    results, status, queue_pub = start_driver(graph)
    send(queue_pub, [task(7, 600, 3600, 150.0, 20.0)], revision=1)
    graph.run_clock(H0, lambda t: t >= H0 + 1500)
    graph.ros.wait_for(lambda: status[-1].state == TelescopeStatus.EXPOSING, 5, "exposing")
    send(queue_pub, [], revision=2, stamp=H0 + 1200)
    graph.ros.wait_for(lambda: results, 10, "the aborted visit's result")
    record = record_from_msg(results[-1])
    assert record.outcome == Outcome.ABORTED and "revision 2" in record.reason
    assert record.end == H0 + 1200


def test_a_revision_stamped_ahead_of_the_drivers_clock_waits_for_its_instant(graph):
    """The site heard /clock first and sent a revision stamped where it applies from, 600 s
    ahead of this driver's clock: the held queue runs up to there first, as offline (applied
    at once, a 5-site night's telescope never tried the held queue's last task of a block,
    SKIPPED offline)."""
    results, status, queue_pub = start_driver(graph)
    send(queue_pub, [task(0, 600, 1800, 150.0, 20.0)], revision=1)
    t = graph.run_clock(H0, lambda t: t >= H0 + 300)
    graph.ros.wait_for(lambda: any(s.queue_revision == 1 for s in status), 10, "revision 1")
    send(queue_pub, [task(1, 1800, 3600, 160.0, 20.0)], revision=2, stamp=H0 + 900)
    time.sleep(0.5)
    assert all(s.queue_revision < 2 for s in status), "taken in before its instant"
    graph.run_clock(t, lambda t: t >= H0 + 950)
    graph.ros.wait_for(lambda: results and status[-1].queue_revision == 2, 10,
                       "the revision at its instant and the held visit's result")
    record = record_from_msg(results[0])
    assert record.task_id == "task0" and record.outcome == Outcome.ABORTED
    assert record.end == H0 + 900 and "revision 2" in record.reason


def test_a_due_revision_waits_for_the_sky_up_to_its_instant(graph):
    """The clock is past a revision's instant but the weather's report of the slot before it
    has not come (a 500 s clock step brings the clock first): the held queue is judged up to
    the instant under that report before the revision is taken in -- the dome closed at 900 s
    ends the visit there, not the revision at 1000 s."""
    results, status, queue_pub = start_driver(graph)
    driver = graph.nodes[-1]
    conditions = graph.ros.publisher(SiteConditions, names.site_conditions_topic(SITE.name),
                                     qos.SITE_CONDITIONS_QOS)
    send(queue_pub, [task(0, 600, 1800, 150.0, 20.0)], revision=1)
    graph.set_time(H0)
    for at in (0.0, 300.0, 600.0):
        sky(conditions, H0 + at)
    t = graph.run_clock(H0, lambda t: t >= H0 + 800)
    graph.ros.wait_for(lambda: status[-1].state == TelescopeStatus.EXPOSING, 10, "exposing")
    send(queue_pub, [task(1, 1800, 3600, 160.0, 20.0)], revision=2, stamp=H0 + 1000)
    graph.run_clock(t, lambda t: t >= H0 + 1100)
    time.sleep(0.5)
    assert driver.revision == 1 and not results, "taken in before the sky was known"
    sky(conditions, H0 + 900.0, dome_open=False)
    graph.ros.wait_for(lambda: results and driver.revision == 2, 10,
                       "the dome's abort, then the revision")
    record = record_from_msg(results[0])
    assert record.outcome == Outcome.ABORTED and record.end == H0 + 900
    assert "dome closed" in record.reason


def test_a_dome_closing_heard_ahead_of_the_drivers_clock_waits_for_its_instant(graph):
    """The weather heard /clock first: its reports up to a closing at 1500 s reach a driver
    that is at 700 s. The held queue runs up to the closing first, as offline: the visit in
    hand ends COMPLETED, the next runs and is cut at the closing (taken in at once, the
    closing ended the first at 1500 s and the second was never tried)."""
    results, _, queue_pub = start_driver(graph)
    conditions = graph.ros.publisher(SiteConditions, names.site_conditions_topic(SITE.name),
                                     qos.SITE_CONDITIONS_QOS)
    send(queue_pub, [task(0, 600, 900, 150.0, 20.0), task(1, 900, 1800, 150.0, 20.0)])
    t = graph.run_clock(H0, lambda t: t >= H0 + 700)
    for k in range(6):  # 0 .. 1500 s, the dome shut at 1500 s
        msg = SiteConditions(site=SITE.name, dome_open=k < 5, seeing_arcsec=1.0)
        msg.header.stamp = to_time_msg(H0 + 300.0 * k)
        conditions.publish(msg)
    time.sleep(0.5)
    graph.run_clock(t, lambda t: t >= H0 + 1600)
    graph.ros.wait_for(lambda: len(results) >= 2, 10, "both visits' results")
    first, second = (record_from_msg(r) for r in results[:2])
    assert (first.task_id, first.outcome) == ("task0", Outcome.COMPLETED)
    assert (second.task_id, second.outcome) == ("task1", Outcome.ABORTED)
    assert second.end == H0 + 1500 and "dome closed" in second.reason


def test_an_unstamped_revision_is_taken_in_at_once_whatever_the_sky_known(graph):
    """No stamp: the revision applies from when it came, so it waits for no report (its
    instant, "now", would move on with the clock ahead of the weather's reports)."""
    _, _, queue_pub = start_driver(graph)
    driver = graph.nodes[-1]
    conditions = graph.ros.publisher(SiteConditions, names.site_conditions_topic(SITE.name),
                                     qos.SITE_CONDITIONS_QOS)
    msg = SiteConditions(site=SITE.name, dome_open=True, seeing_arcsec=1.0)
    msg.header.stamp = to_time_msg(H0)
    graph.set_time(H0)
    conditions.publish(msg)
    graph.ros.wait_for(lambda: driver.conditions, 10, "the report of the first slot")
    graph.run_clock(H0, lambda t: t >= H0 + 400)  # the next slot's report never comes
    send(queue_pub, [task(0, 600, 1800, 150.0, 20.0)])
    graph.ros.wait_for(lambda: driver.revision == 1, 5, "the revision taken in")


def test_the_driver_acts_at_a_modelled_instant_the_clock_holds_at(graph):
    """The sim clock holds 1 us after a modelled fault until the site answered: the driver
    must fail there, though its periodic tick is not due."""
    model = [Parameter("faults.mtbf_h", value=0.5), Parameter("faults.mttr_h", value=0.25)]
    _, status, _ = start_driver(graph, *model)
    first = simulate_faults([replace(SITE, telescopes=(TEL,))], CONFIG.horizon_at(0),
                            FaultConfig(mtbf_h=0.5, mttr_h=0.25), CONFIG.simulation.seed)[0]
    graph.run_clock(H0, lambda t: t >= first.start - 100.0, step_s=50.0)
    for before in (first.start - 20.0, first.start - 5.0):  # small steps: no tick due
        graph.set_time(before)
        time.sleep(0.2)
    graph.set_time(first.start + 1e-6)  # ... and then held there
    graph.ros.wait_for(lambda: any(s.state == TelescopeStatus.FAULT for s in status), 5.0,
                       "FAULT at the held instant")


def test_a_visit_s_result_is_out_when_the_clock_passes_its_end_not_a_tick_later(graph):
    """The sim clock holds just past a re-plan's instant, which must read every result ended
    by then: the driver wakes at its visit's end, though its periodic tick is not due (a
    20-site night's re-plan read a history without a result ended 0.9 s before its instant,
    published a tick later, and differed from the offline run's)."""
    results, status, queue_pub = start_driver(graph)
    job = task(0, 607, 1185, 150.0, 20.0)  # its visit ends off the periodic tick's 30 s grid
    graph.set_time(H0)
    send(queue_pub, [job])
    graph.ros.wait_for(lambda: any(s.queue_revision == 1 for s in status), 10, "revision 1")
    end = plan_visit(job, TEL, UNKNOWN_POINTING, now=H0,
                     limits=SkyLimits(SITE, CONFIG.visibility)).end
    assert 2.0 < (end - H0) % 30.0 < 28.0
    t = graph.run_clock(H0, lambda t: t >= end - 100.0, step_s=50.0)
    assert not results
    for before in np.arange(max(t, end - 4.0), end, 1.0):  # 1 s steps: no 30 s tick due
        graph.set_time(float(before))
        time.sleep(0.1)
    assert not results
    graph.set_time(end + 1e-6)  # ... and held there
    graph.ros.wait_for(lambda: results, 5.0, "the result at the visit's end")
    assert record_from_msg(results[0]).end == pytest.approx(end, abs=1e-6)


def last_alive_at(journal) -> float:
    """The last instant a driver's journal says it was alive (its JSON lines, as documented)."""
    if not journal.exists():
        return -float("inf")
    whole = journal.read_text().split("\n")[:-1]  # a line being written has no newline yet
    lines = [json.loads(line) for line in whole if line]
    return max((line["alive_at"] for line in lines if "alive_at" in line), default=-float("inf"))


def test_a_killed_driver_reports_its_cut_exposure_aborted_once_and_resumes(graph, tmp_path,
                                                                           ros_domain_id):
    """SIGKILL of a real driver process mid-exposure (issue 11): started again on its journal it
    reports the exposure ABORTED exactly once, does not run that task again, and goes on with
    the queue's latest revision, published while it was dead."""
    cmd = [console_script("tasched-telescope-driver"), "--ros-args", "-r",
           f"__ns:={names.telescope_ns(SITE.name, TEL.name)}", "-p", f"site:={SITE.name}",
           "-p", f"telescope:={TEL.name}", "-p", "use_sim_time:=true",
           "-p", f"overrides:={OVERRIDES!r}", "-p", f"journal_dir:={tmp_path}"]
    results = graph.ros.collect(ObservationResult, names.result_topic(SITE.name, TEL.name),
                                qos.TELESCOPE_RESULT_QOS)
    status = graph.ros.collect(TelescopeStatus, names.status_topic(SITE.name, TEL.name),
                               qos.TELESCOPE_STATUS_QOS)
    queue_pub = graph.ros.node.create_publisher(
        TelescopeQueue, names.queue_topic(SITE.name, TEL.name), qos.TELESCOPE_QUEUE_QOS)
    long, after = task(0, 600, 1800, 150.0, 20.0), task(1, 1800, 2400, 170.0, -10.0)
    journal = tmp_path / f"{SITE.name}_{TEL.name}.jsonl"
    driver = start_process(cmd, ros_domain_id)
    try:
        graph.ros.wait_for(lambda: queue_pub.get_subscription_count() > 0, 30, "the driver")
        graph.set_time(H0)
        send(queue_pub, [long], epoch=7)
        graph.ros.wait_for(lambda: any(s.queue_revision == 1 for s in status), 20, "revision 1")
        t = graph.run_clock(H0, lambda t: t >= H0 + 900.0, step_s=30.0)
        graph.ros.wait_for(lambda: status and status[-1].state == TelescopeStatus.EXPOSING,
                           10, "task0 exposing")
        # on: the driver notes itself alive once a wall second (on its sim-time tick)
        t = graph.run_clock(t, lambda t: last_alive_at(journal) >= H0 + 900.0, step_s=1.0)
        assert t < H0 + 1500.0
        driver.send_signal(signal.SIGKILL)
        driver.wait(10)
        assert not results  # nothing finished before the kill
        send(queue_pub, [long, after], revision=2, epoch=7)  # latched: the latest revision
        heard = len(status)
        driver = start_process(cmd, ros_domain_id)
        graph.ros.wait_for(lambda: any(s.queue_revision == 2 for s in status[heard:]), 30,
                           "the driver started again holding revision 2")
        graph.run_clock(t, lambda t: len(results) >= 2, step_s=30.0, timeout=60.0)
        time.sleep(1.0)  # a repeat would come now
        got = [record_from_msg(r) for r in results]
        # the site scheduler restarts (a new epoch, a new result subscription): it gets the
        # driver's results again
        again = graph.ros.collect(ObservationResult, names.result_topic(SITE.name, TEL.name),
                                  qos.TELESCOPE_RESULT_QOS)
        send(queue_pub, [long, after], revision=1, epoch=8)
        graph.ros.wait_for(lambda: len(again) >= 2, 10, "the results sent again")
        again = list(again)  # what came to that run
        # the whole site process dies and comes back after its last block: the new run's
        # first queue is empty, and the restarted driver, which knows no horizon, re-sends its
        # journal all the same
        driver.send_signal(signal.SIGKILL)
        driver.wait(10)
        late = graph.ros.collect(ObservationResult, names.result_topic(SITE.name, TEL.name),
                                 qos.TELESCOPE_RESULT_QOS)
        send(queue_pub, [], revision=1, epoch=9)
        driver = start_process(cmd, ros_domain_id)
        graph.ros.wait_for(lambda: len(late) >= 2, 30, "the results sent after an empty queue")
    finally:
        log = stop_process(driver)
    assert [(r.task_id, r.outcome) for r in got] == [
        ("task0", Outcome.ABORTED), ("task1", Outcome.COMPLETED)], (got, log)
    def key(r):
        return r.task_id, r.outcome, r.start, r.end
    assert [key(record_from_msg(r)) for r in again] == [key(r) for r in got]
    assert [key(record_from_msg(r)) for r in late] == [key(r) for r in got]
    cut = got[0]
    assert cut.start < H0 + 900.0 <= cut.end < H0 + 1800.0 and "cut" in cut.reason
    assert "Traceback" not in log, log


def test_a_new_run_gets_the_results_again_once_its_own_reader_is_matched(graph):
    """A killed site scheduler's subscription stays listed and matched under the same node name
    until its lease ends: the driver must not take it for the new run's. Here the old run's
    reader lives on, and the new run's is created only after its first queue came -- the
    re-send must wait for it (it went to the old reader alone and the restarted site missed the
    visit's result, a CI run of session 11)."""
    results, status, queue_pub = start_driver(graph)
    send(queue_pub, [task(0, 600, 1200, 150.0, 20.0)], epoch=7)
    graph.ros.wait_for(lambda: any(s.queue_revision == 1 for s in status), 10, "revision 1")
    graph.run_clock(H0, lambda t: results, step_s=30.0)
    send(queue_pub, [task(0, 600, 1200, 150.0, 20.0)], epoch=8)
    graph.ros.wait_for(lambda: any(s.queue_epoch == 8 for s in status), 10, "epoch 8 taken")
    graph.run_clock(H0 + 1260.0, lambda t: t >= H0 + 1290.0, step_s=1.0)  # ticks: not yet
    assert len(results) == 1
    again = graph.ros.collect(ObservationResult, names.result_topic(SITE.name, TEL.name),
                              qos.TELESCOPE_RESULT_QOS)
    graph.run_clock(H0 + 1290.0, lambda t: again, step_s=1.0)
    assert [m.task_id for m in again] == ["task0"]


def test_a_site_scheduler_killed_while_its_driver_exposes_gets_the_result_on_its_return(
        graph, tmp_path, ros_domain_id):
    """SIGKILL of a real site-scheduler process while its driver exposes (issue 11): the driver
    completes the visit, nobody forwards its result; the site process started again sends a
    queue of a new epoch, the driver sends its results again and the site forwards the visit's
    result -- once, though its new run never queued that task (the block had passed)."""
    results, status, _ = start_driver(graph)
    # read as the global scheduler reads: the restarted site may forward before this process
    # matched its new writer (a volatile reader missed it in two CI runs); history delivers it
    forwarded = graph.ros.collect(ObservationResult, names.OBSERVATION_RESULTS_TOPIC,
                                  qos.OBSERVATION_RESULTS_KEPT_QOS)
    cmd = [console_script("tasched-site-scheduler"), "--ros-args", "-r",
           f"__ns:={names.site_ns(SITE.name)}", "-p", f"site:={SITE.name}",
           "-p", "use_sim_time:=true", "-p", f"overrides:={OVERRIDES!r}",
           "-p", f"results_path:={tmp_path / 'site.sqlite'}"]
    plan_pub = graph.ros.node.create_publisher(SitePlan, names.site_plan_topic(SITE.name),
                                               qos.SITE_PLAN_QOS)
    site = start_process(cmd, ros_domain_id)
    try:
        graph.ros.wait_for(lambda: plan_pub.get_subscription_count() > 0, 30, "the site")
        plan_pub.publish(site_plan())
        # small steps until the site, which needs the clock to dispatch, sent the queue
        t = graph.run_clock(H0, lambda t: any(s.queue_revision for s in status), step_s=1.0)
        graph.run_clock(t, lambda t: t >= H0 + 2400.0, step_s=30.0)
        graph.ros.wait_for(lambda: status[-1].state == TelescopeStatus.EXPOSING, 10, "exposing")
        task_id = status[-1].current_task_id
        site.send_signal(signal.SIGKILL)
        site.wait(10)
        t = graph.run_clock(H0 + 2400.0, lambda t: any(r.task_id == task_id for r in results),
                            step_s=30.0)
        assert not [m for m in forwarded if m.task_id == task_id]  # nobody heard it
        site = start_process(cmd, ros_domain_id)
        try:
            graph.run_clock(t, lambda t: [m for m in forwarded if m.task_id == task_id],
                            step_s=1.0, timeout=60.0)
        except RosTimeout as exc:  # say what the restarted site did
            raise AssertionError(f"{exc}; the site's log:\n{stop_process(site)}") from exc
        time.sleep(1.0)  # a repeat would come now
    finally:
        log = stop_process(site)
    got = [record_from_msg(m) for m in forwarded if m.task_id == task_id]
    assert [r.outcome for r in got] == [Outcome.COMPLETED], (got, log)
    assert "Traceback" not in log, log
