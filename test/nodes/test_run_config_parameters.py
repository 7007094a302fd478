"""Every run-config key is a ROS parameter of the node: set from a params file or a client."""

from __future__ import annotations

import pytest
from nodegraph import node_params
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, SetParameters
from rclpy.parameter import Parameter

from tasched_ros.nodes.global_scheduler import GlobalScheduler
from tasched_ros.nodes.sim_clock import SimClock
from tasched_ros.nodes.site_scheduler import SiteScheduler
from tasched_ros.ros import names
from tasched_ros.ros.params import ParameterError

SITE = "subaru"


def add_site(graph, *extra: Parameter):
    return graph.add(SiteScheduler, namespace=names.site_ns(SITE),
                     parameter_overrides=node_params(Parameter("site", value=SITE), *extra))


def set_remote(graph, node, name: str, value: ParameterValue):
    service = f"{node.get_fully_qualified_name()}/set_parameters"
    request = SetParameters.Request(parameters=[ParameterMsg(name=name, value=value)])
    return graph.ros.call(SetParameters, service, request).results[0]


def test_a_key_given_as_a_parameter_wins_over_the_config_file(graph):
    node = add_site(graph, Parameter("dispatch.n_reserve", value=5))
    assert node.config.dispatch.n_reserve == 5
    assert node.get_parameter("horizon.hours").value == 3  # from the overrides


def test_the_descriptor_carries_the_settings_doc_and_range(graph):
    node = add_site(graph)
    service = f"{node.get_fully_qualified_name()}/describe_parameters"
    got = graph.ros.call(DescribeParameters, service,
                         DescribeParameters.Request(names=["dispatch.n_reserve", "inputs.fields"]))
    reserve, fields = got.descriptors
    assert reserve.integer_range[0].from_value == 0
    assert "reserve" in reserve.description and not reserve.read_only
    assert fields.read_only and "field" in fields.description


def test_out_of_range_at_start_up_names_the_parameter(graph):
    with pytest.raises(ParameterError, match="dispatch.min_task_slots"):
        add_site(graph, Parameter("dispatch.min_task_slots", value=0))


def test_runtime_change_takes_effect_and_bad_or_read_only_ones_are_refused(graph):
    node = add_site(graph)
    ok = set_remote(graph, node, "dispatch.n_reserve",
                    ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=4))
    assert ok.successful and node.config.dispatch.n_reserve == 4
    bad = set_remote(graph, node, "dispatch.n_reserve",
                     ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=-1))
    assert not bad.successful and node.config.dispatch.n_reserve == 4
    frozen = set_remote(graph, node, "horizon.hours",
                        ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=12.0))
    assert not frozen.successful and "read-only" in frozen.reason
    assert node.config.horizon.hours == 3


def test_a_node_declares_only_the_sections_it_uses(graph):
    clock = graph.add(SimClock, parameter_overrides=node_params(sim_time=False))
    assert clock.has_parameter("horizon.start") and not clock.has_parameter("milp.mip_gap")
    site = add_site(graph)
    assert site.has_parameter("dispatch.n_reserve") and not site.has_parameter("milp.mip_gap")


def test_the_global_scheduler_plans_with_a_milp_setting_changed_at_run_time(graph):
    node = graph.add(GlobalScheduler, parameter_overrides=node_params())
    ok = set_remote(graph, node, "milp.time_limit_s",
                    ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=7.5))
    assert ok.successful and node.loop.planner.milp_config.time_limit_s == 7.5
