"""SubmitTarget refuses bad requests naming the field and value, accepts a good one."""

from __future__ import annotations

import pytest
from nodegraph import node_params
from tasched_interfaces.srv import Replan, SubmitTarget

from tasched_ros.nodes.global_scheduler import GlobalScheduler
from tasched_ros.ros import names
from tasched_ros.ros.timeconv import to_time_msg

pytestmark = pytest.mark.ros

GOOD = dict(
    name="AT2026abc",
    ra_deg=150.0,
    dec_deg=-20.0,
    window_start=to_time_msg(1.8e9),
    window_end=to_time_msg(1.8e9 + 3600),
    priority=2.0,
    duration_s=120.0,
    filter="r",
    n_telescopes=1,
)
BAD = [
    ({"ra_deg": 360.0}, "ra_deg=360.0"),
    ({"dec_deg": -91.0}, "dec_deg=-91.0"),
    ({"window_end": to_time_msg(1.8e9)}, "window_end="),
    ({"duration_s": 0.0}, "duration_s=0.0"),
    ({"priority": -1.0}, "priority=-1.0"),
    ({"n_telescopes": 0}, "n_telescopes=0"),
    ({"filter": "Q"}, "filter='Q'"),
]


def test_submit_target_and_replan_answers(graph):
    graph.add(GlobalScheduler, parameter_overrides=node_params())
    for change, named in BAD:
        answer = graph.ros.call(
            SubmitTarget, names.SUBMIT_TARGET_SERVICE, SubmitTarget.Request(**{**GOOD, **change})
        )
        assert not answer.accepted and named in answer.reason, (change, answer.reason)
    ok = graph.ros.call(
        SubmitTarget, names.SUBMIT_TARGET_SERVICE, SubmitTarget.Request(target_id="t-1", **GOOD)
    )
    assert ok.accepted and ok.target_id == "t-1" and "later issue" in ok.reason
    replan = graph.ros.call(Replan, names.REPLAN_SERVICE, Replan.Request(from_now=True))
    assert not replan.accepted and "no horizon running" in replan.reason
