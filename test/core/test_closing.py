"""When the global level closes a horizon: final reports of the current plan, quiet, timeouts."""

import math

import pytest

from tasched_ros.core.errors import InputError
from tasched_ros.core.loop.closing import Closing, ClosingRule, report_is_final
from tasched_ros.core.model import Horizon

H = Horizon(0.0, 3600.0, 300.0, 1800.0)
SITES = ("a", "b")
FINAL = H.end
RULE = ClosingRule(settle_s=0.5, report_timeout_s=1800.0, report_wall_timeout_s=120.0)


def decide(reports, *, now=FINAL, waited=0.0, quiet=10.0, plan_id="p", unstored=None):
    return RULE.decide(H, plan_id, SITES, reports, now=now, waited_wall_s=waited,
                       quiet_wall_s=quiet, unstored=unstored)


def test_a_report_is_final_from_the_horizon_end_on():
    """Not a slot later: the next horizon starts at the end, where the clock holds for its
    plan, and that plan waits for this horizon's close."""
    assert not report_is_final(H.end - 1e-3, H)
    assert report_is_final(H.end, H) and report_is_final(H.end + H.slot_s, H)


def test_closes_once_every_site_sent_its_final_report_and_results_stopped():
    both = {"a": ("p", FINAL), "b": ("p", FINAL + 60.0)}
    assert decide(both) == Closing() and not decide(both).timed_out
    assert decide(both, quiet=0.1) is None  # results still arriving


def test_waits_for_a_report_that_is_not_final_or_of_an_older_plan():
    assert decide({"a": ("p", FINAL), "b": ("p", H.end - 60.0)}) is None
    assert decide({"a": ("p", FINAL), "b": ("p-old", FINAL)}) is None  # before a replan
    assert decide({"a": ("p", FINAL)}) is None


def test_waits_for_the_results_a_final_report_counts_then_names_the_site_on_timeout():
    """A restarted scheduler hears the latched final reports before the re-sent results."""
    both = {"a": ("p", FINAL), "b": ("p", FINAL)}
    assert decide(both, unstored={"a": 0, "b": 3}) is None
    assert decide(both, unstored={"a": 0, "b": 0}) == Closing()
    assert decide(both, waited=121.0, unstored={"b": 3}) == Closing(("b",))


def test_never_closes_before_the_horizon_end():
    both = {"a": ("p", FINAL), "b": ("p", FINAL)}
    assert decide(both, now=H.end - 1.0, waited=1e6) is None


def test_gives_up_on_a_silent_site_after_either_timeout_and_names_it():
    only_a = {"a": ("p", FINAL)}
    assert decide(only_a, now=H.end + 1799.0, waited=119.0) is None
    late = decide(only_a, now=H.end + 1800.0, waited=0.0)
    assert late == Closing(("b",)) and late.timed_out
    assert decide(only_a, now=H.end, waited=120.5) == Closing(("b",))  # sim clock held
    assert decide({}, now=H.end, waited=121.0).missing == SITES


@pytest.mark.parametrize("name", ["settle_s", "report_timeout_s", "report_wall_timeout_s"])
@pytest.mark.parametrize("value", [-1.0, math.nan])
def test_refuses_a_negative_or_nan_wait(name, value):
    with pytest.raises(InputError, match=f"closing.{name}: must be >= 0 seconds"):
        ClosingRule(**{name: value})
