"""Received-message checks name the bad field and value; good messages pass; the runner lives on.

The messages are built the way the graph builds them (``convert``), then broken one field at a
time: each check must catch exactly its field, and the untouched message must pass, so a check
that refuses everything fails here as surely as one that accepts everything.
"""

from __future__ import annotations

import math
import threading
from dataclasses import replace

import pytest
import rclpy
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from tasched_interfaces.msg import (
    ObservationResult,
    SchedulingBlock,
    SiteConditions,
    SitePlan,
    TelescopeQueue,
    TelescopeStatus,
)
from tasched_interfaces.srv import SubmitTarget

from tasched_ros.core.errors import InputError
from tasched_ros.core.model import ObservationRecord, ObservationTask, Outcome
from tasched_ros.core.planning.region import RegionSpec
from tasched_ros.nodes.common import OK, Diagnostics
from tasched_ros.ros import runner, validate
from tasched_ros.ros.convert import record_to_msg, sky_field, task_to_msg
from tasched_ros.ros.harness import RosHarness
from tasched_ros.ros.target_msgs import region_from_request
from tasched_ros.ros.timeconv import to_time_msg

T0 = 1.8e9
FILTERS = ("g", "r")
TASK = ObservationTask("b1/t1", "b1", 7, 150.0, 20.0, "s", "t1", T0, T0 + 600, filter="r")
RECORD = ObservationRecord("b1/t1", "b1", 7, "s", "t1", T0 + 10, T0 + 400, Outcome.COMPLETED)
TELESCOPES = {"s": {"t1", "t2"}}


def result(**change) -> ObservationResult:
    msg = record_to_msg(RECORD)
    for key, value in change.items():
        setattr(msg, key, value)
    return msg


@pytest.mark.parametrize(
    ("change", "named"),
    [
        ({"outcome": 9}, "outcome=9 not one of COMPLETED=0"),
        ({"task_id": ""}, "task_id is empty"),
        ({"site": "mars"}, "site='mars' not one of s"),
        ({"telescope": "t9"}, "telescope='t9' not one of t1, t2 at s"),
        ({"end": to_time_msg(T0)}, "end=1800000000.0 before start=1800000010.0"),
        ({"start": to_time_msg(0.0)}, "start=0.0 is unset"),
        ({"task_id": "ghost"}, "task_id='ghost' was never queued here"),
        ({"block_id": "nope"}, "block_id='nope' of no plan sent"),
        ({"field_id": 99}, "field_id=99 not in the catalogue"),
        ({"airmass": math.inf}, "airmass=inf"),
    ],
)
def test_bad_result_is_named(change, named):
    known = dict(known_tasks={"b1/t1"}, known_blocks={"b1"}, known_fields={7})
    assert validate.result_problem(result(), TELESCOPES, **known) == ""
    problem = validate.result_problem(result(**change), TELESCOPES, **known)
    assert named in problem, problem


def queue(*tasks: ObservationTask) -> TelescopeQueue:
    return TelescopeQueue(site="s", telescope="t1", plan_id="p", epoch=1, revision=1,
                          tasks=[task_to_msg(t) for t in tasks])


@pytest.mark.parametrize(
    ("bad", "named"),
    [
        (replace(TASK, filter=""), "filter='' not one of g, r"),
        (replace(TASK, task_id=""), "task_id is empty"),
        (replace(TASK, telescope="t2"), "telescope='t2', expected 't1'"),
        (replace(TASK, end=TASK.start), "end=1800000000.0 not after start"),
        (replace(TASK, exposure_s=math.nan), "exposure_s=nan"),
        (replace(TASK, ra_deg=400.0), "field.ra_deg=400.0"),
    ],
)
def test_bad_queued_task_refuses_the_queue(bad, named):
    assert validate.queue_problem(queue(TASK), "s", "t1", FILTERS) == ""
    problem = validate.queue_problem(queue(TASK, replace(bad, task_id=bad.task_id and "x")),
                                     "s", "t1", FILTERS)
    assert named in problem, problem


def test_queue_site_and_duplicates():
    assert "site='s', expected 'u'" in validate.queue_problem(queue(TASK), "u", "t1", FILTERS)
    assert "appears twice" in validate.queue_problem(queue(TASK, TASK), "s", "t1", FILTERS)


def plan(**change) -> SitePlan:
    block = SchedulingBlock(block_id="b1", field=sky_field(7, 150.0, 20.0, 1.0), site="s",
                            start=to_time_msg(T0), end=to_time_msg(T0 + 1800), priority=1.0,
                            filter="r", exposure_s=30.0, n_telescopes=1)
    msg = SitePlan(site="s", plan_id="p", horizon_start=to_time_msg(T0),
                   horizon_end=to_time_msg(T0 + 3600), slot_s=300.0, block_s=1800.0,
                   blocks=[block])
    for key, value in change.items():
        setattr(msg, key, value)
    return msg


def test_plan_checks():
    assert validate.plan_problem(plan(), "s") == ""
    assert "site='mars', expected 's'" in validate.plan_problem(plan(site="mars"), "s")
    assert "block_s=700.0" in validate.plan_problem(plan(block_s=700.0), "s")
    late = plan(horizon_end=to_time_msg(T0 + 1800), block_s=1800.0)
    late.blocks[0].end = to_time_msg(T0 + 3600)
    assert "outside the horizon" in validate.plan_problem(late, "s")
    empty = plan()
    empty.blocks[0].filter = ""
    assert "block 'b1': filter is empty" in validate.plan_problem(empty, "s")


def test_status_and_conditions_checks():
    ok = TelescopeStatus(site="s", telescope="t1", state=TelescopeStatus.IDLE)
    assert validate.status_problem(ok, "s", "t1") == ""
    odd = TelescopeStatus(site="s", telescope="t1", state=42)
    assert "state=42 not one of IDLE=0" in validate.status_problem(odd, "s", "t1")
    weather = SiteConditions(site="s", dome_open=True, cloud_fraction=0.2, seeing_arcsec=1.0)
    weather.header.stamp = to_time_msg(T0)
    assert validate.conditions_problem(weather, "s") == ""
    weather.cloud_fraction = 2.0
    assert "cloud_fraction=2.0" in validate.conditions_problem(weather, "s")


def test_runner_survives_a_callback_exception():
    """The last line of defence: the error is counted and the executor keeps spinning."""
    context = Context()
    rclpy.init(context=context)  # the test process's domain (conftest)
    node = Node("raiser", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    calls: list[int] = []

    def tick() -> None:
        calls.append(len(calls))
        if len(calls) == 1:
            raise RuntimeError("a bug in a callback")

    node.create_timer(0.01, tick)
    before = runner.callback_errors()
    spinner = threading.Thread(target=runner.spin_through_errors, args=(executor, "test"))
    spinner.start()
    try:
        RosHarness.wait_for(lambda: len(calls) >= 5, 10.0, "the timer after the error")
    finally:
        executor.shutdown()
        spinner.join(5.0)
        node.destroy_node()
        context.try_shutdown()
    assert runner.callback_errors() == before + 1 and len(calls) >= 5


def test_a_flood_is_counted_in_full_and_logged_once_a_second():
    context = Context()
    rclpy.init(context=context)
    node = Node("flooded", context=context)
    try:
        diagnostics = Diagnostics(node, lambda: (OK, "", {}))
        assert diagnostics.accept("result", "")
        assert not any([diagnostics.accept("result", "outcome=9") for _ in range(100)])
        assert diagnostics.rejected == {"result": 100}
        assert diagnostics.unlogged == {"result": 99}  # one line, the rest counted
    finally:
        node.destroy_node()
        context.try_shutdown()


coordinates = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                        st.floats(-10.0, 370.0), st.sampled_from([0.0, 360.0, 90.0, -90.5]))


@settings(max_examples=150, deadline=None)
@given(path=st.sampled_from(["", "/no/such.fits", "MAP", "/"]),
       ra=st.lists(coordinates, max_size=6), dec=st.lists(coordinates, max_size=6),
       max_pointings=st.sampled_from([0, 3, 500, 501, 65535]))
def test_region_fields_are_refused_by_name_or_usable(tmp_path_factory, path, ra, dec,
                                                     max_pointings):
    """A request's region passes only as a readable file or a paired, finite, >= 3 polygon."""
    if path == "MAP":
        path = str(tmp_path_factory.getbasetemp() / "map.fits")
        open(path, "w").close()  # readable: its content is the scheduler's to judge
    req = SubmitTarget.Request(
        name="gw", ra_deg=10.0, dec_deg=0.0, window_start=to_time_msg(T0),
        window_end=to_time_msg(T0 + 3600), priority=1.0, duration_s=60.0, filter="r",
        n_telescopes=1, region_healpix_path=path, region_polygon_ra_deg=ra,
        region_polygon_dec_deg=dec, max_pointings=max_pointings)
    problem = validate.target_problem(req, filters=FILTERS, max_telescopes=2, now=T0 - 60,
                                      taken_ids=())
    on_sky = all(math.isfinite(r) and 0 <= r < 360 and math.isfinite(d) and -90 <= d <= 90
                 for r, d in zip(ra, dec))
    polygon = bool(ra or dec)
    usable = max_pointings <= 500 and (
        (path.endswith("map.fits") and not polygon)
        or (not path and len(ra) == len(dec) >= 3 and on_sky)
        or (not path and not polygon and max_pointings == 0))
    assert (problem == "") == usable, (problem, path, ra, dec, max_pointings)
    if problem or not polygon:
        return
    spec = RegionSpec.from_json(region_from_request(req))
    assert spec.polygon_ra_deg == tuple(ra) and spec.max_pointings == max_pointings
    try:  # what the scheduler then does with it: a region, or a refusal naming why
        spec.load(4)
    except InputError as refused:
        assert "hemisphere" in str(refused) or "balance" in str(refused)

