"""The message contract, without DDS: enums match the core, every field is documented, names
and QoS match docs/interfaces.md, the packages validate and install where ROS looks for them.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from tasched_interfaces import msg as tmsg
from tasched_interfaces import srv as tsrv

from tasched_ros.core import model
from tasched_ros.ros import convert, names, qos
from tasched_ros.ros.timeconv import (
    from_time_msg,
    ns_to_time_msg,
    time_msg_to_ns,
    to_time_msg,
)

ROOT = Path(__file__).resolve().parents[2]
MSG_DEFS = ROOT / "msg_defs"


@pytest.mark.parametrize(
    ("enum", "msg_type", "prefix"),
    [
        (model.Mode, tmsg.SchedulingBlock, "MODE_"),
        (model.Mode, tmsg.ObservationTask, "MODE_"),
        (model.Outcome, tmsg.ObservationResult, ""),
        (model.SolveStatus, tmsg.PlanStatistics, ""),
    ],
)
def test_constants_match_core_enums(enum, msg_type, prefix):
    for member in enum:
        assert getattr(msg_type, prefix + member.name) == member.value, member


def test_telescope_state_constants_agree():
    states = ["IDLE", "SLEWING", "EXPOSING", "FAULT", "OFFLINE", "CLOSED"]
    for value, name in enumerate(states):
        assert getattr(tmsg.TelescopeStatus, name) == value
        assert getattr(tsrv.SetTelescopeState.Request, name) == value


def _definition_files():
    return sorted(p for p in MSG_DEFS.rglob("*") if p.suffix in (".msg", ".srv", ".action"))


@pytest.mark.parametrize("path", _definition_files(), ids=lambda p: p.name)
def test_every_field_is_commented(path):
    undocumented = []
    for line in path.read_text().splitlines():
        code = line.split("#", 1)[0].strip()
        if not code or code == "---" or "=" in code:  # constants are documented by their block
            continue
        if "#" not in line:
            undocumented.append(code)
    assert undocumented == [], f"{path.name}: fields without a comment: {undocumented}"


def test_units_in_field_names():
    # float fields that carry a physical quantity end in a unit suffix
    plain_ok = {
        "priority",
        "score",
        "objective",
        "best_bound",
        "gap",
        "airmass",
        "cloud_fraction",
        "covered_probability",
        "progress",
        "limiting_mag_5sigma",
    }
    units = ("_deg", "_s", "_arcsec", "_mag_arcsec2", "_m_s", "_percent")
    for msg_type in [getattr(tmsg, n) for n in dir(tmsg) if not n.startswith("_")]:
        for field, ftype in msg_type.get_fields_and_field_types().items():
            if ftype in ("double", "float") and field not in plain_ok:
                assert field.endswith(units), f"{msg_type.__name__}.{field} has no unit suffix"


def test_time_conversion():
    for t in (0.0, 1.5, 1_790_000_000.25, -0.75):
        assert from_time_msg(to_time_msg(t)) == pytest.approx(t, abs=1e-6)
    msg = to_time_msg(-0.75)
    assert (msg.sec, msg.nanosec) == (-1, 250_000_000)
    assert time_msg_to_ns(ns_to_time_msg(1_790_000_000_123_456_789)) == 1_790_000_000_123_456_789
    with pytest.raises(ValueError):
        to_time_msg(float("nan"))


def test_core_conversions_round_trip():
    block = model.SchedulingBlock(
        block_id="b1",
        field_id=42,
        ra_deg=10.5,
        dec_deg=-20.25,
        site="site_a",
        block_index=3,
        start=1_790_000_000.0,
        end=1_790_001_800.0,
        visible_slots=(18, 19, 20),
        priority=2.0,
        score=0.5,
        mode=model.Mode.FOLLOW_UP,
        filter="g",
        exposure_s=45.0,
        n_telescopes=2,
    )
    assert convert.block_from_msg(convert.block_to_msg(block)) == block
    task = model.ObservationTask(
        task_id="t1",
        block_id="b1",
        field_id=42,
        ra_deg=10.5,
        dec_deg=-20.25,
        site="site_a",
        telescope="tel_1",
        start=1_790_000_000.0,
        end=1_790_000_600.0,
        reserve=True,
        priority=3.0,
        mode=model.Mode.FOLLOW_UP,
    )
    assert convert.task_from_msg(convert.task_to_msg(task)) == task
    record = model.ObservationRecord(
        task_id="t1",
        block_id="b1",
        field_id=42,
        site="site_a",
        telescope="tel_1",
        start=1_790_000_000.0,
        end=1_790_000_030.0,
        outcome=model.Outcome.ABORTED,
        airmass=1.3,
        seeing_arcsec=1.1,
        sky_mag_arcsec2=20.9,
        m5=20.1,
        quality_ok=False,
        reason="wind",
    )
    assert convert.record_from_msg(convert.record_to_msg(record)) == record
    stats = model.PlanStatistics(
        n_sites=3,
        n_fields=100,
        n_assigned=7,
        objective=12.5,
        solver="highs",
        status=model.SolveStatus.TIME_LIMIT_INCUMBENT,
    )
    assert convert.stats_from_msg(convert.stats_to_msg(stats, "p1")) == stats


def test_interface_table_documented():
    doc = (ROOT / "docs" / "interfaces.md").read_text()
    for endpoint in names.ENDPOINTS:
        assert f"`{endpoint.pattern}`" in doc, endpoint.pattern
        assert endpoint.type in doc, endpoint.type
        if endpoint.qos:
            assert f"`{endpoint.qos}`" in doc, endpoint.qos


def test_qos_constants():
    for name in [
        "SITE_PLAN_QOS",
        "PLAN_STATISTICS_QOS",
        "TELESCOPE_QUEUE_QOS",
        "SITE_REPORT_QOS",
        "TELESCOPE_STATUS_QOS",
    ]:
        profile = getattr(qos, name)
        assert profile.depth == (50 if name == "TELESCOPE_STATUS_QOS" else 1)
        assert profile.reliability == ReliabilityPolicy.RELIABLE
        assert profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
    for name, depth in [
        ("TELESCOPE_RESULT_QOS", 1000),
        ("OBSERVATION_RESULTS_QOS", 1000),
        ("SITE_CONDITIONS_QOS", 10),
    ]:
        profile = getattr(qos, name)
        assert profile.depth == depth
        assert profile.reliability == ReliabilityPolicy.RELIABLE
        assert profile.durability == DurabilityPolicy.VOLATILE
    # the results' writers: the readers' profile, but keeping their history for late joiners
    for writer, reader in [(qos.TELESCOPE_RESULT_WRITER_QOS, qos.TELESCOPE_RESULT_QOS),
                           (qos.OBSERVATION_RESULTS_KEPT_QOS, qos.OBSERVATION_RESULTS_QOS)]:
        assert (writer.depth, writer.reliability) == (reader.depth, reader.reliability)
        assert writer.durability == DurabilityPolicy.TRANSIENT_LOCAL
    # the driver's queue reader: the writer's profile, a deeper history (no revision dropped)
    reader, writer = qos.TELESCOPE_QUEUE_READER_QOS, qos.TELESCOPE_QUEUE_QOS
    assert reader.depth == 16 and writer.depth == 1
    assert (reader.reliability, reader.durability) == (writer.reliability, writer.durability)


def test_names():
    assert names.queue_topic("site_a", "tel_1") == "/site_a/tel_1/queue"
    assert names.get_site_plan_service("site_a") == "/site_a/site_scheduler/get_site_plan"
    with pytest.raises(ValueError, match="site name"):
        names.site_plan_topic("bad-name")


@pytest.mark.parametrize("path", ["package.xml", "msg_defs/package.xml"])
def test_package_xml_validates(path):
    from catkin_pkg.package import parse_package

    package = parse_package(ROOT / path)
    package.validate()
    assert package.package_format == 3


def test_share_directory_installed():
    share = Path(get_package_share_directory("tasched_ros"))
    assert (share / "package.xml").is_file()
    assert (share / "config" / "smoke.yaml").is_file()
    assert re.search(r"<name>tasched_ros</name>", (share / "package.xml").read_text())
    assert Path(get_package_share_directory("tasched_interfaces"), "msg", "SitePlan.msg").is_file()


def test_documented_qos_is_the_code_qos():
    """Every row of the topic table states exactly the profile its QoS constant has."""
    doc = (ROOT / "docs" / "interfaces.md").read_text()
    rows = re.findall(r"^\| `([^`]+)` \| `[^`]+` \| `([A-Z_]+_QOS)` \| ([^|]+) \|", doc, re.M)
    assert len(rows) >= 10, rows
    for topic, name, stated in rows:
        profile = getattr(qos, name)
        reliability, durability, depth = (part.strip() for part in stated.split("/")[:3])
        assert reliability == profile.reliability.name.lower(), (topic, stated)
        assert durability == profile.durability.name.lower(), (topic, stated)
        assert re.match(rf"(keep_last )?{profile.depth}\b", depth), (topic, stated, profile.depth)
