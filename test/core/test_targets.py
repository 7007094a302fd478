"""Targets of opportunity through a horizon: states, the ledger, a schema-1 ledger upgraded."""

from __future__ import annotations

import math
import sqlite3
from dataclasses import replace

import pytest

from tasched_ros.core.config import load_run_config
from tasched_ros.core.loop.targets import Refused, RunningPlan, TargetBook
from tasched_ros.core.model import ObservationRecord, Outcome, SchedulingBlock
from tasched_ros.core.sky.ephemeris import compute_ephemeris
from tasched_ros.core.survey.ledger import SCHEMA_VERSION, TARGET_COLUMNS, Ledger
from tasched_ros.core.survey.targets import Target, TargetStatus

CONFIG = load_run_config()
SITES = CONFIG.sites()
H = CONFIG.horizon_at(0)
RUNNING = RunningPlan(H, compute_ephemeris(SITES, H))


def target(target_id: str = "at1", **kw) -> Target:
    base = dict(target_id=target_id, name="AT2026x", ra_deg=150.0, dec_deg=-20.0,
                window_start=H.start, window_end=H.end, priority=5.0, duration_s=600.0,
                filter="r")
    return Target(**{**base, **kw})


def book(ledger: Ledger) -> TargetBook:
    return TargetBook(ledger, SITES, survey=CONFIG.visibility, config=CONFIG.follow_up)


def result(block_id: str, outcome: Outcome, t: Target) -> ObservationRecord:
    return ObservationRecord(f"{block_id}/t1", block_id, t.field_id, block_id.split("/")[2],
                             "t1", H.start + 3600, H.start + 4200, outcome)


def test_a_target_is_scheduled_observed_and_kept_across_a_restart(tmp_path):
    path = tmp_path / "ledger.sqlite"
    with Ledger(path) as ledger:
        b = book(ledger)
        assert b.new_plan(RUNNING, H.start) == set()
        stored, changed = b.submit(target(), H.start)
        assert stored.state == TargetStatus.SCHEDULED and changed == set(stored.sites)
        assert [x.block_id for x in b.blocks_for(stored.sites[0])] == list(stored.block_ids)
        with pytest.raises(Refused, match="already submitted"):
            b.submit(target(), H.start)
        # a skipped visit plans it again, later; a completed one makes it OBSERVED
        again, _ = b.on_result(result(stored.block_ids[0], Outcome.SKIPPED, stored), H.start + 600)
        assert again.state == TargetStatus.SCHEDULED and again.start > stored.start
        done, changed = b.on_result(result(again.block_ids[0], Outcome.COMPLETED, again),
                                    H.start + 9000)
        assert done.state == TargetStatus.OBSERVED and "completed" in done.reason
        # the plan keeps the block (a second copy may be exposing): no new revision
        assert changed == set() and b.blocks_for(again.sites[0])
        with pytest.raises(Refused, match="already OBSERVED"):
            b.cancel("at1", "", H.start + 9000)
    with Ledger(path) as ledger:
        (reloaded,) = book(ledger).targets.values()
    assert reloaded == done


def test_a_restarted_book_sends_what_the_sites_hold_and_numbers_its_revisions_on(tmp_path):
    """The running plan sent again after a restart: its blocks as kept, at the revision kept.

    A site ignores a revision not above the one it holds: numbered from 0 again, the restarted
    scheduler's changes would not reach it, and a visit planned afresh would withdraw the one
    exposing. Its next change goes above.
    """
    path = tmp_path / "ledger.sqlite"
    running = replace(RUNNING, plan_id="plan-1")
    with Ledger(path) as ledger:
        b = book(ledger)
        b.new_plan(running, H.start)
        assert set(b.revisions.values()) == {0}
        one, changed = b.submit(target("a"), H.start)
        (site,) = changed
        assert b.revisions[site] == 1
        kept, revisions = b.blocks_for(site), dict(b.revisions)
    with Ledger(path) as ledger:
        again = book(ledger)
        assert again.new_plan(running, H.start + 600.0) == set()  # nothing changes
        assert again.blocks_for(site) == kept and again.revisions == revisions
        back = again.targets["a"]  # not planned again
        assert (back.state, back.block_ids, back.start) == (one.state, one.block_ids, one.start)
        two, changed = again.submit(target("b", ra_deg=200.0), H.start + 600.0)
        assert changed and all(again.revisions[s] == revisions[s] + 1 for s in changed)
    with Ledger(path) as ledger:  # the next plan: revisions from 0, nothing in hand carried
        later = book(ledger)
        later.new_plan(replace(running, plan_id="plan-2"), H.start + 600.0)
        assert set(later.revisions.values()) == {0}


def test_cancel_withdraws_its_blocks_and_a_closed_window_expires():
    b = book(Ledger(":memory:"))
    b.new_plan(RUNNING, H.start)
    one, _ = b.submit(target("a"), H.start)
    two, _ = b.submit(target("b", ra_deg=200.0, window_end=H.start + 20 * 3600), H.start)
    cancelled, changed = b.cancel("a", "false alarm", H.start + 60)
    assert cancelled.state == TargetStatus.CANCELLED and cancelled.reason == "false alarm"
    assert changed == set(one.sites)
    assert all(x.block_id not in one.block_ids for s in one.sites for x in b.blocks_for(s))
    with pytest.raises(Refused, match="unknown"):
        b.cancel("zzz", "", H.start)
    assert b.expire(two.window_end - 1) == set()
    assert b.expire(two.window_end) == set(two.sites)
    assert b.targets["b"].state == TargetStatus.EXPIRED
    assert "window ended" in b.targets["b"].reason


def test_a_target_never_observable_in_its_window_is_refused_with_the_reason():
    b = book(Ledger(":memory:"))
    b.new_plan(RUNNING, H.start)
    with pytest.raises(Refused, match="never observable"):
        # 5 deg from the March sun: never dark enough while it is up
        b.submit(target(ra_deg=2.0, dec_deg=0.0), H.start)
    assert "at1" not in b.targets
    # a window beyond this horizon waits (PENDING) and is planned with the next plan
    later, changed = b.submit(target("late", window_start=H.end + 60, window_end=H.end + 86000),
                              H.start)
    assert later.state == TargetStatus.PENDING and changed == set()


def test_a_schema_1_ledger_gains_the_targets_table(tmp_path):
    path = tmp_path / "old.sqlite"
    with Ledger(path):
        pass
    db = sqlite3.connect(path)
    db.execute("DROP TABLE targets")
    db.execute("PRAGMA user_version = 1")
    db.commit()
    db.close()
    with Ledger(path, read_only=True) as old:
        assert old.targets() == []
    with Ledger(path) as ledger:
        ledger.record_target(target())
        assert [t.target_id for t in ledger.targets()] == ["at1"]
        assert ledger.follow_ups() is None  # ... and the later tables, empty
    assert sqlite3.connect(path).execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION


def test_a_ledger_written_before_a_target_field_existed_gains_its_column(tmp_path):
    """A Target field the file lacks: read-only it reads as its default, a writer adds it."""
    path = tmp_path / "old.sqlite"
    scheduled = target().moved(TargetStatus.SCHEDULED, "starts 1 at x", H.start + 5.0,
                               sites=("alma", "subaru"), block_ids=("too/at1/alma/3",
                                                                    "too/at1/subaru/3"),
                               start=H.start + 900.0)
    with Ledger(path) as ledger:
        ledger.record_target(scheduled)
    # the file as code without `updated`, `start` and `block_ids` would have written it
    db = sqlite3.connect(path)
    for column in ("updated", "start", "block_ids"):
        db.execute(f'ALTER TABLE targets DROP COLUMN "{column}"')
    db.commit()
    db.close()
    defaults = dict(updated=0.0, block_ids=())
    with Ledger(path, read_only=True) as old:
        (read,) = old.targets()
    # repr: NaN fields (not scheduled) compare equal there, as they are not with ==
    assert repr(read) == repr(replace(scheduled, **defaults, start=math.nan))
    with Ledger(path) as ledger:
        (kept,) = ledger.targets()
        assert kept.block_ids == () and math.isnan(kept.start)
        ledger.record_target(scheduled)
        assert repr(ledger.targets()) == repr([scheduled])
    columns = [r[1] for r in sqlite3.connect(path).execute("PRAGMA table_info(targets)")]
    assert set(TARGET_COLUMNS) <= set(columns)


def completed(block: SchedulingBlock, quality_ok: bool = True) -> ObservationRecord:
    """The block's visit as its telescope reports it: from the planned start, 700 s long."""
    return ObservationRecord(f"{block.block_id}/t1", block.block_id, block.field_id, block.site,
                             "t1", block.start, block.start + 700.0, Outcome.COMPLETED,
                             quality_ok=quality_ok)


def test_a_single_targets_attempts_keep_their_own_ids_across_horizons():
    """Poor visits all the first night, a good one the next: every attempt is a task of its
    own in the ledger, so the good one is stored and counts (a slot-number id came back the
    next night at the same site and slot, and the ledger dropped it as a repeat)."""
    day2 = CONFIG.horizon_at(1)
    b = book(Ledger(":memory:"))
    b.new_plan(RUNNING, H.start)
    b.submit(target(window_end=day2.end), H.start)
    attempts = []
    while b.targets["at1"].state == TargetStatus.SCHEDULED:  # the first night, every one poor
        rec = completed(b.blocks["at1"][0], quality_ok=False)
        assert b.ledger.record(rec)
        attempts.append(rec)
        b.on_result(rec, rec.end)
    assert len(attempts) > 1 and b.targets["at1"].state == TargetStatus.PENDING
    b.new_plan(RunningPlan(day2, compute_ephemeris(SITES, day2)), day2.start)
    block = b.blocks["at1"][0]
    first = attempts[0].block_id
    # the case that collided: the next night's first attempt at the same site and slot number
    assert (block.site, round((block.start - day2.start) / day2.slot_s)) == (
        first.split("/")[2], round((attempts[0].start - H.start) / H.slot_s))
    good = completed(block)
    assert b.ledger.record(good)
    done, _ = b.on_result(good, good.end)
    assert done.state == TargetStatus.OBSERVED and done.visits_done == 1
    ids = [r.block_id for r in (*attempts, good)]
    assert len(set(ids)) == len(ids) and all(i.endswith("/v1") for i in ids)
    assert len(b.ledger.records()) == len(ids)


def test_a_single_targets_visit_moved_while_exposing_counts_from_its_earlier_block():
    b = book(Ledger(":memory:"))
    b.new_plan(RUNNING, H.start)
    b.submit(target(), H.start)
    under_way = b.blocks["at1"][0]
    b.new_plan(RUNNING, under_way.start + 60.0)  # from its start: it carries nothing, moves it
    newer = b.blocks["at1"][0]
    assert newer.block_id != under_way.block_id
    assert b.on_result(completed(under_way, quality_ok=False), under_way.start + 700.0) == (
        None, set())  # a poor copy: the newer block stands
    done, changed = b.on_result(completed(under_way), under_way.start + 700.0)
    assert done.state == TargetStatus.OBSERVED and done.block_ids == (under_way.block_id,)
    assert newer.site in changed and newer.block_id not in {
        x.block_id for s in SITES for x in b.blocks_for(s.name)}
    assert b.on_result(completed(newer), newer.start + 700.0) == (None, set())  # once only


def test_a_block_of_a_ledger_written_before_visit_ids_still_counts(tmp_path):
    """A single target SCHEDULED by the code before ``/v<k>`` ids: after a restart its visit
    is planned anew, and the old block's late good result still counts as visit 1."""
    path = tmp_path / "ledger.sqlite"
    with Ledger(path) as ledger:
        b = book(ledger)
        b.new_plan(RUNNING, H.start)
        stored, _ = b.submit(target(), H.start)
        old_id = stored.block_ids[0].rsplit("/", 2)[0] + "/3"  # too/at1/<site>/<slot>
        ledger.record_target(replace(stored, block_ids=(old_id,)))
    with Ledger(path) as ledger:
        b = book(ledger)
        b.new_plan(RUNNING, H.start + 600.0)
        assert b.targets["at1"].block_ids[0] != old_id
        late = replace(completed(b.blocks["at1"][0]), task_id=f"{old_id}/t1", block_id=old_id)
        done, _ = b.on_result(late, late.end)
    assert done.state == TargetStatus.OBSERVED and done.block_ids == (old_id,)


def test_a_visit_without_a_result_past_its_end_and_grace_is_planned_again_at_once():
    b = book(Ledger(":memory:"))
    b.new_plan(RUNNING, H.start)
    stored, _ = b.submit(target(), H.start)
    (silent,) = b.blocks["at1"]
    # the site may start it up to a block late (behind a survey visit in progress)
    due = silent.end + H.block_s + CONFIG.follow_up.result_grace_s
    assert b.tick(due - 1.0) == set() and b.targets["at1"] == stored
    changed = b.tick(due)
    again = b.targets["at1"]
    assert again.state == TargetStatus.SCHEDULED and again.start >= due
    assert silent.site in changed and "no result of" in again.reason
    assert silent.block_id not in {x.block_id for s in SITES for x in b.blocks_for(s.name)}
    assert b.tick(due + 1.0) == set()  # the new visit has its own time
    # the silent block's result was only late (a cut link): good, it still counts
    done, changed = b.on_result(completed(silent), due + 5.0)
    assert done.state == TargetStatus.OBSERVED and set(again.sites) <= changed


def test_targets_spread_over_free_telescopes_instead_of_stacking_on_one_site():
    """Eight alike targets at once: no site is given more visits at a time than it has
    telescopes (checked slot by slot from the blocks), so none waits behind another."""
    b = book(Ledger(":memory:"))
    b.new_plan(RUNNING, H.start)
    stored = [b.submit(target(f"t{k}"), H.start)[0] for k in range(8)]
    assert all(t.state == TargetStatus.SCHEDULED for t in stored)
    size = {s.name: s.n_telescopes for s in SITES}
    load: dict[tuple[str, int], int] = {}
    for site in size:
        for blk in b.blocks_for(site):
            for slot in range(round((blk.start - H.start) / H.slot_s),
                              round((blk.end - H.start) / H.slot_s)):
                load[site, slot] = load.get((site, slot), 0) + blk.n_telescopes
    assert all(load[k] <= size[k[0]] for k in load), load
    assert len({t.sites for t in stored}) > 1  # the first site could not take them all at once


def test_a_target_and_its_blocks_are_stored_together_or_not_at_all(tmp_path, monkeypatch):
    """A process that dies between the target's row and its blocks must leave neither."""
    path = tmp_path / "ledger.sqlite"
    with Ledger(path) as ledger:
        b = book(ledger)
        b.new_plan(RUNNING, H.start)

        def dies(*_args, **_kwargs):
            raise KeyboardInterrupt("killed between the two writes")

        monkeypatch.setattr(ledger, "record_follow_ups", dies)
        with pytest.raises(KeyboardInterrupt):
            b.submit(target(), H.start)
    with Ledger(path) as ledger:
        assert ledger.targets() == [] and ledger.follow_ups()[3] == {}  # no target, no block
        again = book(ledger)
        again.new_plan(RUNNING, H.start)
        stored, _ = again.submit(target(), H.start)  # as if submitted again
    with Ledger(path) as ledger:
        assert [t.target_id for t in ledger.targets()] == ["at1"]
        _, _, _, planned, _ = ledger.follow_ups()
        assert [x.block_id for x in planned["at1"]] == list(stored.block_ids)
