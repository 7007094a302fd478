"""Late joiners and a telescope fault, on the graph run as separate processes.

The global scheduler, clock, weather and ALMA's site process start first; Cerro Tololo's site
scheduler and its t1 driver start only after the plan is out, its t2 driver only after its
queue is out -- both must still get them (latched topics). Mid-night the test puts ALMA's t1
in FAULT through its SetTelescopeState service: the site must move t1's pending tasks to t2
(a new t2 queue revision) and the blocks that no longer fit end up missed, in the SiteReport
and in the global scheduler's ledger. Once the late processes are up the test sets the sim
clock's speed from 500x to 2000x for the rest of the night (``speed`` is settable mid-night).
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from tasched_interfaces.msg import PlanStatistics, SiteReport, TelescopeQueue, TelescopeStatus
from tasched_interfaces.srv import SetTelescopeState

from tasched_ros.core.config import load_run_config
from tasched_ros.core.model import Outcome
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.ros import names, qos
from tasched_ros.ros.harness import RosHarness
from tasched_ros.ros.timeconv import from_time_msg
from tasched_ros.supervisor.night import (
    ProcessSpec,
    child_environment,
    node_command,
    process_specs,
    write_params,
)
from tasched_ros.supervisor.procgroup import ProcessGroup

pytestmark = pytest.mark.ros
SPEED = 500.0  # the 3 h horizon lasts ~22 s wall: time for late processes to come up
LATE_SPEED = 2000.0  # once they are up and executing: the rest of the night only has to end
CLOCK_RATE_HZ = 10.0  # as tasched-night: at 50 Hz every node wakes 50 times a wall second


def start(group: ProcessGroup, spec: ProcessSpec, folder: Path, *ros_args: str) -> None:
    write_params(spec, folder)
    group.start(spec.name, node_command(spec, folder, ros_args))


def set_clock_speed(ros: RosHarness, speed: float) -> None:
    """The sim clock runs at ``speed`` from its next step on (its parameter, set mid-night)."""
    answer = ros.call(SetParameters, "/sim_clock/set_parameters", SetParameters.Request(
        parameters=[Parameter("speed", value=speed).to_parameter_msg()]))
    assert answer.results[0].successful, answer.results[0].reason


@pytest.fixture(scope="module")
def scenario(pair_config, tmp_path_factory, ros_domain_id):
    run = tmp_path_factory.mktemp("late") / "run"
    config = load_run_config(pair_config)
    specs = {s.name: s for s in process_specs(config, str(pair_config), [], run, SPEED,
                                              clock_rate_hz=CLOCK_RATE_HZ, watcher=None)}
    # the clock waits neither for Cerro Tololo (that site joins mid-night on purpose) nor for
    # its report of the plan
    waits = [n for n in specs["sim_clock"].params["wait_for_nodes"]
             if n != "/cerro_tololo/site_scheduler"]
    specs["sim_clock"] = replace(specs["sim_clock"], params={
        **specs["sim_clock"].params, "wait_for_nodes": waits, "hold_for_sites": False})
    late = specs.pop("site_cerro_tololo").params
    group = ProcessGroup(child_environment(ros_domain_id), run / "logs")
    seen: dict[str, object] = {}
    try:
        for spec in specs.values():
            start(group, spec, run / "params")
        with RosHarness("late_fault_test") as ros:
            plans = ros.collect(PlanStatistics, names.PLAN_STATISTICS_TOPIC,
                                qos.PLAN_STATISTICS_QOS)
            clock = ros.collect(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)
            alma_t1 = ros.collect(TelescopeQueue, names.queue_topic("alma", "t1"),
                                  qos.TELESCOPE_QUEUE_QOS)
            alma_t2 = ros.collect(TelescopeQueue, names.queue_topic("alma", "t2"),
                                  qos.TELESCOPE_QUEUE_QOS)
            ct_t2 = ros.collect(TelescopeQueue, names.queue_topic("cerro_tololo", "t2"),
                                qos.TELESCOPE_QUEUE_QOS)
            alma_t1_status = ros.collect(TelescopeStatus, names.status_topic("alma", "t1"),
                                         qos.TELESCOPE_STATUS_QOS)
            ct_t2_status = ros.collect(TelescopeStatus, names.status_topic("cerro_tololo", "t2"),
                                       qos.TELESCOPE_STATUS_QOS)
            ros.wait_for(lambda: plans and alma_t1 and alma_t2, 60.0, "the plan, ALMA's queues")
            seen["plan_id"] = plans[-1].plan_id
            assert group.exited() == {}, group.exited()

            # fault ALMA t1 ten minutes into the night, while most of its queue is pending
            horizon = config.horizon_at(0)
            ros.wait_for(lambda: clock and from_time_msg(clock[-1].clock) > horizon.start
                         + 600.0, 30.0, "sim time 10 min into the horizon")
            revision = max(q.revision for q in alma_t2)
            seen["alma_t2_before_queue"] = max(alma_t2, key=lambda q: q.revision)
            seen["alma_t1_queue"] = max(alma_t1, key=lambda q: q.revision)
            answer = ros.call(SetTelescopeState, names.set_state_service("alma", "t1"),
                              SetTelescopeState.Request(site="alma", telescope="t1",
                                                        state=TelescopeStatus.FAULT,
                                                        reason="test fault"))
            seen["fault_answer"] = answer
            seen["fault_at"] = from_time_msg(clock[-1].clock)
            ros.wait_for(lambda: max(q.revision for q in alma_t2) > revision, 15.0,
                         "a new t2 queue after the fault")
            seen["alma_t2_before"] = revision
            seen["alma_t2_after"] = alma_t2[-1]
            fault = ros.wait_for(lambda: next((m for m in alma_t1_status
                                               if m.state == TelescopeStatus.FAULT), None),
                                 10.0, "t1's FAULT status")
            seen["fault_stamp"] = from_time_msg(fault.header.stamp)  # the site reassigns then

            # the site scheduler and t1 driver of Cerro Tololo join after the plan is out
            start(group, ProcessSpec("late_ct_scheduler", "tasched-site-scheduler", late),
                  run / "params", "-r", f"__ns:={names.site_ns('cerro_tololo')}")
            start(group, ProcessSpec("late_ct_t1", "tasched-telescope-driver",
                                     {**late, "telescope": "t1"}),
                  run / "params", "-r", f"__ns:={names.telescope_ns('cerro_tololo', 't1')}")
            ros.wait_for(lambda: ct_t2, 30.0, "the late site's t2 queue")
            seen["ct_t2_queue"] = ct_t2[-1]
            # ... and its t2 driver only after that queue was published
            start(group, ProcessSpec("late_ct_t2", "tasched-telescope-driver",
                                     {**late, "telescope": "t2"}),
                  run / "params", "-r", f"__ns:={names.telescope_ns('cerro_tololo', 't2')}")
            ros.wait_for(lambda: [s for s in ct_t2_status
                                  if s.queue_revision == seen["ct_t2_queue"].revision], 30.0,
                         "the late t2 driver executing its queue")
            set_clock_speed(ros, LATE_SPEED)

            ros.wait_for(lambda: "global_scheduler" in group.exited(), 120.0,
                         "the global scheduler to finish the night")
            reports = ros.collect(SiteReport, names.site_report_topic("alma"),
                                  qos.SITE_REPORT_QOS)
            ros.wait_for(lambda: reports, 10.0, "ALMA's latched SiteReport")
            seen["alma_report"] = reports[-1]
    finally:
        group.stop(grace_s=3.0)
    seen["statuses"] = {c.name: c.proc.returncode for c in group.children}
    seen["run"] = run
    return seen


def test_late_site_gets_its_plan_and_late_driver_its_queue(scenario):
    assert scenario["statuses"]["global_scheduler"] == 0
    queue = scenario["ct_t2_queue"]
    assert queue.plan_id == scenario["plan_id"] and queue.tasks
    with Ledger(scenario["run"] / "ledger.sqlite", read_only=True) as ledger:
        table = ledger.observations(sites=["cerro_tololo"])
    executed = set(table.telescope[table.outcome != Outcome.SKIPPED].tolist())
    assert executed == {"t1", "t2"}, "both late drivers executed tasks"


def test_fault_moves_pending_tasks_and_the_ledger_records_the_missed(scenario, pair_config):
    """Exactly t1's tasks pending at the fault move to t2; those that did not are missed, and
    each had no room left on t2 (fewer free slots in its window than a task needs)."""
    answer = scenario["fault_answer"]
    assert answer.success, answer.reason
    assert answer.previous_state != TelescopeStatus.FAULT
    after, before = scenario["alma_t2_after"], scenario["alma_t2_before_queue"]
    assert after.revision > scenario["alma_t2_before"]
    t_fault = scenario["fault_stamp"]
    on_t2_before = {t.block_id for t in before.tasks if not t.reserve}
    # t1's tasks pending at the fault, by block (a task's id names its telescope)
    pending = {t.block_id: t for t in scenario["alma_t1_queue"].tasks
               if not t.reserve and from_time_msg(t.end) > t_fault
               and t.block_id not in on_t2_before}
    new_on_t2 = {t.block_id for t in after.tasks if not t.reserve} - on_t2_before
    assert pending and new_on_t2, "t1's pending tasks went to t2"
    assert new_on_t2 <= set(pending), "t2 got work that was not t1's pending work"
    report = scenario["alma_report"]
    assert report.plan_id == scenario["plan_id"]
    assert "t1" not in report.telescopes_available
    not_moved = set(pending) - new_on_t2
    assert not_moved <= set(report.missed_block_ids), "a pending t1 task neither moved nor missed"
    with Ledger(scenario["run"] / "ledger.sqlite", read_only=True) as ledger:
        missed = {b.block_id for b in ledger.missed_blocks(scenario["plan_id"])}
        table = ledger.observations(sites=["alma"])
    assert set(report.missed_block_ids) <= missed
    # a missed task did not fit: t2 had fewer than min_task_slots free slots in what was left
    config = load_run_config(pair_config)
    h, need = config.horizon_at(0), config.dispatch.min_task_slots
    first = math.ceil((t_fault - h.start) / h.slot_s - 1e-9)
    t2_busy = set()
    for t in after.tasks:
        if not t.reserve:
            t2_busy.update(range(round((from_time_msg(t.start) - h.start) / h.slot_s),
                                 round((from_time_msg(t.end) - h.start) / h.slot_s)))
    for k in set(pending) - new_on_t2:
        task = pending[k]
        lo = max(first, round((from_time_msg(task.start) - h.start) / h.slot_s))
        hi = round((from_time_msg(task.end) - h.start) / h.slot_s)
        run = longest = 0
        for slot in range(lo, hi):
            run = 0 if slot in t2_busy else run + 1
            longest = max(longest, run)
        assert longest < need, (k, lo, hi, longest)
    t1_late = (table.telescope == "t1") & (table.start > t_fault)
    assert not (table.outcome[t1_late] == Outcome.COMPLETED).any(), "t1 observed while down"
    summary = json.loads((scenario["run"] / "summary.json").read_text())
    assert summary["days"][0]["feedback"]["missed"] >= len(not_moved)
