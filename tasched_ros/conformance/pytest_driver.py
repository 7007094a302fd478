"""The conformance kit as a pytest module, for an observatory's own CI: one test per rule.

::

    export ROS_DOMAIN_ID=42 TASCHED_CONFORMANCE_SITE=subaru TASCHED_CONFORMANCE_TELESCOPE=t1
    export TASCHED_CONFORMANCE_SET="inputs.site_set=n2;horizon.hours=3"   # optional overrides
    pytest --pyargs tasched_ros.conformance.pytest_driver

(``TASCHED_CONFORMANCE_CONFIG`` names a run config file, ``TASCHED_CONFORMANCE_NO_ACTION=1``
skips the optional action rule.) The driver must be running, as for ``tasched-conformance``.
The rules run once, in order, for the whole module; each test reports one rule's verdict.
"""

from __future__ import annotations

import os

import pytest

from tasched_ros.conformance.driver import RULES, DriverSession, RuleResult, run_driver_rules
from tasched_ros.conformance.scene import find_scene
from tasched_ros.core.config import load_run_config
from tasched_ros.ros.harness import RosHarness

PREFIX = "TASCHED_CONFORMANCE_"


@pytest.fixture(scope="module")
def verdicts() -> dict[str, RuleResult]:
    site, tel = os.environ.get(PREFIX + "SITE"), os.environ.get(PREFIX + "TELESCOPE")
    if not site or not tel:
        pytest.fail(f"set {PREFIX}SITE and {PREFIX}TELESCOPE to the driver under test")
    overrides = [o for o in os.environ.get(PREFIX + "SET", "").split(";") if o]
    config = load_run_config(os.environ.get(PREFIX + "CONFIG") or None, overrides)
    with RosHarness("tasched_conformance") as ros:
        session = DriverSession(ros, find_scene(config, site, tel))
        action = os.environ.get(PREFIX + "NO_ACTION") != "1"
        return {r.rule: r for r in run_driver_rules(session, action=action)}


@pytest.mark.parametrize("rule", list(RULES))
def test_rule(verdicts: dict[str, RuleResult], rule: str) -> None:
    if rule not in verdicts:
        pytest.skip(f"{rule} not run")
    assert verdicts[rule].passed, verdicts[rule].line()
