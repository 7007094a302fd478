"""Malformed messages at running node processes: refused, counted, never stored, never fatal.

A ``tasched-site`` process (site scheduler + two mock drivers) and a
``tasched-global-scheduler`` process with a ledger file run on the test's domain; the probe
drives /clock, lets the real plan and queues go out, then publishes every kind of bad message
the issue found (outcome=9, unknown task, site "mars", empty task id, end before start, an
empty filter, another site's plan, stale revisions, impossible states and weather). Each node
must still be alive and answering, count exactly those refusals in /diagnostics
(``rejected_messages``), forward and store none of them -- and still store a good result.
"""

from __future__ import annotations

import contextlib
import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nodegraph import OVERRIDES
from rosgraph_msgs.msg import Clock
from tasched_interfaces.msg import (
    ObservationResult,
    SiteConditions,
    SitePlan,
    TelescopeQueue,
    TelescopeStatus,
)
from tasched_interfaces.srv import GetSitePlan, SubmitTarget

from tasched_ros.core.config import load_run_config
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.ros import names, qos
from tasched_ros.ros.harness import (
    RosHarness,
    RosTimeout,
    console_script,
    start_process,
    stop_process,
)
from tasched_ros.ros.timeconv import to_time_msg

pytestmark = pytest.mark.ros

CONFIG = load_run_config(None, OVERRIDES)
H = CONFIG.horizon_at(0)
SITE = CONFIG.sites()[0].name
T1, T2 = (t.name for t in CONFIG.sites()[0].telescopes)
PARAMS = ["-p", "use_sim_time:=true", "-p", f"overrides:={OVERRIDES!r}"]


def result_of(task, **change) -> ObservationResult:
    """A plausible COMPLETED result of a queued task, with ``change`` applied."""
    msg = ObservationResult(
        task_id=task.task_id,
        block_id=task.block_id,
        field_id=task.field.id,
        site=task.site,
        telescope=task.telescope,
        start=task.start,
        end=task.end,
        outcome=ObservationResult.COMPLETED,
        airmass=1.2,
        seeing_arcsec=1.0,
        sky_brightness_mag_arcsec2=math.nan,
        limiting_mag_5sigma=math.nan,
        quality_ok=True,
    )
    for key, value in change.items():
        setattr(msg, key, value)
    msg.header.stamp = to_time_msg(H.start)
    return msg


def bad_results(task) -> list[ObservationResult]:
    """The malformed results of the issue; the site and the global must refuse each."""
    return [
        result_of(task, task_id="bad-outcome", outcome=9),
        result_of(task, task_id="bad-site", site="mars"),
        result_of(task, task_id=""),
        result_of(task, task_id="bad-window", start=task.end, end=task.start),
        result_of(task, task_id="bad-telescope", telescope="t9"),
    ]


def diagnostic(diagnostics: list, node: str, key: str) -> str:
    """The latest value of ``key`` a node published on /diagnostics ('' if none yet)."""
    for array in reversed(diagnostics):
        for status in array.status:
            if status.name == node:
                return next((kv.value for kv in status.values if kv.key == key), "")
    return ""


def rejected(diagnostics: list, node: str) -> int:
    """The node's latest ``rejected_messages`` (-1 before its first diagnostics)."""
    return int(diagnostic(diagnostics, node, "rejected_messages") or -1)


def test_bad_messages_are_refused_counted_and_survived(ros_domain_id, tmp_path):
    ledger_path = tmp_path / "ledger.sqlite"
    site_cmd = [console_script("tasched-site"), "--ros-args", *PARAMS, "-p", f"site:={SITE}"]
    global_cmd = [console_script("tasched-global-scheduler"), "--ros-args", *PARAMS,
                  "-p", f"ledger_path:={ledger_path}"]
    procs = [start_process(site_cmd, ros_domain_id), start_process(global_cmd, ros_domain_id)]
    try:
        with RosHarness("bad_message_probe", domain_id=ros_domain_id) as ros:
            diags = ros.collect(DiagnosticArray, names.DIAGNOSTICS_TOPIC, qos.DIAGNOSTICS_QOS)
            queues = ros.collect(TelescopeQueue, names.queue_topic(SITE, T1),
                                 qos.TELESCOPE_QUEUE_QOS)
            forwarded = ros.collect(ObservationResult, names.OBSERVATION_RESULTS_TOPIC,
                                    qos.OBSERVATION_RESULTS_QOS)
            statuses = ros.collect(TelescopeStatus, names.status_topic(SITE, T1),
                                   qos.TELESCOPE_STATUS_QOS)
            clock = ros.node.create_publisher(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)

            def tick() -> bool:
                clock.publish(Clock(clock=to_time_msg(H.start)))
                return bool(queues and queues[-1].tasks)

            ros.wait_for(tick, 120, "the plan and a queue for t1 from the started processes")
            held = queues[-1]
            task = next(t for t in held.tasks if not t.reserve)
            ros.wait_for(lambda: rejected(diags, "/global_scheduler") == 0, 10, "diagnostics")

            # at the site scheduler: results, a status, a plan for another site, weather
            site_results = ros.publisher(ObservationResult, names.result_topic(SITE, T1),
                                         qos.TELESCOPE_RESULT_QOS)
            for msg in [*bad_results(task), result_of(task, task_id="never-queued")]:
                site_results.publish(msg)
            status = TelescopeStatus(site=SITE, telescope=T1, state=42)
            status.header.stamp = to_time_msg(H.start)
            ros.publisher(TelescopeStatus, names.status_topic(SITE, T1),
                          qos.TELESCOPE_STATUS_QOS).publish(status)
            plan = SitePlan(site="mars", plan_id="alien", horizon_start=to_time_msg(H.start),
                            horizon_end=to_time_msg(H.end), slot_s=H.slot_s, block_s=H.block_s)
            ros.publisher(SitePlan, names.site_plan_topic(SITE), qos.SITE_PLAN_QOS).publish(plan)
            weather = SiteConditions(site=SITE, dome_open=True, cloud_fraction=2.0,
                                     seeing_arcsec=1.0)
            weather.header.stamp = to_time_msg(H.start)
            ros.publisher(SiteConditions, names.site_conditions_topic(SITE),
                          qos.SITE_CONDITIONS_QOS, wait_subscribers=3).publish(weather)

            # at the driver: an empty filter, a repeat of the held revision, an older epoch
            empty_filter = TelescopeQueue(site=SITE, telescope=T1, plan_id=held.plan_id,
                                          epoch=held.epoch, revision=held.revision + 1,
                                          tasks=[*held.tasks])
            empty_filter.tasks[0].filter = ""
            repeat = TelescopeQueue(site=SITE, telescope=T1, plan_id=held.plan_id,
                                    epoch=held.epoch, revision=held.revision, tasks=[])
            older = TelescopeQueue(site=SITE, telescope=T1, plan_id=held.plan_id,
                                   epoch=held.epoch - 1, revision=99, tasks=[])
            queue_pub = ros.publisher(TelescopeQueue, names.queue_topic(SITE, T1),
                                      qos.TELESCOPE_QUEUE_QOS, wait_subscribers=2)  # + probe
            driver = f"/{SITE}/{T1}/telescope_driver"
            for k, msg in enumerate((empty_filter, repeat, older)):  # depth 1: one at a time
                queue_pub.publish(msg)
                ros.wait_for(lambda k=k: f"queue:{k + 1}" in diagnostic(
                    diags, driver, "rejected_by_topic"), 10, f"queue refusal {k + 1}")

            # at the global scheduler, directly on /observation_results
            global_results = ros.publisher(ObservationResult, names.OBSERVATION_RESULTS_TOPIC,
                                           qos.OBSERVATION_RESULTS_KEPT_QOS,  # as a site
                                           wait_subscribers=2)
            direct = [*bad_results(task), result_of(task, task_id="x", block_id="no-block"),
                      result_of(task, task_id="y", field_id=10**9)]
            for msg in direct:
                global_results.publish(msg)

            want = {f"/{SITE}/site_scheduler": 9, f"/{SITE}/{T1}/telescope_driver": 4,
                    f"/{SITE}/{T2}/telescope_driver": 1, "/global_scheduler": 7}

            def counted() -> bool:
                tick()
                return {n: rejected(diags, n) for n in want} == want

            with contextlib.suppress(RosTimeout):
                ros.wait_for(counted, 30, f"rejection counts {want}")
            assert {n: rejected(diags, n) for n in want} == want, {
                n: diagnostic(diags, n, "rejected_by_topic") for n in want}
            assert [p.poll() for p in procs] == [None, None], "a node process died"
            # the probe hears what it published itself; the site forwarded nothing
            assert [m.task_id for m in forwarded] == [m.task_id for m in direct]
            mine = [s for s in statuses if s.sequence > 0]  # the driver's, not the probe's
            assert (mine[-1].queue_epoch, mine[-1].queue_revision) == (held.epoch, held.revision)

            site_results.publish(result_of(task))
            ros.wait_for(lambda: len(forwarded) > len(direct), 10, "the good result forwarded")
            assert forwarded[-1].task_id == task.task_id
            answer = ros.call(GetSitePlan, names.get_site_plan_service(SITE),
                              GetSitePlan.Request(site=SITE))
            assert answer.found and answer.plan.plan_id == held.plan_id
            refused = ros.call(SubmitTarget, names.SUBMIT_TARGET_SERVICE,
                               SubmitTarget.Request(name=""))
            assert not refused.accepted and "name" in refused.reason
            assert {n: rejected(diags, n) for n in want} == want  # the good result was not counted
    finally:
        logs = [stop_process(p) for p in procs]
    assert "Traceback" not in "".join(logs), logs
    with Ledger(ledger_path, read_only=True) as ledger:
        stored = set(ledger.observations().task_id.tolist())
    assert task.task_id in stored
    assert not stored & {"bad-outcome", "bad-site", "", "bad-window", "bad-telescope",
                         "never-queued", "x", "y"}
