"""Managed nodes: unconfigured until a manager brings them up; deactivate is a real pause."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from action_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nodegraph import HORIZON, SITE, node_params, site_plan
from rclpy.parameter import Parameter
from tasched_interfaces.msg import SitePlan, TelescopeQueue, TelescopeStatus
from tasched_interfaces.srv import SubmitTarget
from test_telescope_driver import TEL, action_rig, goal_under_way, send_goal, set_state, task

from tasched_ros.nodes.global_scheduler import GlobalScheduler
from tasched_ros.nodes.site_scheduler import SiteScheduler
from tasched_ros.nodes.telescope_driver import TelescopeDriver
from tasched_ros.ros import names, qos
from tasched_ros.ros.convert import record_from_msg
from tasched_ros.ros.params import ParameterError
from tasched_ros.ros.timeconv import to_time_msg
from tasched_ros.supervisor.lifecycle import ACTIVATE, CLEANUP, DEACTIVATE, LifecycleManager
from tasched_ros.supervisor.lifecycle_cli import main as lifecycle_main

pytestmark = pytest.mark.ros

MANAGED = Parameter("autostart", value=False)
SITE_NODE = f"{names.site_ns(SITE.name)}/{names.SITE_SCHEDULER_NODE}"
OTHER = SITE.telescopes[1].name  # a telescope of the site without a driver here


def driver_node(tel: str) -> str:
    return f"{names.telescope_ns(SITE.name, tel)}/{names.TELESCOPE_DRIVER_NODE}"


def add_site(graph, *extra: Parameter) -> SiteScheduler:
    return graph.add(SiteScheduler, namespace=names.site_ns(SITE.name),
                     parameter_overrides=node_params(Parameter("site", value=SITE.name), *extra))


def add_driver(graph, tel: str, *extra: Parameter) -> TelescopeDriver:
    return graph.add(TelescopeDriver, namespace=names.telescope_ns(SITE.name, tel),
                     parameter_overrides=node_params(Parameter("site", value=SITE.name),
                                                     Parameter("telescope", value=tel), *extra))


def statuses_of(diagnostics: list, node: str) -> list:
    return [s for array in diagnostics for s in array.status if s.name == node]


def lifecycle_value(status) -> str:
    return next((kv.value for kv in status.values if kv.key == "lifecycle_state"), "")


def test_unconfigured_nodes_publish_nothing_until_the_manager_brings_them_up(graph):
    add_site(graph, MANAGED)
    add_driver(graph, TEL.name, MANAGED)
    queues = {n: graph.ros.collect(TelescopeQueue, names.queue_topic(SITE.name, n),
                                   qos.TELESCOPE_QUEUE_QOS) for n in (TEL.name, OTHER)}
    status = graph.ros.collect(TelescopeStatus, names.status_topic(SITE.name, TEL.name),
                               qos.TELESCOPE_STATUS_QOS)
    diagnostics = graph.ros.collect(DiagnosticArray, names.DIAGNOSTICS_TOPIC,
                                    qos.DIAGNOSTICS_QOS)
    graph.run_clock(HORIZON.start, lambda t: True)  # the nodes hear the time from the start
    graph.ros.publisher(SitePlan, names.site_plan_topic(SITE.name), qos.SITE_PLAN_QOS,
                        wait_subscribers=0).publish(site_plan())  # latched: for later
    manager = LifecycleManager(graph.ros.node, transition_timeout_s=20.0, wait_s=10.0)
    nodes = [SITE_NODE, driver_node(TEL.name)]
    assert [manager.state(n)[1] for n in nodes] == ["unconfigured"] * 2
    time.sleep(1.5)  # more than a diagnostics period: an unconfigured node says nothing
    assert not status and not any(queues.values())
    assert not statuses_of(diagnostics, SITE_NODE) + statuses_of(diagnostics, nodes[1])

    outcomes = manager.bring_up(nodes)
    assert [(o.node, o.state, o.ok) for o in outcomes] == [(n, "active", True) for n in nodes]
    graph.ros.wait_for(lambda: queues[TEL.name] and any(s.queue_revision == 1 for s in status),
                       10, "the held plan's queue, taken by the driver")
    graph.ros.wait_for(lambda: any(lifecycle_value(s) == "active"
                                   for s in statuses_of(diagnostics, nodes[1])), 5, "diagnostics")

    # a paused site applies what it hears (a telescope's fault) but sends no queue until active
    assert manager.pause([SITE_NODE])[0].state == "inactive"
    fault = TelescopeStatus(site=SITE.name, telescope=OTHER, state=TelescopeStatus.FAULT,
                            reason="test fault")
    fault.header.stamp = to_time_msg(HORIZON.start + 60.0)
    graph.ros.publisher(TelescopeStatus, names.status_topic(SITE.name, OTHER),
                        qos.TELESCOPE_STATUS_QOS).publish(fault)
    time.sleep(1.0)
    assert [q.revision for q in queues[OTHER]] == [1]
    assert manager.change(SITE_NODE, ACTIVATE).ok
    graph.ros.wait_for(lambda: queues[OTHER][-1].revision == 2, 10, "the queue held back")
    assert not queues[OTHER][-1].tasks  # the faulty telescope's work went elsewhere


def test_deactivating_a_busy_driver_aborts_its_goal_and_refuses_new_work(ros_domain_id):
    with action_rig(ros_domain_id) as rig:
        name = driver_node(TEL.name)
        diagnostics = rig.graph.ros.collect(DiagnosticArray, names.DIAGNOSTICS_TOPIC,
                                            qos.DIAGNOSTICS_QOS)
        _, done, t = goal_under_way(rig, task(20, 0, 600, 150.0, 20.0), 120.0)
        manager = LifecycleManager(rig.graph.ros.node, transition_timeout_s=20.0, wait_s=10.0)
        assert manager.pause([name])[0].state == "inactive"
        rig.graph.ros.wait_for(done.done, 10, "the goal's end")
        assert done.result().status == GoalStatus.STATUS_ABORTED
        rec = record_from_msg(done.result().result.result)
        assert rec.outcome.name == "ABORTED" and "paused (deactivated)" in rec.reason
        assert [r.task_id for r in rig.results] == ["task20"]
        rig.graph.ros.wait_for(lambda: rig.status[-1].state == TelescopeStatus.OFFLINE, 5,
                               "OFFLINE: its site moves the work away")
        refused, _ = send_goal(rig, task(21, 0, 600, 160.0, 20.0))
        assert not refused.accepted
        answer = set_state(rig, TelescopeStatus.IDLE)
        assert not answer.success and "paused" in answer.reason
        rig.graph.ros.wait_for(lambda: any(lifecycle_value(s) == "inactive"
                                           and s.level == DiagnosticStatus.WARN
                                           for s in statuses_of(diagnostics, name)), 5,
                               "diagnostics saying inactive (WARN)")

        assert manager.change(name, ACTIVATE).state == "active"
        rig.graph.ros.wait_for(lambda: rig.status[-1].state == TelescopeStatus.IDLE, 5, "IDLE")
        again, _ = send_goal(rig, task(22, 0, 600, 150.0, 20.0))
        assert again.accepted
        ended = again.get_result_async()
        again.cancel_goal_async()
        rig.graph.ros.wait_for(ended.done, 10, "the cancel")


def test_a_node_whose_configure_fails_is_named_and_the_others_still_come_up(graph):
    bad = add_driver(graph, "t9", MANAGED)  # the site has no telescope t9
    add_site(graph, MANAGED)
    manager = LifecycleManager(graph.ros.node, transition_timeout_s=20.0, wait_s=10.0)
    good, failed = manager.bring_up([SITE_NODE, driver_node("t9")])
    assert good.ok and good.state == "active"
    assert (failed.node, failed.state, failed.ok) == (driver_node("t9"), "unconfigured", False)
    assert failed.problem.startswith("configure failed")
    assert isinstance(bad.configure_error, ParameterError) and "'telescope'" in str(
        bad.configure_error)
    # cleanup releases every endpoint and parameter: a second configure starts afresh
    assert manager.change(SITE_NODE, DEACTIVATE).state == "inactive"
    assert manager.change(SITE_NODE, CLEANUP).state == "unconfigured"
    assert [o.state for o in manager.bring_up([SITE_NODE])] == ["active"]


def lifecycle_cli(*args: str) -> subprocess.CompletedProcess:
    """``tasched-lifecycle`` in its own process, as an operator on another machine runs it."""
    command = [str(Path(sys.executable).parent / "tasched-lifecycle"), *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=120)


def table(stdout: str) -> dict[str, tuple[str, str]]:
    """The printed table: node -> (state, problem)."""
    cells = [[c.strip() for c in line.strip("|").split("|")]
             for line in stdout.splitlines() if line.startswith("| /")]
    return {node: (state, problem) for node, state, problem in cells}


def test_the_standalone_manager_brings_nodes_up_pauses_them_and_names_a_missing_one(
        graph, capsys):
    add_site(graph, MANAGED)
    add_driver(graph, TEL.name, MANAGED)
    nodes = ["--node", SITE_NODE, "--node", driver_node(TEL.name)]
    # each command in its own process, as an operator elsewhere runs it; states as it reads them
    up = lifecycle_cli("up", *nodes)
    assert up.returncode == 0, up.stderr
    assert table(up.stdout) == {SITE_NODE: ("active", "-"), driver_node(TEL.name): ("active", "-")}
    paused = lifecycle_cli("pause", "--node", driver_node(TEL.name))
    assert paused.returncode == 0, paused.stderr
    status = lifecycle_cli("status", *nodes)
    assert status.returncode == 0, status.stderr
    assert table(status.stdout) == {SITE_NODE: ("active", "-"),
                                    driver_node(TEL.name): ("inactive", "-")}
    missing = "/nowhere/t1/telescope_driver"  # nothing to discover: in this process, 1 s
    assert lifecycle_main(["status", "--node", missing, "--wait", "1"]) == 1
    out, err = capsys.readouterr()
    state, problem = table(out)[missing]
    assert state == "unknown" and "no get_state service" in problem and missing in err


def test_the_standalone_manager_refuses_bad_arguments_naming_them(capsys):
    for args, named in ((["up", "--node", "site_scheduler"], "'site_scheduler'"),
                        (["status", "--timeout", "nan"], "--timeout"),
                        (["status", "--site", "atlantis"], "'atlantis'")):
        assert lifecycle_main(args) == 2
        assert named in capsys.readouterr().err


def ledger_threads() -> int:
    return sum(t.name.startswith("ledger") for t in threading.enumerate())


def test_the_global_scheduler_opens_its_ledger_on_configure_and_closes_it_on_cleanup(
        graph, tmp_path):
    before = ledger_threads()
    manager = LifecycleManager(graph.ros.node, transition_timeout_s=20.0, wait_s=10.0)
    graph.add(GlobalScheduler, parameter_overrides=node_params(
        MANAGED, Parameter("ledger_path", value=str(tmp_path / "no" / "such" / "dir.sqlite"))))
    failed = manager.bring_up(["/global_scheduler"])[0]
    assert not failed.ok and failed.state == "unconfigured" and ledger_threads() == before
    gone = graph.nodes.pop()  # a second /global_scheduler would share its services
    graph.ros.executor.remove_node(gone)
    gone.destroy_node()
    graph.add(GlobalScheduler, parameter_overrides=node_params(
        MANAGED, Parameter("ledger_path", value=str(tmp_path / "ledger.sqlite"))))
    assert manager.bring_up(["/global_scheduler"])[0].ok and ledger_threads() == before + 1
    assert (tmp_path / "ledger.sqlite").exists()
    assert manager.pause(["/global_scheduler"])[0].ok
    answer = graph.ros.call(SubmitTarget, names.SUBMIT_TARGET_SERVICE, SubmitTarget.Request())
    assert not answer.accepted and "paused" in answer.reason
    assert manager.change("/global_scheduler", CLEANUP).state == "unconfigured"
    assert ledger_threads() == before  # the ledger closed, its worker gone
    assert manager.bring_up(["/global_scheduler"])[0].ok  # the same file opened again
