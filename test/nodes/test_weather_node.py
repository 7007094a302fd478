"""The weather node's reports: a reader that joins late still hears the slots it missed.

Conditions are volatile; a site process or driver that matched the topic just after the clock
reached a horizon start missed the slot's report: a site scheduler left the clock, holding at a
dome closing there, waiting its full report timeout (20 s of a weather night), a driver judged
its first visits under the default sky.
"""

from __future__ import annotations

import time

from nodegraph import HORIZON, SITE, node_params
from tasched_interfaces.msg import SiteConditions

from tasched_ros.nodes.weather import HELD_REPEAT_S, Weather
from tasched_ros.ros import names, qos
from tasched_ros.ros.timeconv import from_time_msg


def stamps(reports: list[SiteConditions]) -> list[float]:
    return [from_time_msg(m.header.stamp) - HORIZON.start for m in reports]


def test_a_late_reader_gets_the_slots_it_missed_a_held_clock_repeats_a_moving_one_not(graph):
    weather = graph.add(Weather, parameter_overrides=node_params())
    topic = names.site_conditions_topic(SITE.name)
    early = graph.ros.collect(SiteConditions, topic, qos.SITE_CONDITIONS_QOS)
    graph.ros.wait_for(lambda: graph.clock_pub.get_subscription_count() >= 1, 10.0,
                       "the weather's /clock subscription")
    graph.ros.wait_for(lambda: weather.pubs[SITE.name].get_subscription_count() >= 1, 10.0,
                       "the early reader matched")
    time.sleep(0.5)  # and the match's event handled (nothing to send again yet)
    slot = HORIZON.slot_s
    for t in (10.0, slot + 10.0, 2 * slot + 10.0):  # the clock moves through three slots
        graph.set_time(HORIZON.start + t)
        graph.ros.wait_for(lambda t=t: stamps(early)[-1:] == [t // slot * slot], 10.0,
                           f"the report of {t // slot * slot:.0f} s")
    assert stamps(early) == [0.0, slot, 2 * slot]
    late = graph.ros.collect(SiteConditions, topic, qos.SITE_CONDITIONS_QOS)
    graph.ros.wait_for(lambda: len(late) >= 3, 10.0, "the slots again, for the late reader")
    assert stamps(late)[:3] == [0.0, slot, 2 * slot]
    assert [m.dome_open for m in late[:3]] == [m.dome_open for m in early[:3]]
    # ROS time held: the slot's report once a wall second (the station's sign of life)
    held = len(early)
    graph.ros.wait_for(lambda: len(early) > held, 4.0 * HELD_REPEAT_S, "a repeat, held")
    assert stamps(early)[held:] == [2 * slot]
    # ROS time moving inside the slot: nothing more until the next slot
    time.sleep(0.2)
    moving = len(early)
    end = time.monotonic() + 2.5 * HELD_REPEAT_S  # two looks at least
    t = 2 * slot + 10.0
    while time.monotonic() < end:
        t += 0.1
        graph.set_time(HORIZON.start + t)
        pause = time.monotonic() + 0.1
        graph.ros.wait_for(lambda p=pause: time.monotonic() >= p, 1.0, "a tenth of a second")
    assert stamps(early)[moving:] == []


def test_a_clock_step_across_a_horizon_s_end_publishes_that_horizon_s_last_slot(graph):
    """A 5000x clock step (500 s) jumps slots, at a horizon's end too: the last slot of the
    horizon was never reported, so the drivers judged its visits under the slot before's sky
    (a 20-site weather night differed from offline in one visit's seeing)."""
    graph.add(Weather, parameter_overrides=node_params())
    reports = graph.ros.collect(SiteConditions, names.site_conditions_topic(SITE.name),
                                qos.SITE_CONDITIONS_QOS)
    graph.ros.wait_for(lambda: graph.clock_pub.get_subscription_count() >= 1, 10.0,
                       "the weather's /clock subscription")
    slot, last = HORIZON.slot_s, HORIZON.n_slots - 1
    graph.set_time(HORIZON.start + (last - 1) * slot + 10.0)  # the horizon's last slot but one
    graph.ros.wait_for(lambda: reports, 10.0, "the first report")
    first = len(reports)
    graph.set_time(HORIZON.end + 10.0)  # one step over the last slot, into the next horizon
    graph.ros.wait_for(lambda: stamps(reports)[-1:] == [HORIZON.duration_s], 10.0,
                       "the next horizon's first slot")
    assert stamps(reports)[first:] == [last * slot, HORIZON.duration_s]
