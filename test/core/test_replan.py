"""What a replan covers: the rest of the horizon on its block grid, the telescopes in service."""

from dataclasses import replace

import numpy as np
import pytest

from tasched_ros.core.config import load_run_config
from tasched_ros.core.errors import InputError
from tasched_ros.core.loop.replan import (
    ReplanWatch,
    first_plan_id,
    in_force_until,
    replan_capacity,
    replan_horizon,
    replan_id,
    replan_number,
    superseded,
    take_over_instant,
)
from tasched_ros.core.model import Horizon, Site, Telescope
from tasched_ros.core.planning.replan_config import ReplanConfig

H = Horizon(1000.0, 4 * 1800.0, 300.0, 1800.0)


def test_starts_at_the_next_block_boundary_and_keeps_the_grid():
    sub = replan_horizon(H, H.start + 1.0)
    assert (sub.start, sub.end, sub.slot_s, sub.block_s) == (H.start + 1800.0, H.end, 300.0,
                                                             1800.0)
    assert sub.n_blocks == 3
    assert replan_horizon(H, H.start + 1800.0).start == H.start + 1800.0  # on a boundary


def test_a_time_before_the_horizon_replans_all_of_it():
    sub = replan_horizon(H, H.start - 5000.0)
    assert (sub.start, sub.duration_s) == (H.start, H.duration_s)


def test_nothing_is_left_in_the_last_block_or_after_the_end():
    assert replan_horizon(H, H.end - 1.0) is None
    assert replan_horizon(H, H.end + 3600.0) is None


def test_a_plan_heard_late_takes_over_at_its_start_within_a_block_else_at_the_next_boundary():
    """Within its first block it applies from its start (what began since never ran); later
    from the next block boundary, where the held plan's survey visits end -- never mid-block."""
    sub = replan_horizon(H, H.start + 1.0)  # from H.start + 1800
    assert take_over_instant(sub, sub.start - 600.0) == sub.start  # early: waits for its start
    assert take_over_instant(sub, sub.start + 1799.0) == sub.start
    assert take_over_instant(sub, sub.start + 1800.0) == sub.start + 1800.0  # on a boundary
    assert take_over_instant(sub, sub.start + 2000.0) == sub.start + 3600.0
    assert take_over_instant(sub, H.end - 1.0) == H.end  # the last block: the held plan ends it
    assert take_over_instant(sub, H.end + 99.0) == H.end


def test_capacity_is_the_telescopes_in_service_every_one_where_unknown():
    sites = [Site(name, name, 0.0, 0.0, 0.0, tuple(Telescope(f"t{k}") for k in range(n)))
             for name, n in (("a", 2), ("b", 3))]
    sub = replan_horizon(H, H.start + 1.0)
    capacity = replan_capacity(sites, {"a": 1}, sub)
    assert capacity.dtype == np.int64 and capacity.shape == (2, 3)
    assert capacity.tolist() == [[1, 1, 1], [3, 3, 3]]


# -- plan ids ---------------------------------------------------------------------------------

def test_plans_of_a_horizon_are_ordered_by_their_replan_number():
    assert replan_id("plan-x", 3) == "plan-x-replan3"
    ids = ("plan-x", "plan-x-replan1", "plan-x-replan12")
    assert [replan_number(p) for p in ids] == [0, 1, 12]
    assert first_plan_id("plan-x-replan12") == first_plan_id("plan-x") == "plan-x"
    assert superseded("plan-x", "plan-x-replan1")
    assert superseded("plan-x-replan9", "plan-x-replan10")  # by number, not by text
    assert not superseded("plan-x-replan2", "plan-x-replan1")
    assert not superseded("plan-y", "plan-x-replan1")  # the next horizon's plan is new
    assert not superseded("plan-x", "")


# -- the triggers -----------------------------------------------------------------------------

SITES = [Site(name, name, 0.0, 0.0, 0.0, tuple(Telescope(f"t{k}") for k in range(2)))
         for name in ("a", "b", "c")]
ON = ReplanConfig(enabled=True, closed_after_s=3600.0, out_of_service_after_s=1800.0,
                  min_interval_s=1200.0)


def watching(t0: float = 0.0) -> ReplanWatch:
    watch = ReplanWatch(SITES)
    watch.planned({}, t0)  # the horizon's first plan: every telescope
    for s in SITES:
        watch.report(s.name, ["t0", "t1"], t0)
    return watch


def test_a_site_closed_longer_than_the_limit_triggers_once_and_its_return_again():
    watch = watching()
    watch.report("a", [], 100.0)  # dome shut
    assert watch.due(100.0 + 3599.0, ON) is None  # all down, not for long: no telescope "out"
    trigger = watch.due(100.0 + 3600.0, ON)
    assert trigger.in_service == {"a": 0, "b": 2, "c": 2}
    assert trigger.reason == "automatic: a closed for 60 min (forecast open)"
    watch.planned(trigger.in_service, 3700.0)
    assert watch.due(3700.0 + 5000.0, ON) is None  # nothing changed since that plan
    watch.report("a", ["t0", "t1"], 9000.0)
    assert watch.due(3700.0 + 1199.0, ON) is None  # rate limit: min_interval_s after the plan
    back = watch.due(9000.0, ON)
    assert back.in_service == {"a": 2, "b": 2, "c": 2} and "a back (2 of 2" in back.reason
    assert watch.due(9000.0, replace(ON, on_return=False)) is None


def test_a_telescope_out_a_silent_site_and_the_switches():
    watch = watching()
    watch.report("b", ["t0"], 50.0)  # t1 FAULT/OFFLINE
    assert watch.due(50.0 + 1799.0, ON) is None
    trigger = watch.due(50.0 + 1800.0, ON, silent={"c"})
    assert trigger.in_service == {"a": 2, "b": 1, "c": 0}
    assert trigger.reasons == ("b/t1 out for 30 min", "c silent")
    assert watch.due(50.0 + 1800.0, replace(ON, on_silent=False), silent={"c"}).in_service == {
        "a": 2, "b": 1, "c": 2}
    assert watch.due(1e6, replace(ON, enabled=False), silent={"c"}) is None
    watch.report("b", ["t0", "t1"], 60.0)  # back before the limit: nothing to do
    assert watch.due(1e6, ON) is None


def test_the_replan_section_refuses_bad_values_by_name():
    with pytest.raises(InputError, match="min_interval_s"):
        load_run_config(None, ["replan.min_interval_s=-1"])
    assert load_run_config(None, ["replan.enabled=true"]).replan.enabled
    assert not load_run_config(None).replan.enabled  # off by default: offline == graph


def test_a_closure_the_forecast_foresaw_does_not_count():
    """The plan was made with the forecast: only the closed time it had open counts."""
    day = Horizon(0.0, 6 * 3600.0, 300.0, 1800.0)
    open_slots = np.ones((len(SITES), day.n_slots), bool)
    open_slots[0, :24] = False  # site a forecast closed for the first 2 h
    watch = watching()
    watch.forecast(day, open_slots)
    watch.report("a", [], 0.0)
    assert watch.unforeseen_s(0, 0.0, 2.5 * 3600.0) == 1800.0
    assert watch.due(2.5 * 3600.0, ON) is None  # 30 min of it unforeseen
    trigger = watch.due(3 * 3600.0 + 300.0, ON)
    assert trigger.reasons == ("a closed for 65 min (forecast open)",)
    assert watch.unforeseen_s(1, 0.0, 7 * 3600.0) == 7 * 3600.0  # past the day: all counts


def test_a_closure_reported_a_microsecond_late_reaches_the_limit_at_the_same_instant():
    """The graph stamps a report 1 us after its modelled instant; offline it is the instant.

    Site a is forecast open for the hour after its dome shuts and closed after: the closure
    reaches closed_after_s (1 h) exactly at the end of that open hour, whichever stamp.
    """
    day = Horizon(0.0, 6 * 3600.0, 300.0, 1800.0)
    open_slots = np.ones((len(SITES), day.n_slots), bool)
    open_slots[0, 24:] = False  # a forecast open for 2 h, closed after
    dues = []
    for stamp in (3600.0, 3600.0 + 1e-6):
        watch = watching()
        watch.forecast(day, open_slots)
        watch.report("a", [], stamp)
        dues.append(watch.next_due(stamp, day.end, ON))
    assert dues == [7200.0, 7200.0]


def test_a_plan_is_in_force_until_the_next_replan_of_its_horizon():
    """Each plan until the next re-plan of the same horizon (by number), the last for good."""
    a, b = "plan-20260101T0000Z", "plan-20260102T0000Z"
    starts = {replan_id(a, 2): 300.0, a: 0.0, replan_id(a, 1): 100.0, b: 50.0}
    assert in_force_until(starts) == {a: 100.0, replan_id(a, 1): 300.0,
                                      replan_id(a, 2): np.inf, b: np.inf}


def brute_first_due(watch: ReplanWatch, t0: float, t1: float, step: float) -> float | None:
    """The first grid instant at which ``due`` fires: the slow way, to check ``next_due``."""
    return next((t for t in np.arange(t0, t1, step) if watch.due(float(t), ON) is not None),
                None)


def test_next_due_is_the_instant_a_rule_runs_out():
    """Out of service, the rate limit and a closure behind foreseen slots, each to the float."""
    watch = watching()
    watch.report("a", ["t0"], 100.0)  # a/t1 out from 100 s
    assert watch.next_due(100.0, 10_000.0, ON) == 100.0 + ON.out_of_service_after_s
    assert watch.next_due(100.0, 1900.0, ON) is None  # not within the window
    assert watch.due(100.0 + ON.out_of_service_after_s, ON) is not None
    assert watch.due(np.nextafter(100.0 + ON.out_of_service_after_s, 0.0), ON) is None
    watch.planned({"a": 1}, 1900.0)  # re-planned; a/t1 back at 2000 s: the rate limit rules
    watch.report("a", ["t0", "t1"], 2000.0)
    assert watch.next_due(2000.0, 10_000.0, ON) == 1900.0 + ON.min_interval_s

    day = Horizon(0.0, 6 * 3600.0, 300.0, 1800.0)
    open_slots = np.ones((len(SITES), day.n_slots), bool)
    open_slots[1, 12:24] = False  # b forecast closed 1-2 h
    watch = watching()
    watch.forecast(day, open_slots)
    watch.report("b", [], 1800.0)  # closed from 30 min: 30 min counts, then 1 h not, then on
    at = watch.next_due(1800.0, day.end, ON)
    assert at == 7200.0 + ON.closed_after_s - 1800.0
    assert watch.closes_at(1, ON.closed_after_s) == at
    assert brute_first_due(watch, 1800.0, day.end, 60.0) == at
    assert watch.due(at, ON).reasons == ("b closed for 60 min (forecast open)",)
    # nothing is due before the latest report that changed a list: the rules read the
    # reports as they stand; a repeat (a sign of life, stamped where the sim clock holds)
    # changes nothing, so it does not move the instant either
    watch.report("c", ["t0", "t1"], at + 500.0)
    assert watch.next_due(0.0, day.end, ON) == at
    watch.report("c", ["t0"], at + 600.0)
    assert watch.next_due(0.0, day.end, ON) == at + 600.0
