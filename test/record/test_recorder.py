"""The bag of a hand-driven graph, read back by two independent readers.

The publisher process counts what it sends; the bag must hold exactly that, per topic, decoded
by rosbags (AnyReader, from the bag's own definitions) and by the ``mcap`` library with
``mcap-ros2-support`` (no rosbags, no tasched_interfaces involved): the latched plan sent
before the recorder started, the best-effort topic, the latched topic a best-effort publisher
joins (re-subscribed), the topic that appeared mid-run.
"""

from __future__ import annotations

import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from tasched_ros.record.bag_reader import list_topics, read_messages

from .graph_publisher import N_MIXED, N_PLANS, N_RESULTS, T0_NS, TOPICS

pytestmark = pytest.mark.ros


def mcap_messages(bag):
    """(channel, message, decoded) of every message, by the mcap library alone."""
    (path,) = bag.glob("*.mcap")
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        yield from ((ch, m, d) for _, ch, m, d in reader.iter_decoded_messages())


def test_recorder_closes_the_bag_on_sigint(recorded):
    assert recorded.recorder_status == 0, recorded.recorder_log
    assert (recorded.bag / "metadata.yaml").is_file()


def test_metadata_is_a_rosbag2_v9_mcap_bag_with_the_published_counts(recorded):
    info = yaml.safe_load((recorded.bag / "metadata.yaml").read_text())
    info = info["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    for topic in TOPICS:
        assert topics[topic]["message_count"] == recorded.sent[topic], topic
        assert topics[topic]["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    plan_qos = topics["/site_a/site_plan"]["topic_metadata"]["offered_qos_profiles"]
    assert [q["durability"] for q in plan_qos] == ["transient_local"]
    assert info["message_count"] == sum(t["message_count"] for t in topics.values())


def test_rosbags_reader_decodes_every_message_and_counts_match(recorded):
    messages = list(read_messages(recorded.bag))
    counts = Counter(m.topic for m in messages)
    assert {t: counts[t] for t in TOPICS} == {t: recorded.sent[t] for t in TOPICS}
    plans = [m.msg.plan_id for m in messages if m.topic == "/site_a/site_plan"]
    assert plans == [f"p{k}" for k in range(N_PLANS)]  # p0 was latched before the recorder
    results = [m.msg.task_id for m in messages if m.topic == "/late/result"]
    assert results == [f"t{k}" for k in range(N_RESULTS)]
    mixed = [m.msg.status[0].name for m in messages if m.topic == "/mixed"]
    assert mixed == [f"{kind}_{k}" for kind in ("latched", "be") for k in range(N_MIXED)]
    topics = list_topics(recorded.bag)
    assert topics["/site_a/site_plan"].latched and not topics["/diag_be"].latched


def test_mcap_library_decodes_every_message_with_the_embedded_schemas(recorded):
    counts: Counter[str] = Counter()
    for channel, message, decoded in mcap_messages(recorded.bag):
        counts[channel.topic] += 1
        assert decoded is not None
        assert message.publish_time <= message.log_time
        if channel.topic == "/late/result":
            assert decoded.task_id == f"t{decoded.field_id}"
    assert {t: counts[t] for t in TOPICS} == {t: recorded.sent[t] for t in TOPICS}


def test_schemas_are_ros2msg_and_qos_is_in_the_channels(recorded):
    (path,) = recorded.bag.glob("*.mcap")
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    plan = next(c for c in summary.channels.values() if c.topic == "/site_a/site_plan")
    assert summary.schemas[plan.schema_id].name == "tasched_interfaces/msg/SitePlan"
    assert "transient_local" in plan.metadata["offered_qos_profiles"]


def test_times_are_on_the_ros_clock(recorded):
    """Sim time: every log time is on the publisher's /clock (2026), none at 0 or wall time."""
    clock = [m for m in read_messages(recorded.bag, {"/clock"})]
    last = max(m.msg.clock.sec for m in clock) * 10**9
    for m in read_messages(recorded.bag, set(TOPICS)):
        assert T0_NS < m.t_ns <= last, (m.topic, m.t_ns)


def test_recorder_refuses_an_existing_bag_folder_by_parameter(tmp_path):
    (tmp_path / "bag").mkdir()
    proc = subprocess.run(
        [str(Path(sys.executable).parent / "tasched-bag-recorder"), "--ros-args", "-p",
         f"output:={tmp_path / 'bag'}"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "invalid parameter 'output'" in proc.stderr and "exists already" in proc.stderr
