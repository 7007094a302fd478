"""The weather node's reports while the sim clock holds: a late subscriber still hears the slot.

Conditions are volatile; a site process that subscribed just after the clock reached a horizon
start missed the slot's report, and the clock, holding at a dome closing there until the site
took it in, waited its full report timeout (20 s of a weather night).
"""

from __future__ import annotations

import time

from nodegraph import HORIZON, SITE, node_params
from tasched_interfaces.msg import SiteConditions

from tasched_ros.nodes.weather import HELD_REPEAT_S, Weather
from tasched_ros.ros import names, qos
from tasched_ros.ros.timeconv import from_time_msg


def test_a_held_clock_repeats_the_slot_for_a_late_subscriber_and_a_moving_one_does_not(graph):
    graph.add(Weather, parameter_overrides=node_params())
    topic = names.site_conditions_topic(SITE.name)
    early = graph.ros.collect(SiteConditions, topic, qos.SITE_CONDITIONS_QOS)
    graph.ros.wait_for(lambda: graph.clock_pub.get_subscription_count() >= 1, 10.0,
                       "the weather's /clock subscription")
    t = HORIZON.start + 10.0
    graph.set_time(t)  # and no further: held
    graph.ros.wait_for(lambda: early, 10.0, "the slot's report")
    late = graph.ros.collect(SiteConditions, topic, qos.SITE_CONDITIONS_QOS)
    graph.ros.wait_for(lambda: late, 4.0 * HELD_REPEAT_S, "the slot's report again, held")
    assert from_time_msg(late[0].header.stamp) == from_time_msg(early[0].header.stamp)
    assert late[0].dome_open == early[0].dome_open
    # ROS time moving inside the slot (a clock at 1x): one report a slot, no repeats
    moving = graph.ros.collect(SiteConditions, topic, qos.SITE_CONDITIONS_QOS)
    end = time.monotonic() + 2.5 * HELD_REPEAT_S  # two looks at least
    while time.monotonic() < end:
        t += 0.1
        graph.set_time(t)
        pause = time.monotonic() + 0.1
        graph.ros.wait_for(lambda p=pause: time.monotonic() >= p, 1.0, "a tenth of a second")
    assert moving == [], [from_time_msg(m.header.stamp) for m in moving]
