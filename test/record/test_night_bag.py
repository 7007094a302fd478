"""The bag ``tasched-night`` records by default: every topic of the graph, decodable anywhere.

One small night (2 sites x 2 telescopes, 100 fields, one 5 h horizon at 2000x) through the
whole graph. Its bag must hold every kind of topic, decode completely with
rosbags and with the mcap library (same counts as metadata.yaml), mark the latched topics as
latched, and hold every result of the night's ledger -- the publishing side's record of what was
observed -- on /observation_results and on the telescopes' own result topics.
"""

from __future__ import annotations

import sqlite3
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from tasched_ros.record.bag_reader import list_topics, read_messages

pytestmark = pytest.mark.ros
NIGHT = str(Path(sys.executable).parent / "tasched-night")
LATCHED = ("site_plan", "site_report", "queue", "status")


@pytest.fixture(scope="module")
def night_run(tmp_path_factory, ros_domain_id):
    out = tmp_path_factory.mktemp("night") / "run"
    proc = subprocess.run(
        [NIGHT, "--set", "inputs.site_set=n2", "--set", "inputs.fields=100", "--out", str(out),
         # Subaru's night ends within it (15:15 UTC), TUG's begins (17:45): every topic kind
         "--set", "horizon.start=2026-03-20T14:00:00Z", "--set", "horizon.hours=5",
         "--domain-id", str(ros_domain_id), "--no-report"],  # the bag only
        capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "bag/" in proc.stdout
    return out


def ledger_results(run: Path) -> dict[str, int]:
    with sqlite3.connect(run / "ledger.sqlite") as db:
        return dict(db.execute("SELECT task_id, outcome FROM observations"))


def test_the_bag_holds_every_kind_of_topic_of_the_graph(night_run):
    topics = list_topics(night_run / "bag")
    sites = sorted(t.split("/")[1] for t in topics if t.endswith("/site_plan"))
    assert len(sites) == 2
    expected = {"/clock", "/plan_statistics", "/observation_results", "/diagnostics"}
    for site in sites:
        expected |= {f"/{site}/{k}" for k in ("site_plan", "site_report", "conditions")}
        expected |= {f"/{site}/t{n}/{k}" for n in (1, 2) for k in ("queue", "status", "result")}
    assert expected <= set(topics), sorted(expected - set(topics))
    assert all(topics[t].count > 0 for t in expected), {t: topics[t].count for t in expected}
    for name, topic in topics.items():
        if name.rsplit("/", 1)[-1] in LATCHED or name == "/plan_statistics":
            assert topic.latched, name


def test_both_readers_decode_every_message_and_agree_with_metadata(night_run):
    bag = night_run / "bag"
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    meta = {t["topic_metadata"]["name"]: t["message_count"]
            for t in info["topics_with_message_count"]}
    by_rosbags = Counter(m.topic for m in read_messages(bag))
    (path,) = bag.glob("*.mcap")
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        by_mcap = Counter(ch.topic for _, ch, _, d in reader.iter_decoded_messages()
                          if d is not None)
    assert by_rosbags == by_mcap == Counter({t: n for t, n in meta.items() if n})


def test_every_ledger_result_is_in_the_bag(night_run):
    ledger = ledger_results(night_run)
    assert ledger, "the night observed nothing: no test"
    bag = night_run / "bag"
    forwarded = {m.msg.task_id: m.msg.outcome
                 for m in read_messages(bag, {"/observation_results"})}
    assert forwarded.keys() == ledger.keys()
    assert all(forwarded[t] == outcome for t, outcome in ledger.items())
    telescopes = [t for t in list_topics(bag) if t.endswith("/result")]
    reported = {m.msg.task_id for m in read_messages(bag, set(telescopes))}
    assert reported == ledger.keys()
    with sqlite3.connect(night_run / "ledger.sqlite") as db:
        plans = {row[0] for row in db.execute("SELECT plan_id FROM plans")}
    assert {m.msg.plan_id for m in read_messages(bag, {"/plan_statistics"})} == plans
