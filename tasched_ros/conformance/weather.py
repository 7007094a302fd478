"""The weather-station conformance rules: what a station publishing ``/<site>/conditions`` owes.

The kit owns ``/clock`` (the station runs with ``use_sim_time:=true``), runs it across
``n_slots`` slots of the run's grid and checks every SiteConditions it hears (docs/interfaces.md,
"Weather"): valid values for this site, at least one report stamped in every slot, and no
report stamped in the future of the clock. Before the clock leaves a slot the kit waits up to
``REPORT_WAIT_S`` wall seconds (repeating the slot's last time) for that slot's report: a station
owes one report a slot, not one within the few milliseconds a fast clock spends in it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from dataclasses import dataclass

from rosgraph_msgs.msg import Clock
from tasched_interfaces.msg import SiteConditions

from tasched_ros.conformance.driver import (
    CLOCK_PAUSE_S,
    CLOCK_REPEAT_S,
    CLOCK_STEP_S,
    SETTLE_S,
    RuleResult,
)
from tasched_ros.core.config import RunConfig
from tasched_ros.ros import names, qos
from tasched_ros.ros.harness import RosHarness
from tasched_ros.ros.timeconv import from_time_msg, to_time_msg
from tasched_ros.ros.validate import conditions_problem

WEATHER_RULES = {
    "conditions_valid": "every SiteConditions names this site, is stamped, and has "
                        "cloud_fraction in [0, 1] and seeing in [0.01, 100] arcsec",
    "once_a_slot": "at least one report stamped in every slot of the clock",
    "not_ahead_of_clock": "no report stamped after the clock's time when it was heard",
}
REPORT_WAIT_S = 6.0  # wall seconds the clock stays in a slot that has no report yet (3 s: a
# fresh-clone CI run on the loaded machine once saw the last slot's report of the mock come later)


@dataclass
class WeatherSession:
    """The kit's side for one station; see the module docstring."""

    ros: RosHarness
    config: RunConfig
    site: str
    n_slots: int = 4
    timeout_s: float = 30.0

    def __post_init__(self) -> None:
        self.heard: list[tuple[float, SiteConditions]] = []  # (clock when heard, message)
        self.reader = self.ros.node.create_subscription(
            SiteConditions, names.site_conditions_topic(self.site),
            lambda m: self.heard.append((self.now, m)), qos.SITE_CONDITIONS_QOS)
        self.clock_pub = self.ros.node.create_publisher(Clock, names.CLOCK_TOPIC,
                                                        qos.CLOCK_QOS)
        self.horizon = self.config.horizon_at(0)
        # a lead-in before the first slot: the station hears the clock before slot 0 begins
        self.now = self.horizon.start - 6 * CLOCK_STEP_S


def run_weather_rules(s: WeatherSession) -> list[RuleResult]:
    """Every weather rule, in order, against the station the session listens to."""
    return [RuleResult(name, bool(ok), detail) for name, ok, detail in _rules(s)]


def wait_for_report(s: WeatherSession, slot: int) -> None:
    """Hold the clock in ``slot`` until a report stamped in it came, at most REPORT_WAIT_S."""
    start = s.horizon.start + slot * s.horizon.slot_s
    deadline = time.monotonic() + REPORT_WAIT_S
    while time.monotonic() < deadline and not any(
            start <= from_time_msg(m.header.stamp) < start + s.horizon.slot_s for _, m in s.heard):
        s.clock_pub.publish(Clock(clock=to_time_msg(s.now)))  # rclpy's /clock is best effort
        time.sleep(CLOCK_REPEAT_S)


def _rules(s: WeatherSession) -> Iterator[tuple[str, bool, str]]:
    s.ros.wait_for(lambda: s.clock_pub.get_subscription_count() >= 1, s.timeout_s,
                   "a /clock subscription (use_sim_time:=true)")
    topic = names.site_conditions_topic(s.site)
    s.ros.wait_for(lambda: s.reader.get_publisher_count() >= 1, s.timeout_s,
                   f"our reader of {topic} matched to a publisher")
    time.sleep(SETTLE_S)  # discovery is two-sided: let the station's writer match our reader
    slot_s = s.horizon.slot_s
    end = s.horizon.start + s.n_slots * slot_s
    while s.now < end:
        step = min(s.now + CLOCK_STEP_S, end)
        slot = math.floor((s.now - s.horizon.start) / slot_s)
        if slot >= 0 and step >= s.horizon.start + (slot + 1) * slot_s:
            wait_for_report(s, slot)
        s.now = step
        s.clock_pub.publish(Clock(clock=to_time_msg(s.now)))
        time.sleep(CLOCK_PAUSE_S)
    time.sleep(SETTLE_S)
    problems = [p for _, m in s.heard if (p := conditions_problem(m, s.site))]
    yield ("conditions_valid", s.heard and not problems,
           f"{len(s.heard)} reports; {problems[0] if problems else 'all valid'}")
    stamps = [from_time_msg(m.header.stamp) for _, m in s.heard]
    covered = {math.floor((t - s.horizon.start) / slot_s) for t in stamps}
    missing = [k for k in range(s.n_slots) if k not in covered]
    yield ("once_a_slot", not missing, f"slots without a report: {missing or 'none'} of "
           f"{s.n_slots}")
    ahead = [(t, at) for (at, _), t in zip(s.heard, stamps) if t > at + CLOCK_STEP_S]
    yield ("not_ahead_of_clock", not ahead,
           f"{len(ahead)} report(s) stamped after the clock" + (f", e.g. {ahead[0]}" if ahead
                                                                 else ""))
