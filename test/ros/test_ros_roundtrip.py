"""Every contract type crosses a process boundary intact (real DDS, localhost only).

The peer is ``tasched-echo`` started through its console script with ``--params-file``.
"""

from __future__ import annotations

import time

import pytest
from rcl_interfaces.srv import GetParameters
from tasched_interfaces import msg as tmsg
from tasched_interfaces import srv as tsrv
from tasched_interfaces.action import ExecuteObservation

from tasched_ros.ros import qos
from tasched_ros.testing.echo import MESSAGE_TYPES, PHASES, snake
from tasched_ros.testing.samples import default_fields, filled

pytestmark = pytest.mark.ros


@pytest.mark.parametrize("msg_type", MESSAGE_TYPES, ids=lambda t: t.__name__)
def test_message_round_trip(ros, echo, msg_type):
    sent = filled(msg_type, seed=7)
    assert default_fields(sent) == []
    token = snake(msg_type.__name__)
    got = ros.collect(msg_type, f"{echo}/out/{token}", qos.latched())
    pub = ros.publisher(msg_type, f"{echo}/in/{token}", qos.reliable_stream(10))
    ros.wait_for(
        lambda: pub.get_subscription_count() and ros.node.count_publishers(f"{echo}/out/{token}"),
        what="echo endpoints",
    )
    # latched out/ may still hold a previous test's message: wait for ours
    pub.publish(sent)
    ros.wait_for(lambda: any(m == sent for m in got), 10.0, f"the echo of {token}")


def test_latched_topic_reaches_late_subscriber(ros, echo):
    plan = filled(tmsg.SitePlan, seed=11)
    pub = ros.publisher(tmsg.SitePlan, f"{echo}/in/site_plan", qos.reliable_stream(10))
    first = ros.collect(tmsg.SitePlan, f"{echo}/out/site_plan", qos.SITE_PLAN_QOS)
    ros.wait_for(lambda: ros.node.count_publishers(f"{echo}/out/site_plan"), what="echo out")
    pub.publish(plan)
    ros.wait_for(lambda: plan in first, what="the echoed plan")
    # a subscriber created afterwards still gets it (transient_local, depth 1) ...
    late = ros.collect(tmsg.SitePlan, f"{echo}/out/site_plan", qos.SITE_PLAN_QOS)
    ros.wait_for(lambda: late, what="the latched plan on a late subscriber")
    assert late[-1] == plan
    # ... and a volatile late subscriber does not
    volatile = ros.collect(tmsg.SitePlan, f"{echo}/out/site_plan", qos.reliable_stream(10))
    ros.wait_for(lambda: ros.node.count_subscribers(f"{echo}/out/site_plan") >= 3, what="subs")
    time.sleep(0.5)
    assert volatile == []


def test_submit_target_service(ros, echo):
    request = filled(tsrv.SubmitTarget.Request, seed=3)
    response = ros.call(tsrv.SubmitTarget, f"{echo}/srv/submit_target", request)
    assert response.accepted
    assert response.reason == repr(request)  # every request field arrived intact
    assert response.target_id == request.target_id + "-echo"


def test_replan_service(ros, echo):
    request = filled(tsrv.Replan.Request, seed=4)
    response = ros.call(tsrv.Replan, f"{echo}/srv/replan", request)
    assert response.accepted
    assert response.reason == repr(request)
    assert response.plan_id == f"echo-{request.start.sec}-1"


def test_set_telescope_state_service(ros, echo):
    request = tsrv.SetTelescopeState.Request(
        site="site_a",
        telescope="tel_1",
        state=tsrv.SetTelescopeState.Request.OFFLINE,
        reason="maintenance",
    )
    first = ros.call(tsrv.SetTelescopeState, f"{echo}/srv/set_telescope_state", request)
    assert first.success and first.reason == repr(request)
    request.state = tsrv.SetTelescopeState.Request.IDLE
    second = ros.call(tsrv.SetTelescopeState, f"{echo}/srv/set_telescope_state", request)
    assert second.previous_state == tmsg.TelescopeStatus.OFFLINE


def test_get_site_plan_service_returns_full_plan(ros, echo):
    plan = filled(tmsg.SitePlan, seed=5)
    pub = ros.publisher(tmsg.SitePlan, f"{echo}/in/site_plan", qos.reliable_stream(10))
    got = ros.collect(tmsg.SitePlan, f"{echo}/out/site_plan", qos.SITE_PLAN_QOS)
    ros.wait_for(lambda: ros.node.count_publishers(f"{echo}/out/site_plan"), what="echo out")
    pub.publish(plan)
    ros.wait_for(lambda: plan in got, what="the echoed plan")
    found = ros.call(
        tsrv.GetSitePlan, f"{echo}/srv/get_site_plan", tsrv.GetSitePlan.Request(site=plan.site)
    )
    assert found.found and found.plan == plan
    missing = ros.call(
        tsrv.GetSitePlan, f"{echo}/srv/get_site_plan", tsrv.GetSitePlan.Request(site="nowhere")
    )
    assert not missing.found and missing.plan == tmsg.SitePlan()


def test_execute_observation_action_with_feedback(ros, echo):
    task = filled(tmsg.ObservationTask, seed=9)
    result, feedback = ros.run_action(
        ExecuteObservation, f"{echo}/execute_observation", ExecuteObservation.Goal(task=task)
    )
    assert [(f.phase, f.state, f.progress) for f in feedback] == [tuple(p) for p in PHASES]
    r = result.result
    assert r.outcome == tmsg.ObservationResult.COMPLETED
    assert (r.task_id, r.block_id, r.field_id, r.site, r.telescope) == (
        task.task_id,
        task.block_id,
        task.field.id,
        task.site,
        task.telescope,
    )
    assert r.start == task.start and r.end == task.end
    # values from the params file given on the echo's command line
    assert r.airmass == 1.375 and r.seeing_arcsec == 0.875
    assert r.quality_ok and r.reason == f"echo of {task.task_id}"


def test_params_file_applied(ros, echo):
    response = ros.call(
        GetParameters,
        f"{echo}/tasched_echo/get_parameters",
        GetParameters.Request(names=["depth", "label", "phase_s"]),
    )
    depth, label, phase_s = response.values
    assert (depth.integer_value, label.string_value, phase_s.double_value) == (
        37,
        "from the params file",
        0.01,
    )
