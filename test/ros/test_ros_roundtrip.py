"""Every contract type crosses a process boundary intact (real DDS, localhost only).

The peer is the echo stub (``tasched_ros.testing.echo``) started with ``--params-file``; the
services and the action are tested against the real nodes in ``test/nodes``.
"""

from __future__ import annotations

import time

import pytest
from tasched_interfaces import msg as tmsg

from tasched_ros.ros import qos
from tasched_ros.testing.echo import MESSAGE_TYPES, snake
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
    # ... and a volatile late subscriber does not (the probe is the module's: count from here)
    subs = ros.node.count_subscribers(f"{echo}/out/site_plan")
    volatile = ros.collect(tmsg.SitePlan, f"{echo}/out/site_plan", qos.reliable_stream(10))
    ros.wait_for(lambda: ros.node.count_subscribers(f"{echo}/out/site_plan") > subs,
                 what="the volatile subscription")
    time.sleep(0.5)
    assert volatile == []

