"""A real driver or weather station in place of the mocks: what tasched-night / -site start."""

from __future__ import annotations

import time

import pytest
from nodegraph import HORIZON as H
from nodegraph import OVERRIDES, node_params, site_plan
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from tasched_interfaces.msg import ObservationResult, SitePlan, TelescopeQueue, TelescopeStatus

from tasched_ros.core.config import load_run_config
from tasched_ros.core.errors import InputError
from tasched_ros.nodes.common import now_s
from tasched_ros.nodes.site_process import site_nodes, with_external_flag
from tasched_ros.nodes.site_scheduler import SiteScheduler
from tasched_ros.nodes.telescope_driver import TelescopeDriver
from tasched_ros.ros import names, qos
from tasched_ros.ros.harness import RosHarness, console_script, start_process, stop_process
from tasched_ros.ros.params import ParameterError
from tasched_ros.ros.timeconv import to_time_msg
from tasched_ros.supervisor.night import process_specs

pytestmark = pytest.mark.ros

CONFIG = load_run_config(None, OVERRIDES)
SITE = "subaru"
T1, T2 = "t1", "t2"


def test_night_starts_no_mock_for_external_telescopes_and_no_weather(tmp_path):
    full = {s.name: s for s in process_specs(CONFIG, "", OVERRIDES, tmp_path, 100.0)}
    cut = {s.name: s for s in process_specs(CONFIG, "", OVERRIDES, tmp_path, 100.0,
                                            external=["subaru/t1", "tug/t2"], weather=False)}
    assert set(full) - set(cut) == {"weather"}
    assert cut["site_subaru"].params["external_drivers"] == ["t1"]
    assert cut["site_tug"].params["external_drivers"] == ["t2"]
    assert "external_drivers" not in full["site_subaru"].params
    waits = [set(s.params["wait_for_nodes"]) for s in (full["sim_clock"], cut["sim_clock"])]
    assert waits[0] - waits[1] == {"/weather"}  # nor the drivers: a site process has one /clock
    # subscription for all its nodes, its scheduler's, made once its drivers exist
    assert "/subaru/site_scheduler" in waits[1] and "/global_scheduler" in waits[1]
    with pytest.raises(InputError, match="'subaru/t9'.*known: subaru/t1"):
        process_specs(CONFIG, "", OVERRIDES, tmp_path, 100.0, external=["subaru/t9"])


def test_site_process_leaves_external_telescopes_to_other_nodes(graph):
    params = node_params(Parameter("site", value="subaru"),
                         Parameter("external_drivers", value=["t2"]))
    nodes = site_nodes(graph.ros.context, params)
    try:
        assert [type(n) for n in nodes] == [SiteScheduler, TelescopeDriver]
        assert nodes[1].telescope.name == "t1"
    finally:
        for node in nodes:
            node.destroy_node()
    bad = node_params(Parameter("site", value="subaru"),
                      Parameter("external_drivers", value=["t7"]))
    with pytest.raises(ParameterError, match="external_drivers.*t7"):
        site_nodes(graph.ros.context, bad)
    assert with_external_flag(["tasched-site", "--external-drivers", "t1", "t2", "--ros-args",
                               "-p", "site:=subaru"]) == [
        "tasched-site", "--ros-args", "-p", "site:=subaru", "-p", "external_drivers:=[t1,t2]"]


def test_a_site_process_has_one_clock_subscription_and_every_node_its_time(graph):
    # tug: these nodes linger in discovery after their end, and the next test counts subaru's
    nodes = site_nodes(graph.ros.context, node_params(Parameter("site", value="tug")))
    try:
        clocks = [sum(s.topic_name == names.CLOCK_TOPIC for s in n.subscriptions) for n in nodes]
        assert clocks == [1, 0, 0]  # the scheduler's; its two drivers follow it
        for node in nodes:
            graph.ros.executor.add_node(node)
        t = H.start + 123.0
        graph.ros.wait_for(lambda: graph.set_time(t) or all(
            abs(now_s(n) - t) < 1e-6 for n in nodes), 10.0, "every node at the published time")
    finally:
        for node in nodes:
            graph.ros.executor.remove_node(node)
            node.destroy_node()


def test_a_standalone_driver_replaces_the_mock_of_tasched_site(ros_domain_id):
    """tasched-site --external-drivers t2 and a separate t2 driver process: queue and results."""
    params = ["-p", "use_sim_time:=true", "-p", f"overrides:={OVERRIDES!r}"]
    site_cmd = [console_script("tasched-site"), "--external-drivers", T2, "--ros-args",
                *params, "-p", f"site:={SITE}"]
    driver_cmd = [console_script("tasched-telescope-driver"), "--ros-args", *params,
                  "-r", f"__ns:=/{SITE}/{T2}", "-p", f"site:={SITE}", "-p", f"telescope:={T2}"]
    procs = [start_process(site_cmd, ros_domain_id), start_process(driver_cmd, ros_domain_id)]
    try:
        with RosHarness("external_probe", domain_id=ros_domain_id) as ros:
            queues = ros.collect(TelescopeQueue, names.queue_topic(SITE, T2),
                                 qos.TELESCOPE_QUEUE_QOS)
            status = ros.collect(TelescopeStatus, names.status_topic(SITE, T2),
                                 qos.TELESCOPE_STATUS_QOS)
            forwarded = ros.collect(ObservationResult, names.OBSERVATION_RESULTS_TOPIC,
                                    qos.OBSERVATION_RESULTS_QOS)
            clock = ros.node.create_publisher(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)
            ros.wait_for(lambda: clock.get_subscription_count() >= 2, 60,
                         "the site process (its scheduler and the t1 mock) and the external t2 "
                         "on /clock")
            ros.publisher(SitePlan, names.site_plan_topic(SITE), qos.SITE_PLAN_QOS).publish(
                site_plan())

            def queued() -> bool:  # /clock is best effort for its readers: say it until heard
                clock.publish(Clock(clock=to_time_msg(H.start)))
                return bool(queues and queues[-1].tasks)

            ros.wait_for(queued, 30, "a queue for t2")
            held = (queues[-1].epoch, queues[-1].revision)

            def taken() -> bool:  # stamped at the horizon start: t2 must have heard /clock too
                clock.publish(Clock(clock=to_time_msg(H.start)))
                return any((s.queue_epoch, s.queue_revision) == held for s in status)

            ros.wait_for(taken, 10, "the external driver taking it")
            drivers = [ns for n, ns in ros.node.get_node_names_and_namespaces()
                       if n == "telescope_driver"]
            assert drivers.count(f"/{SITE}/{T2}") == 1, drivers  # the external one, no mock
            assert f"/{SITE}/{T1}" in drivers  # the mock of t1 runs in the site process
            t = H.start
            while not any(r.telescope == T2 for r in forwarded) and t < H.end:
                t += 20.0
                clock.publish(Clock(clock=to_time_msg(t)))
                time.sleep(0.005)
            assert any(r.telescope == T2 for r in forwarded), "no t2 result forwarded"
            assert [p.poll() for p in procs] == [None, None]
    finally:
        for p in procs:
            stop_process(p)
