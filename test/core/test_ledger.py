"""The SQLite ledger: idempotent, durable, concurrent-reader safe, loud on bad input."""

import sqlite3
import subprocess
import sys

import numpy as np
import pytest

from tasched_ros.core.errors import InputError
from tasched_ros.core.model import (
    GlobalPlan,
    Horizon,
    Mode,
    ObservationRecord,
    Outcome,
    PlanStatistics,
    SchedulingBlock,
    SolveStatus,
)
from tasched_ros.core.survey.ledger import Ledger, ObservationTable


def rec(task, field, start, end, outcome=Outcome.COMPLETED, ok=True, block="", site="s1",
        telescope="t1", **kw):
    return ObservationRecord(task, block or f"blk-{task}", field, site, telescope, start, end,
                             outcome, quality_ok=ok, **kw)


def block(block_id, field, start, site="s1", slots=(0, 1, 2), **kw):
    return SchedulingBlock(block_id, field, 10.0, -20.0, site, int(start // 1800), start,
                           start + 1800.0, slots, 1.5, 0.25, **kw)


def make_plan(plan_id="p1"):
    stats = PlanStatistics(n_sites=1, n_fields=3, n_assigned=2, objective=3.5, gap=0.001,
                           solver="highs", status=SolveStatus.TIME_LIMIT_INCUMBENT,
                           detail="deadline")
    return GlobalPlan(plan_id, Horizon(0.0, 7200.0), [
        block(f"{plan_id}/b0", 1, 0.0),
        block(f"{plan_id}/b1", 2, 1800.0, slots=(), mode=Mode.FOLLOW_UP, n_telescopes=2),
        block(f"{plan_id}/b2", 3, 3600.0, site="s2")], stats)


def test_record_is_idempotent_and_upgrades_only_to_more_final():
    with Ledger(":memory:") as led:
        skipped = rec("a", 1, 0.0, 300.0, Outcome.SKIPPED)
        assert led.record(skipped) is True
        assert led.record(skipped) is False
        failed = rec("a", 1, 0.0, 200.0, Outcome.FAILED, reason="dome")
        assert led.record(failed) is True
        assert led.record(rec("a", 1, 0.0, 300.0, Outcome.ABORTED)) is False  # same finality
        assert led.record(rec("a", 1, 10.0, 300.0, airmass=1.2)) is True
        assert led.record(skipped) is False  # a late, weaker report never downgrades
        table = led.observations()
        assert len(table) == 1
        assert table.outcome[0] == Outcome.COMPLETED and table.start[0] == 10.0
        assert table.airmass[0] == 1.2
        assert led.record_many([rec("b", 2, 0, 1), rec("b", 2, 0, 1), rec("c", 3, 0, 1)]) == 2


def test_records_read_back_what_was_stored_reasons_and_unknowns_included(tmp_path):
    stored = [rec("x", 4, 600.0, 900.0, Outcome.ABORTED, ok=False, reason="dome closed"),
              rec("w", 5, 0.0, 300.0, airmass=1.3, seeing_arcsec=0.9, m5=22.1)]
    with Ledger(tmp_path / "site.sqlite") as led:
        led.record_many(stored)
    with Ledger(tmp_path / "site.sqlite") as led:  # what a restarted site re-sends
        back = led.records()
        assert led.records(since=300.0) == back[1:]
    assert [r.task_id for r in back] == ["w", "x"]  # by start
    x = back[1]
    assert (x.block_id, x.field_id, x.start, x.end, x.outcome, x.quality_ok, x.reason) == (
        "blk-x", 4, 600.0, 900.0, Outcome.ABORTED, False, "dome closed")
    assert np.isnan(x.airmass)  # NaN went in as NULL
    assert back[0].airmass == 1.3 and back[0].m5 == 22.1 and np.isnan(back[0].sky_mag_arcsec2)


def test_file_ledger_survives_reopen_in_wal_mode(tmp_path):
    path = tmp_path / "survey.sqlite"
    with Ledger(path) as led:
        led.record_many([rec("a", 1, 0.0, 300.0), rec("b", 2, 300.0, 900.0, ok=False)])
        led.record_plan(make_plan())
        led.set_weights(np.array([2]), np.array([1.5]))
    with Ledger(path) as led:
        assert led._db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert sorted(led.observations().task_id) == ["a", "b"]
        assert len(led.planned_blocks("p1")) == 3
        assert led.history(np.array([2])).weight.tolist() == [1.5]


def test_reader_sees_commits_and_does_not_block_the_writer(tmp_path):
    path = tmp_path / "survey.sqlite"
    writer = Ledger(path)
    writer.record(rec("a", 1, 0.0, 300.0))
    reader = Ledger(path, read_only=True, timeout_s=0.5)
    reader._db.execute("BEGIN")  # hold a read snapshot open, as a slow reader would
    assert len(reader.observations()) == 1
    writer.record(rec("b", 1, 400.0, 700.0))  # WAL: not blocked by the open reader
    assert len(reader.observations()) == 1  # the snapshot is stable
    reader._db.execute("COMMIT")
    assert len(reader.observations()) == 2
    with pytest.raises(sqlite3.OperationalError):
        reader.record(rec("c", 1, 0.0, 1.0))  # a failed write raises
    code = ("import sys; from tasched_ros.core.survey.ledger import Ledger; "
            "print(len(Ledger(sys.argv[1], read_only=True).observations()))")
    out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                         text=True, check=True, timeout=60)
    assert out.stdout.strip() == "2"  # another process reads while the writer stays open
    reader.close()
    writer.close()


def test_history_counts_good_completed_observations():
    with Ledger(":memory:") as led:
        led.record_many([
            rec("a", 1, 0.0, 300.0), rec("b", 1, 1000.0, 1600.0),
            rec("c", 1, 2000.0, 2300.0, ok=False), rec("d", 2, 0.0, 300.0, Outcome.FAILED),
            rec("e", 3, 5000.0, 5100.0)])
        led.set_weights(np.array([2, 9]), np.array([2.0, 3.0]))
        h = led.history(np.array([3, 1, 2, 4]))
        assert h.count.tolist() == [1, 2, 0, 0]
        assert h.total_s.tolist() == [100.0, 900.0, 0.0, 0.0]
        assert h.last_end[:2].tolist() == [5100.0, 1600.0] and np.isnan(h.last_end[2:]).all()
        assert h.weight.tolist() == [1.0, 1.0, 2.0, 1.0]
        early = led.history(np.array([1, 3]), until=1600.0)
        assert early.count.tolist() == [2, 0] and early.last_end[0] == 1600.0


def test_observation_queries_filter_by_time_and_site():
    with Ledger(":memory:") as led:
        led.record_many([rec("a", 1, 0.0, 300.0, site="s1"), rec("b", 2, 600.0, 900.0,
                         site="s2"), rec("c", 3, 1200.0, 1500.0, site="s1")])
        assert led.observations(since=600.0).task_id.tolist() == ["b", "c"]
        assert led.observations(until=600.0).task_id.tolist() == ["a"]
        assert led.observations(sites=["s1"]).task_id.tolist() == ["a", "c"]
        empty = led.observations(sites=[])
        assert len(empty) == 0 and empty.field_id.dtype == np.int64


def test_plans_round_trip_and_missed_blocks():
    plan = make_plan()
    with Ledger(":memory:") as led:
        led.record_plan(plan)
        back = led.plan("p1")
        assert back.blocks == sorted(plan.blocks, key=lambda b: b.start)
        assert back.stats == plan.stats and back.horizon == plan.horizon
        led.record_many([rec("x", 1, 0.0, 900.0, block="p1/b0"),
                         rec("y", 2, 1800.0, 2000.0, Outcome.ABORTED, block="p1/b1"),
                         rec("z", 3, 3600.0, 3900.0, ok=False, block="p1/b2")])
        assert [b.block_id for b in led.missed_blocks("p1")] == ["p1/b1"]
        replanned = GlobalPlan("p1", plan.horizon, plan.blocks[:1], plan.stats)
        led.record_plan(replanned)
        assert [b.block_id for b in led.planned_blocks("p1")] == ["p1/b0"]
        with pytest.raises(InputError, match="no plan 'p9'"):
            led.missed_blocks("p9")


def test_a_plans_history_instant_round_trips_and_an_older_ledger_gains_the_column(tmp_path):
    path = tmp_path / "ledger.sqlite"
    with Ledger(path) as led:
        led.record_plan(GlobalPlan("p1", Horizon(0.0, 7200.0), [], PlanStatistics()))
    db = sqlite3.connect(path)  # as a ledger written before the column existed
    db.execute("ALTER TABLE plans DROP COLUMN history_until")
    db.commit()
    db.close()
    with Ledger(path, read_only=True) as led:
        assert led.plan("p1").history_until is None  # the horizon start, as it then meant
    with Ledger(path) as led:
        assert led.plan("p1").history_until is None
        led.record_plan(GlobalPlan("p2", Horizon(1800.0, 5400.0), [], PlanStatistics(),
                                   history_until=1742.5))
        assert led.plan("p2").history_until == 1742.5


def test_bad_records_are_refused_whole_and_named():
    with Ledger(":memory:") as led:
        with pytest.raises(InputError, match=r"record 1: task 'b'.*end >= start"):
            led.record_many([rec("a", 1, 0.0, 300.0), rec("b", 1, 300.0, 100.0)])
        with pytest.raises(InputError, match="unknown outcome"):
            led.record(rec("c", 1, 0.0, 1.0, outcome=7))
        assert len(led.observations()) == 0  # nothing of the refused batch was written
        with pytest.raises(InputError, match="weights"):
            led.set_weights(np.array([1, 2]), np.array([1.0, np.nan]))


def test_corrupt_and_foreign_files_are_refused_by_path(tmp_path):
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not a database at all" * 100)
    with pytest.raises(InputError, match="not a usable tasched ledger") as err:
        Ledger(junk)
    assert str(junk) in str(err.value)
    foreign = tmp_path / "other.sqlite"
    db = sqlite3.connect(foreign)
    db.execute("CREATE TABLE stuff (x)")
    db.commit()
    db.close()
    with pytest.raises(InputError, match="another application") as err:
        Ledger(foreign)
    assert str(foreign) in str(err.value)
    assert foreign.read_bytes()[:15] == b"SQLite format 3"  # left untouched
    missing = tmp_path / "never.sqlite"
    with pytest.raises(InputError, match="unable to open") as err:
        Ledger(missing, read_only=True)  # a reader never creates a file
    assert str(missing) in str(err.value) and not missing.exists()


def test_table_from_records_matches_the_ledger_view():
    records = [rec("a", 1, 0.0, 300.0, m5=23.1), rec("b", 2, 400.0, 500.0, Outcome.FAILED)]
    with Ledger(":memory:") as led:
        led.record_many(records)
        stored = led.observations()
    direct = ObservationTable.from_records(records)
    for name in ("task_id", "field_id", "start", "end", "outcome", "quality_ok"):
        assert getattr(stored, name).tolist() == getattr(direct, name).tolist()
    np.testing.assert_array_equal(stored.m5, direct.m5)
    assert len(direct.completed()) == 1
