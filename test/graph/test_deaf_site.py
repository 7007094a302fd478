"""A site that hears nothing knows it: it pulls its plan, or asks its supervisor for a restart.

Real processes on the two-site test night. Cerro Tololo's site process is started deaf on
purpose, through a ROS remapping: its plan subscription reads a topic nobody publishes (it must
pull the plan from the global scheduler and still dispatch it from the horizon start), or its
/clock subscriptions do (its ROS time never moves while the global's heartbeat does: it must
exit with the restart status). The supervisor's side: ``tasched-night`` starts a process that
exited that way again, once, its log going on in the same file, and lists it in night.json.
"""

from __future__ import annotations

import json
import os
import signal
import stat
import time
from dataclasses import replace
from pathlib import Path

import pytest
from rosgraph_msgs.msg import Clock
from tasched_interfaces.msg import TelescopeQueue

from tasched_ros.core.config import load_run_config
from tasched_ros.ros import names, qos
from tasched_ros.ros.harness import RosHarness
from tasched_ros.ros.liveness import EXIT_RESTART
from tasched_ros.ros.timeconv import from_time_msg
from tasched_ros.supervisor import accounting
from tasched_ros.supervisor.night import (
    Night,
    ProcessSpec,
    child_environment,
    node_command,
    parse_args,
    process_specs,
    write_params,
)
from tasched_ros.supervisor.procgroup import ProcessGroup
from tasched_ros.supervisor.restarts import (
    DEAF_AFTER_S,
    GLOBAL_PROCESS,
    Restart,
    RestartPolicy,
)

pytestmark = pytest.mark.ros
SPEED = 500.0  # the 3 h horizon lasts ~22 s wall
# the plan-pull night runs to its end, so at 2000x (~6 s wall); the pull (1-2 s wall after the
# plan: two looks at the heartbeat) comes while the clock holds for the deaf site's report, up
# to PULL_HOLD_S, and the first slots go by in 0.15 s wall each after that
PULL_SPEED = 2000.0
PULL_HOLD_S = 4.0
CLOCK_RATE_HZ = 10.0  # as tasched-night: at 50 Hz every node wakes 50 times a wall second
DEAF = "cerro_tololo"
HARNESS_NODE = "/deaf_site_test"


def run_graph(pair_config: Path, run: Path, domain_id: int, deaf_args: list[str],
              clock_hears_deaf: bool, until, deaf_params: dict | None = None,
              speed: float = SPEED, report_timeout_s: float = 2.0,
              extra_waits: tuple[str, ...] = ()) -> dict:
    """The pair night with Cerro Tololo's process started with ``deaf_args``; what was seen.

    ``extra_waits``: more nodes the clock's start waits for (one that never comes holds it).
    """
    config = load_run_config(pair_config)
    specs = {s.name: s for s in process_specs(config, str(pair_config), [], run, speed,
                                              clock_rate_hz=CLOCK_RATE_HZ, watcher=HARNESS_NODE)}
    # a deaf site may not report the plan at the horizon start: the clock goes on without it;
    # a site remapped off /clock is not waited for
    waits = [n for n in specs["sim_clock"].params["wait_for_nodes"]
             if clock_hears_deaf or n != f"{names.site_ns(DEAF)}/{names.SITE_SCHEDULER_NODE}"]
    specs["sim_clock"] = replace(specs["sim_clock"], params={
        **specs["sim_clock"].params, "wait_for_nodes": [*waits, *extra_waits],
        "site_report_timeout_s": report_timeout_s})
    deaf = f"site_{DEAF}"
    specs[deaf] = replace(specs[deaf], params={**specs[deaf].params, **(deaf_params or {})})
    group = ProcessGroup(child_environment(domain_id), run / "logs")
    seen: dict[str, object] = {"horizon": config.horizon_at(0), "run": run}
    try:
        with RosHarness(HARNESS_NODE[1:]) as ros:
            # counts as the supervisor's /clock subscription
            seen["clock"] = ros.collect(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)
            seen["queues"] = ros.collect(TelescopeQueue, names.queue_topic(DEAF, "t1"),
                                         qos.TELESCOPE_QUEUE_QOS)
            for spec in specs.values():
                write_params(spec, run / "params")
                extra = deaf_args if spec.name == deaf else []
                group.start(spec.name, node_command(spec, run / "params", extra))
            ros.wait_for(lambda: until(group), 90.0, "the end of the scenario")
    finally:
        group.stop(grace_s=3.0)
    seen["statuses"] = {c.name: c.proc.returncode for c in group.children}
    seen["deaf_log"] = (run / "logs" / f"{deaf}.log").read_text(errors="replace")
    return seen


def test_a_site_whose_plan_topic_never_delivers_pulls_the_plan_in_time(
        pair_config, tmp_path, ros_domain_id):
    seen = run_graph(pair_config, tmp_path / "run", ros_domain_id,
                     ["-r", f"{names.site_plan_topic(DEAF)}:=/nowhere"], clock_hears_deaf=True,
                     until=lambda group: "global_scheduler" in group.exited(),
                     speed=PULL_SPEED, report_timeout_s=PULL_HOLD_S)
    assert seen["statuses"]["global_scheduler"] == 0
    assert "pulling the plan from the global scheduler" in seen["deaf_log"], seen["deaf_log"]
    horizon = seen["horizon"]
    first = seen["queues"][0]
    assert first.tasks and from_time_msg(first.header.stamp) < horizon.start + horizon.block_s
    accounts = {a.site: a for a in accounting.account(seen["run"] / "ledger.sqlite")}
    assert accounts[DEAF].planned_blocks > 0
    assert accounts[DEAF].with_result == accounts[DEAF].planned_blocks  # as if it had heard


def test_a_site_that_hears_no_clock_asks_for_a_restart(pair_config, tmp_path, ros_domain_id):
    # Cerro Tololo's scheduler and two drivers hear no /clock: the clock waits for the rest
    seen = run_graph(pair_config, tmp_path / "run", ros_domain_id,
                     ["-r", f"{names.CLOCK_TOPIC}:=/no_clock"], clock_hears_deaf=False,
                     until=lambda group: f"site_{DEAF}" in group.exited(),
                     deaf_params={"deaf_after_s": 3.0})
    assert seen["statuses"][f"site_{DEAF}"] == EXIT_RESTART, seen["deaf_log"]
    assert "requesting a restart" in seen["deaf_log"]
    assert "ROS time stuck at 0" in seen["deaf_log"]


# Each a way the graph stops seeing a site, made by remapping its endpoints (a discovery server
# that lost a site's endpoints did each of these: docs/performance.md, session 10): the
# remappings, and what the site's log must give as its reason for the restart.
UNSEEN = {
    # the clock waits for its /clock subscription, which reads another topic, and names it
    # on /sim_clock/waiting_for
    "the waiting clock does not see it": (
        [f"{names.CLOCK_TOPIC}:=/no_clock"], ["the sim clock has waited"]),
    # no /clock, no waiting list, no heartbeat, no plan service: nothing of the graph reaches
    # it (a site that hears the heartbeat is the case of the unanswered pulls below)
    "it hears nothing before the start": (
        [f"{names.CLOCK_TOPIC}:=/no_clock", f"{names.CLOCK_WAITING_TOPIC}:=/no_list",
         f"{names.HEARTBEAT_TOPIC}:=/no_heartbeat",
         f"{names.GLOBAL_GET_SITE_PLAN_SERVICE}:=/no_plans"],
        ["no /clock in", "since activation"]),
    # no plan on the topic, and its pulls go to no server: the heartbeat keeps naming a plan
    "its pulls go unanswered while it hears the heartbeat": (
        [f"{names.site_plan_topic(DEAF)}:=/nowhere",
         f"{names.GLOBAL_GET_SITE_PLAN_SERVICE}:=/no_plans"],
        ["get_site_plan unanswered for", "while the global scheduler's heartbeat is heard"]),
    # its reports reach nobody; the heartbeat it hears leaves it out of heard_sites
    "the global does not hear its reports": (
        [f"{names.site_report_topic(DEAF)}:=/nowhere"],
        ["left this site out of the sites it hears"]),
}


@pytest.mark.parametrize("case", sorted(UNSEEN))
def test_a_site_the_graph_does_not_see_asks_for_a_restart(case, pair_config, tmp_path,
                                                          ros_domain_id):
    remaps, reasons = UNSEEN[case]
    seen = run_graph(pair_config, tmp_path / "run", ros_domain_id,
                     [arg for rule in remaps for arg in ("-r", rule)], clock_hears_deaf=True,
                     until=lambda group: f"site_{DEAF}" in group.exited(),
                     deaf_params={"deaf_after_s": 3.0})
    assert seen["statuses"][f"site_{DEAF}"] == EXIT_RESTART, seen["deaf_log"]
    for reason in reasons:
        assert reason in seen["deaf_log"], seen["deaf_log"]


def test_a_healthy_site_waits_for_a_late_clock_without_a_restart(
        pair_config, tmp_path, ros_domain_id):
    # the clock waits for a node that never comes: the sites hear its list (not named), pull,
    # and are answered, so they wait -- as they must for a slow start on a loaded machine
    deadline = time.monotonic() + 15.0  # 2 x deaf_after_s + pull timeout, twice over
    exited: dict[str, int] = {}

    def until(group) -> bool:
        exited.update(group.exited())
        return bool(exited) or time.monotonic() > deadline

    seen = run_graph(pair_config, tmp_path / "run", ros_domain_id, [], clock_hears_deaf=True,
                     until=until, deaf_params={"deaf_after_s": 3.0},
                     extra_waits=("/nobody/site_scheduler",))
    assert exited == {}, seen["deaf_log"]  # every process still running at the deadline
    assert "no /clock" in seen["deaf_log"] and "pulled: the global scheduler" in seen["deaf_log"]
    assert "requesting a restart" not in seen["deaf_log"]


def test_tasched_night_restarts_a_process_that_asks_for_it_once(pair_config, tmp_path):
    night = Night(parse_args(["--config", str(pair_config), "--out", str(tmp_path / "run"),
                              "--exec", "--no-bag"]))
    night.global_name = "global_scheduler"
    script = tmp_path / "asks_once.sh"  # exits 75 on its first run, 0 on its second
    script.write_text(f"#!/bin/sh\nif [ -e {tmp_path}/ran ]; then echo second; exit 0; fi\n"
                      f"touch {tmp_path}/ran; echo first; exit {EXIT_RESTART}\n")
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    spec = ProcessSpec(f"site_{DEAF}", str(script), {})
    night.specs = [spec]
    write_params(spec, night.folder / "params")
    night.launch(spec, fork=False)
    exited = RosHarness.wait_for(night.group.exited, 10.0, "the first run")
    assert exited == {spec.name: EXIT_RESTART}
    assert night.restart_requested(spec.name, EXIT_RESTART)
    exited = RosHarness.wait_for(night.group.exited, 10.0, "the second run")
    assert exited == {spec.name: 0}
    assert not night.restart_requested(spec.name, EXIT_RESTART)  # only once
    assert not night.restart_requested(spec.name, 1)
    night.record(None)
    restarts = json.loads((night.folder / "night.json").read_text())["restarts"]
    assert [(r["process"], r["status"]) for r in restarts] == [(spec.name, EXIT_RESTART)]
    log = (night.folder / "logs" / f"{spec.name}.log").read_text().split()
    assert log == ["first", "second"]  # the restart's log goes on in the same file


def test_the_restart_policy_restarts_killed_schedulers_and_any_asker_once_per_cause(tmp_path):
    """The policy tasched-night and the graph benches share (supervisor/restarts.py)."""
    policy = RestartPolicy()
    for name in ("sim_clock", "weather", "bag_recorder"):  # killed: it would start over
        assert not policy.allows(name, -9)
        assert policy.allows(name, -signal.SIGALRM)  # its own alarm: its creation hung
    assert not policy.allows("site_alma", 0) and not policy.allows("site_alma", 1)
    group = ProcessGroup(dict(os.environ), tmp_path / "logs")
    launched: list[tuple[str, list[str]]] = []
    for name, status in (("site_alma", EXIT_RESTART), (GLOBAL_PROCESS, -9)):
        group.start(name, ["/bin/sh", "-c", "exit 0"])
        RosHarness.wait_for(lambda name=name: name in group.exited(), 10.0, name)
        assert policy.allows(name, status)
        restart = policy.restart(group, name, status, 1.234,
                                 lambda extra, name=name: launched.append((name, list(extra))))
        assert restart == Restart(name, status, 1.23) and name not in group.exited()
    assert launched == [("site_alma", []),  # a restarted global is told to judge its hearing
                        (GLOBAL_PROCESS, ["-p", f"deaf_after_s:={DEAF_AFTER_S}"])]
    assert not policy.allows("site_alma", EXIT_RESTART)  # once per cause ...
    assert policy.allows("site_alma", -9) and not policy.allows(GLOBAL_PROCESS, -15)  # ... each
    assert [r.why() for r in policy.restarts] == [
        f"asked for a restart (exit status {EXIT_RESTART})", "was killed by signal 9"]
