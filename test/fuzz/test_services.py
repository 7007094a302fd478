"""Property-based requests at every service of a running graph: always an answer, never a death.

The global scheduler and one site process (its scheduler and mock drivers) run as their own
processes, started from their console scripts. Hypothesis sends them requests built from the
service definitions alone (msg_defs/srv): NaN and infinities, out-of-range numbers, empty and
huge strings, unknown sites and telescopes, times before 1970 and far ahead. Every request must
be answered (a refusal carrying its reason), no process may exit, no exception may escape a
callback (the nodes count them in /diagnostics: ``callback_errors``), and the ledger must not
change.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest
import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tasched_interfaces.srv import (
    CancelTarget,
    GetSitePlan,
    GetTargetState,
    Replan,
    SetTelescopeState,
    SubmitTarget,
)

from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.ros import names, qos
from tasched_ros.ros.harness import RosHarness, start_process, stop_process

pytestmark = pytest.mark.ros
SITE, TELESCOPES = "subaru", ("t1", "t2")
OVERRIDES = ["inputs.site_set=n2", "inputs.fields=50", "horizon.hours=3"]
FUZZ = settings(max_examples=40, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

texts = st.one_of(st.text(max_size=40), st.just(""), st.just("x" * 100_000),
                  st.sampled_from([SITE, "mars", "/../", "t1", "subaru/t1", " "]))
numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0.0, -1.0, 1e300, -1e300, 359.999, 360.0, 90.0, -90.0]))
times = st.builds(Time, sec=st.integers(-2**31, 2**31 - 1), nanosec=st.integers(0, 2**32 - 1))


@pytest.fixture(scope="module")
def graph(tmp_path_factory, ros_domain_id):
    folder = tmp_path_factory.mktemp("fuzz")
    ledger = folder / "ledger.sqlite"
    params = folder / "params.yaml"
    params.write_text(yaml.safe_dump({"/**": {"ros__parameters": {
        "use_sim_time": True, "overrides": OVERRIDES, "site": SITE,
        "ledger_path": str(ledger)}}}))
    bin_dir = Path(sys.executable).parent
    procs = [start_process([str(bin_dir / script), "--ros-args", "--params-file", str(params)],
                           domain_id=ros_domain_id)
             for script in ("tasched-global-scheduler", "tasched-site")]
    ros = RosHarness("fuzz_probe", domain_id=ros_domain_id)
    diagnostics = ros.collect(DiagnosticArray, names.DIAGNOSTICS_TOPIC, qos.DIAGNOSTICS_QOS)
    try:
        for service in (names.SUBMIT_TARGET_SERVICE, names.REPLAN_SERVICE,
                        names.CANCEL_TARGET_SERVICE, names.GET_TARGET_STATE_SERVICE,
                        names.GLOBAL_GET_SITE_PLAN_SERVICE, names.get_site_plan_service(SITE),
                        *(names.set_state_service(SITE, t) for t in TELESCOPES)):
            ros.wait_for(lambda s=service: service_up(ros, s), 60.0, service)
        yield ros, procs, ledger, diagnostics
    finally:
        ros.close()
        outs = [stop_process(p, timeout=20.0) for p in procs]
        print("\n".join(o[-3000:] for o in outs))


def service_up(ros: RosHarness, name: str) -> bool:
    return any(n == name for n, _ in ros.node.get_service_names_and_types())


def assert_answered(answer, ok_field: str) -> None:
    assert answer is not None, "no answer"
    if not getattr(answer, ok_field):
        assert answer.reason.strip(), "a refusal without a reason"


def plausible_target(r: SubmitTarget.Request) -> bool:
    """What the service definition promises to accept at most (its field comments)."""
    start = r.window_start.sec + r.window_start.nanosec * 1e-9
    end = r.window_end.sec + r.window_end.nanosec * 1e-9
    return (0.0 <= r.ra_deg < 360.0 and -90.0 <= r.dec_deg <= 90.0 and end > start
            and math.isfinite(r.priority) and r.priority > 0 and math.isfinite(r.duration_s)
            and r.duration_s > 0 and r.n_telescopes >= 1 and r.window_start.nanosec < 10**9
            and r.window_end.nanosec < 10**9 and plausible_cadence(r, end - start))


def plausible_cadence(r: SubmitTarget.Request, window_s: float) -> bool:
    """The repeat fields' comments: intervals >= 0 (max 0 = none), n visits fit the window."""
    lo, hi = r.min_interval_s, r.max_interval_s
    if not (math.isfinite(lo) and math.isfinite(hi) and lo >= 0 and hi >= 0):
        return False
    if r.n_visits <= 1:
        return lo == 0 and hi == 0
    return (hi == 0 or hi >= lo) and (r.n_visits - 1) * lo + r.duration_s <= window_s


@FUZZ
@given(target_id=texts, name=texts, ra=numbers, dec=numbers, start=times, end=times,
       priority=numbers, duration=numbers, filter_=texts, n=st.integers(0, 255),
       visits=st.one_of(st.just(0), st.integers(0, 2**16 - 1)),
       min_interval=st.one_of(st.just(0.0), numbers),
       max_interval=st.one_of(st.just(0.0), numbers))
def test_submit_target_always_answers(graph, target_id, name, ra, dec, start, end, priority,
                                      duration, filter_, n, visits, min_interval, max_interval):
    ros = graph[0]
    request = SubmitTarget.Request(target_id=target_id, name=name, ra_deg=ra, dec_deg=dec,
                                   window_start=start, window_end=end, priority=priority,
                                   duration_s=duration, filter=filter_, n_telescopes=n,
                                   n_visits=visits, min_interval_s=min_interval,
                                   max_interval_s=max_interval)
    answer = ros.call(SubmitTarget, names.SUBMIT_TARGET_SERVICE, request, timeout=20.0)
    assert_answered(answer, "accepted")
    if answer.accepted:
        assert plausible_target(request), f"accepted nonsense: {request}"


@FUZZ
@given(reason=texts, from_now=st.booleans(), start=times)
def test_replan_always_answers(graph, reason, from_now, start):
    answer = graph[0].call(Replan, names.REPLAN_SERVICE,
                           Replan.Request(reason=reason, from_now=from_now, start=start),
                           timeout=20.0)
    assert_answered(answer, "accepted")


@FUZZ
@given(site=texts, telescope=texts, state=st.integers(0, 255), reason=texts,
       target=st.sampled_from(TELESCOPES))
def test_set_state_always_answers(graph, site, telescope, state, reason, target):
    answer = graph[0].call(SetTelescopeState, names.set_state_service(SITE, target),
                           SetTelescopeState.Request(site=site, telescope=telescope,
                                                     state=state, reason=reason), timeout=20.0)
    assert_answered(answer, "success")
    if answer.success:
        assert site == SITE and telescope == target and state <= SetTelescopeState.Request.CLOSED


@FUZZ
@given(site=texts)
def test_get_site_plan_always_answers(graph, site):
    answer = graph[0].call(GetSitePlan, names.get_site_plan_service(SITE),
                           GetSitePlan.Request(site=site), timeout=20.0)
    assert answer is not None
    assert not answer.found  # no plan yet: the clock never ran


@FUZZ
@given(target_id=texts, reason=texts)
def test_cancel_and_target_state_always_answer(graph, target_id, reason):
    ros = graph[0]
    state = ros.call(GetTargetState, names.GET_TARGET_STATE_SERVICE,
                     GetTargetState.Request(target_id=target_id), timeout=20.0)
    assert state is not None
    cancel = ros.call(CancelTarget, names.CANCEL_TARGET_SERVICE,
                      CancelTarget.Request(target_id=target_id, reason=reason), timeout=20.0)
    assert_answered(cancel, "accepted")
    if not state.found:  # an id never accepted: nothing to cancel, and still nothing after
        assert not cancel.accepted
        assert not ros.call(GetTargetState, names.GET_TARGET_STATE_SERVICE,
                            GetTargetState.Request(target_id=target_id), timeout=20.0).found


@FUZZ
@given(site=texts)
def test_the_global_get_site_plan_always_answers(graph, site):
    answer = graph[0].call(GetSitePlan, names.GLOBAL_GET_SITE_PLAN_SERVICE,
                           GetSitePlan.Request(site=site), timeout=20.0)
    assert answer is not None
    assert not answer.found  # no plan yet: the clock never ran


def test_after_the_fuzz_every_process_lives_and_nothing_escaped_or_was_stored(graph):
    ros, procs, ledger, diagnostics = graph
    assert all(p.poll() is None for p in procs), [p.returncode for p in procs]
    ros.wait_for(lambda: len(latest(diagnostics)) >= 1 + 1 + len(TELESCOPES), 30.0,
                 "diagnostics of every node")
    errors = {name: values.get("callback_errors") for name, values in latest(diagnostics).items()}
    assert all(v == "0" for v in errors.values()), errors
    with Ledger(ledger, read_only=True) as book:
        assert len(book.observations()) == 0 and book.plan_ids() == []


def latest(diagnostics: list) -> dict[str, dict[str, str]]:
    out: dict[str, dict[str, str]] = {}
    for array in list(diagnostics):
        for status in array.status:
            out[status.name] = {kv.key: kv.value for kv in status.values}
    return out
