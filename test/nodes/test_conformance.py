"""The conformance kit against driver and weather processes: the mocks pass every rule, a
broken one fails exactly the rules it breaks.

The four checks run side by side, each on a ROS domain of its own (each kit owns its /clock):
a kit spends its time waiting on its process -- a status, a slot's report, a rule's timeout --,
so together they take about as long as the longest, not the sum (65 s one after another).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from functools import partial

import pytest
from nodegraph import OVERRIDES

from tasched_ros.conformance.driver import RULES, DriverSession, RuleResult, run_driver_rules
from tasched_ros.conformance.scene import find_scene
from tasched_ros.conformance.weather import WEATHER_RULES, WeatherSession, run_weather_rules
from tasched_ros.core.config import load_run_config
from tasched_ros.ros.harness import RosHarness, console_script, start_process, stop_process

pytestmark = pytest.mark.ros

CONFIG = load_run_config(None, OVERRIDES)
SITE, TEL = "subaru", "t1"
# A status every second, not every 10 (the default, and the most the parameter allows: the
# driver tests refuse more), so `status_periodic` waits a second, not up to 10.
ROS_ARGS = ["--ros-args", "-r", f"__ns:=/{SITE}/{TEL}", "-p", f"site:={SITE}",
            "-p", f"telescope:={TEL}", "-p", "use_sim_time:=true",
            "-p", f"overrides:={OVERRIDES!r}", "-p", "status_period_s:=1.0"]
STATIONS = ("tasched_ros.nodes.weather", "tasched_ros.testing.broken_weather")


def driver_verdicts(cmd: list[str], domain_id: int, action: bool,
                    timeout_s: float = 30.0) -> dict[str, RuleResult]:
    driver = start_process(cmd, domain_id)
    try:
        with RosHarness("conformance_test", domain_id=domain_id) as ros:
            session = DriverSession(ros, find_scene(CONFIG, SITE, TEL), timeout_s=timeout_s)
            results = run_driver_rules(session, action=action)
        assert driver.poll() is None, "the driver process died"
    finally:
        log = stop_process(driver)
    assert "Traceback" not in log, log
    return {r.rule: r for r in results}


def weather_verdicts(module: str, domain_id: int) -> list[RuleResult]:
    cmd = [sys.executable, "-m", module, "--ros-args", "-p", "use_sim_time:=true",
           "-p", f"overrides:={OVERRIDES!r}", "-p", f"sites:=[{SITE}]"]
    station = start_process(cmd, domain_id)
    try:
        with RosHarness("weather_conformance_test", domain_id=domain_id) as ros:
            results = run_weather_rules(WeatherSession(ros, CONFIG, SITE))
    finally:
        log = stop_process(station)
    assert "Traceback" not in log, log
    return results


@pytest.fixture(scope="module")
def checks(ros_domain_id: int, claim_ros_domain: Callable[[], int]) -> dict[str, Future]:
    """Every check of the module, started at once: name -> the future of its verdicts."""
    jobs: dict[str, Callable[[int], object]] = {
        "mock": partial(driver_verdicts, [console_script("tasched-telescope-driver"), *ROS_ARGS],
                        action=True),
        # Each rule it breaks waits for what never comes: a shorter wait than the kit's default
        # (the rules it keeps answer within a second or two).
        "broken": partial(driver_verdicts,
                          [sys.executable, "-m", "tasched_ros.testing.broken_driver", *ROS_ARGS],
                          action=False, timeout_s=10.0),
        **{module: partial(weather_verdicts, module) for module in STATIONS},
    }
    domains = [ros_domain_id, *(claim_ros_domain() for _ in range(len(jobs) - 1))]
    with ThreadPoolExecutor(len(jobs), thread_name_prefix="conformance") as pool:
        return {name: pool.submit(job, domain)
                for (name, job), domain in zip(jobs.items(), domains)}


def test_the_mock_driver_passes_every_rule(checks):
    got = checks["mock"].result()
    assert list(got) == list(RULES)
    failed = [r.line() for r in got.values() if not r.passed]
    assert not failed, failed


def test_a_broken_driver_fails_the_rules_it_breaks(checks):
    got = checks["broken"].result()
    failed = {name for name, r in got.items() if not r.passed}
    assert failed == {"new_epoch_taken", "finished_not_repeated"}, [
        r.line() for r in got.values()]


@pytest.mark.parametrize(("module", "failing"), [
    (STATIONS[0], set()),
    (STATIONS[1], {"once_a_slot"}),
])
def test_weather_stations(checks, module, failing):
    results = checks[module].result()
    assert [r.rule for r in results] == list(WEATHER_RULES)
    assert {r.rule for r in results if not r.passed} == failing, [r.line() for r in results]
