"""The recorder's parts without DDS: QoS choice, the ROS timeline, type hashes, cut files."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest
import yaml
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.typesys import Stores, get_typestore

from tasched_ros.core.config import load_run_config
from tasched_ros.nodes.bag_recorder import RosTimeline, serves, subscription_qos
from tasched_ros.record.bag_reader import BagError, read_messages
from tasched_ros.record.bag_writer import BagWriter
from tasched_ros.record.repair import repair, scan
from tasched_ros.record.typestore import BagTypes, UnknownTypeError
from tasched_ros.ros import qos
from tasched_ros.ros.bag_types import replay_qos, to_bag_qos
from tasched_ros.supervisor.night import parse_args, process_specs

LATCHED = qos.latched()
STREAM = qos.reliable_stream(10)
BEST_EFFORT = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
CLOCK = get_typestore(Stores.ROS2_JAZZY)


def test_subscription_qos_serves_every_publisher():
    assert subscription_qos([LATCHED, LATCHED]).durability == DurabilityPolicy.TRANSIENT_LOCAL
    mixed = subscription_qos([LATCHED, STREAM])
    assert mixed.durability == DurabilityPolicy.VOLATILE
    assert mixed.reliability == ReliabilityPolicy.RELIABLE
    assert subscription_qos([STREAM, BEST_EFFORT]).reliability == ReliabilityPolicy.BEST_EFFORT
    for offered in ([LATCHED], [STREAM], [BEST_EFFORT], [LATCHED, BEST_EFFORT]):
        chosen = subscription_qos(offered)
        assert all(serves(p, chosen) for p in offered)
    assert not serves(BEST_EFFORT, subscription_qos([LATCHED]))
    assert not serves(STREAM, subscription_qos([LATCHED]))


def test_ros_timeline_gives_the_ros_time_current_at_a_wall_instant():
    line = RosTimeline(size=3)
    for wall, ros in ((10, 100), (20, 100), (30, 200), (40, 300), (50, 400)):
        line.note(wall, ros)
    assert line.at(45) == 300 and line.at(50) == 400 and line.at(99) == 400
    assert line.at(0) == 200  # older than the kept samples: the oldest kept


def test_recorded_qos_is_rosbag2_v9_vocabulary_and_replays_latched():
    recorded = to_bag_qos(LATCHED)
    assert recorded.durability.name == "TRANSIENT_LOCAL" and recorded.depth == 1
    infinite = to_bag_qos(QoSProfile(depth=1, deadline=Duration(nanoseconds=2**63 - 1)))
    assert (infinite.deadline.sec, infinite.deadline.nsec) == (9223372036, 854775807)
    again = replay_qos([recorded])
    assert again.durability == DurabilityPolicy.TRANSIENT_LOCAL and again.depth == 1
    assert replay_qos([to_bag_qos(BEST_EFFORT)]).durability == DurabilityPolicy.VOLATILE


@pytest.mark.parametrize("name", sorted(p.stem for p in (Path(sys.prefix) / "share" /
                                                          "tasched_interfaces" / "msg")
                                        .glob("*.msg")))
def test_embedded_definitions_hash_as_rosidl_does(name):
    """RIHS01 from the definition we embed == the hash rosidl generated for the type."""
    share = Path(sys.prefix) / "share" / "tasched_interfaces" / "msg"
    generated = json.loads((share / f"{name}.json").read_text())["type_hashes"][0]
    msgdef, rihs01 = BagTypes().definition(f"tasched_interfaces/msg/{name}")
    assert rihs01 == generated["hash_string"]
    assert msgdef.startswith(("std_msgs/", "string", "int", "uint", "float", "bool",
                              "builtin_interfaces", "tasched_interfaces"))


def test_unknown_types_are_refused_by_name():
    with pytest.raises(UnknownTypeError, match="no_such_pkg"):
        BagTypes().ensure("no_such_pkg/msg/Thing")
    with pytest.raises(UnknownTypeError, match="not a message type"):
        BagTypes().ensure("tasched_interfaces/srv/Replan")


def write_clock_bag(path: Path, n: int, flush_every: int) -> None:
    cls, time_cls = CLOCK.types["rosgraph_msgs/msg/Clock"], CLOCK.types[
        "builtin_interfaces/msg/Time"]
    with BagWriter(path) as bag:
        conn = bag.add_topic("/clock", "rosgraph_msgs/msg/Clock", [to_bag_qos(STREAM)])
        for k in range(1, n + 1):
            raw = CLOCK.serialize_cdr(cls(clock=time_cls(sec=k, nanosec=0)),
                                      "rosgraph_msgs/msg/Clock")
            bag.write(conn, k * 10**9, k * 10**9 - 1, bytes(raw))
            if k % flush_every == 0:
                bag.flush()


def test_a_file_cut_anywhere_repairs_to_its_complete_chunks(tmp_path):
    write_clock_bag(tmp_path / "whole", 500, flush_every=100)
    info = yaml.safe_load((tmp_path / "whole" / "metadata.yaml").read_text())
    assert info["rosbag2_bagfile_information"]["message_count"] == 500
    data = (tmp_path / "whole" / "whole.mcap").read_bytes()
    kept = []
    for cut in range(40, len(data), max(1, len(data) // 17)):
        bag = tmp_path / f"cut{cut}"
        bag.mkdir()
        (bag / f"cut{cut}.mcap").write_bytes(data[:cut])
        with pytest.raises(BagError, match="repair"):
            next(read_messages(bag))
        found = scan(bag / f"cut{cut}.mcap")
        assert not found.closed and found.messages % 100 == 0  # whole chunks only
        kept.append(found.messages)
        if not found.topics:  # cut before the first chunk: nothing to keep, said so
            with pytest.raises(BagError, match="no readable MCAP channel"):
                repair(bag)
            continue
        repaired = repair(bag)
        assert repaired.closed and repaired.messages == found.messages
        times = [m.t_ns for m in read_messages(bag)]
        assert times == [k * 10**9 for k in range(1, found.messages + 1)]
        shutil.rmtree(bag)
    assert kept == sorted(kept) and kept[-1] == 500 and 0 in kept


def test_night_starts_the_recorder_first_unless_no_bag(tmp_path):
    config = load_run_config(None, ["inputs.site_set=n2", "inputs.fields=100"])
    with_bag = process_specs(config, "", [], tmp_path, 2000.0, bag_dir=tmp_path / "bag")
    without = process_specs(config, "", [], tmp_path, 2000.0)
    assert with_bag[0].executable == "tasched-bag-recorder"
    assert with_bag[0].params == {"use_sim_time": True, "output": str(tmp_path / "bag")}
    assert [s.name for s in with_bag[1:]] == [s.name for s in without]
    clocks = [{s.name: s.params for s in specs}["sim_clock"]["wait_for_nodes"]
              for specs in (with_bag, without)]
    assert set(clocks[0]) - set(clocks[1]) == {"/bag_recorder"}  # the clock waits for it too
    assert parse_args(["--no-bag"]).no_bag and not parse_args([]).no_bag
