"""Readers that match a results writer late still get what it sent: the recorder, the global.

At 2000x the first block's results come a second after the clock starts, and the recorder
(which subscribes to the topics it finds) can match a site's publisher later than that: a
fresh-clone CI run's bag lacked Subaru's first block. The results' writers therefore keep
their history (transient_local, depth 1000) and the recorder, asking for history where every
publisher offers it, gets it on matching. Here the real site scheduler's and mock driver's
publishers send before any recorder exists, then one starts. The global scheduler reads
/observation_results the same way: a restarted site's first results (a killed site's cut
exposures, reported ABORTED 20 ms after its restart, before the global had matched the new
process: a fresh-clone CI run lost both) reach it from the site's history.
"""

from __future__ import annotations

import pytest
from nodegraph import SITE, node_params
from rclpy.parameter import Parameter
from tasched_interfaces.msg import ObservationResult

from tasched_ros.nodes.bag_recorder import BagRecorder
from tasched_ros.nodes.global_scheduler import GlobalScheduler
from tasched_ros.nodes.site_scheduler import SiteScheduler
from tasched_ros.nodes.telescope_driver import TelescopeDriver
from tasched_ros.record.bag_reader import read_messages
from tasched_ros.ros import names

pytestmark = pytest.mark.ros
TEL = SITE.telescopes[0].name
SENT = [f"early/{k}" for k in range(5)]


def test_results_sent_before_the_recorder_started_are_in_its_bag(graph, tmp_path):
    site = graph.add(SiteScheduler, namespace=names.site_ns(SITE.name),
                     parameter_overrides=node_params(Parameter("site", value=SITE.name)))
    driver = graph.add(TelescopeDriver, namespace=names.telescope_ns(SITE.name, TEL),
                       parameter_overrides=node_params(Parameter("site", value=SITE.name),
                                                       Parameter("telescope", value=TEL)))
    for task_id in SENT:
        site.forward_pub.publish(ObservationResult(task_id=task_id, site=SITE.name))
        driver.result_pub.publish(ObservationResult(task_id=task_id, site=SITE.name))
    topics = (names.OBSERVATION_RESULTS_TOPIC, names.result_topic(SITE.name, TEL))
    bag = tmp_path / "bag"
    recorder = BagRecorder(context=graph.ros.context,
                           parameter_overrides=[Parameter("output", value=str(bag))])
    graph.ros.executor.add_node(recorder)
    try:
        graph.ros.wait_for(lambda: all(t in recorder.recordings
                                       and recorder.recordings[t].count >= len(SENT)
                                       for t in topics), 20, "the history of both topics")
    finally:
        graph.ros.executor.remove_node(recorder)
        recorder.destroy_node()
    for topic in topics:
        got = [m.msg.task_id for m in read_messages(bag, {topic})]
        assert [t for t in got if t in SENT] == SENT, (topic, got)


def test_results_sent_before_the_global_scheduler_matched_them_reach_it(graph):
    site = graph.add(SiteScheduler, namespace=names.site_ns(SITE.name),
                     parameter_overrides=node_params(Parameter("site", value=SITE.name)))
    for task_id in SENT:
        site.forward_pub.publish(ObservationResult(task_id=task_id, site=SITE.name))
    late = graph.add(GlobalScheduler, parameter_overrides=node_params())

    def heard() -> int:  # stored or refused: no plan sent these blocks, so refused here
        return late.n_results + late.diagnostics.rejected["observation_results"]

    graph.ros.wait_for(lambda: heard() >= len(SENT), 20, "the site's history")
