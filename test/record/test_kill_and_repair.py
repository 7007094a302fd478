"""A recorder killed with SIGKILL: its bag is readable up to the last flushed chunk after repair.

``tasched-bag info`` tells an unclosed bag from a closed one; ``tasched-bag repair`` rewrites it
and both readers then read it. The recorder flushes every 0.3 s and is killed 1.5 s after the
last result was sent, so every message of the finished topics must have survived.
"""

from __future__ import annotations

import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from tasched_ros.record.bag_reader import BagError, read_messages

from .graph_publisher import TOPICS

pytestmark = pytest.mark.ros
BAG_CLI = str(Path(sys.executable).parent / "tasched-bag")
FINISHED = [t for t in TOPICS if t != "/clock"]  # the clock kept running after the kill


def bag_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([BAG_CLI, *args], capture_output=True, text=True, timeout=60)


def test_a_killed_bag_has_no_metadata_and_the_reader_says_what_to_do(killed):
    assert killed.recorder_status == -9
    assert not (killed.bag / "metadata.yaml").exists()
    with pytest.raises(BagError, match="tasched-bag repair"):
        next(read_messages(killed.bag))


def test_info_reports_a_bag_that_was_not_closed(killed):
    proc = bag_cli("info", str(killed.bag))
    assert proc.returncode == 0, proc.stderr
    assert "NOT CLOSED" in proc.stdout
    assert "/late/result" in proc.stdout


def test_repair_keeps_every_flushed_message_and_both_readers_read_it(killed):
    proc = bag_cli("repair", str(killed.bag))
    assert proc.returncode == 0, proc.stderr
    assert "rewritten" in proc.stdout and "-- closed" in proc.stdout
    counts = Counter(m.topic for m in read_messages(killed.bag))
    assert {t: counts[t] for t in FINISHED} == {t: killed.sent[t] for t in FINISHED}
    assert 0 < counts["/clock"] <= killed.sent["/clock"]
    (path,) = killed.bag.glob("*.mcap")
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        by_mcap = Counter(ch.topic for _, ch, _, _ in reader.iter_decoded_messages())
    assert by_mcap == counts
    again = bag_cli("repair", str(killed.bag))
    assert again.returncode == 0 and "nothing to repair" in again.stdout


def test_bag_cli_refuses_a_path_that_is_no_bag(tmp_path):
    proc = bag_cli("info", str(tmp_path / "nothing"))
    assert proc.returncode == 2
    assert "does not exist" in proc.stderr
    (tmp_path / "x.mcap").write_bytes(b"not an mcap file")
    proc = bag_cli("repair", str(tmp_path))
    assert proc.returncode == 2 and "no readable MCAP channel" in proc.stderr
