"""A real driver or weather station in place of the mocks: what tasched-night / -site start."""

from __future__ import annotations

import pytest
from nodegraph import OVERRIDES, node_params
from rclpy.parameter import Parameter

from tasched_ros.core.config import load_run_config
from tasched_ros.core.errors import InputError
from tasched_ros.nodes.site_process import site_nodes, with_external_flag
from tasched_ros.nodes.site_scheduler import SiteScheduler
from tasched_ros.nodes.telescope_driver import TelescopeDriver
from tasched_ros.ros.params import ParameterError
from tasched_ros.supervisor.night import process_specs

pytestmark = pytest.mark.ros

CONFIG = load_run_config(None, OVERRIDES)


def test_night_starts_no_mock_for_external_telescopes_and_no_weather(tmp_path):
    full = {s.name: s for s in process_specs(CONFIG, "", OVERRIDES, tmp_path, 100.0)}
    cut = {s.name: s for s in process_specs(CONFIG, "", OVERRIDES, tmp_path, 100.0,
                                            external=["subaru/t1", "tug/t2"], weather=False)}
    assert set(full) - set(cut) == {"weather"}
    assert cut["site_subaru"].params["external_drivers"] == ["t1"]
    assert cut["site_tug"].params["external_drivers"] == ["t2"]
    assert "external_drivers" not in full["site_subaru"].params
    waits = [s.params["wait_for_subscribers"] for s in (full["sim_clock"], cut["sim_clock"])]
    assert waits[0] - waits[1] == 3  # two drivers and the weather node are not waited for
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
