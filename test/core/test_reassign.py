"""Reassignment: a failed telescope's pending tasks move to the others, none lost."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from test_dispatch import SPB, H, assert_valid, block, make_site, planned, reserves_for, slot

from tasched_ros.core.errors import InputError
from tasched_ros.core.site.dispatch import DispatchConfig, SiteQueues, dispatch_site, make_task
from tasched_ros.core.site.reassign import close_site, reassign, reopen, restore


def busy_plan(n_tel: int = 3, seed: int = 3) -> tuple[SiteQueues, list]:
    """n_tel telescopes, two fields per block with varied visibility: spare capacity exists."""
    rng = np.random.default_rng(seed)
    blocks = []
    for index in range(H.n_blocks):
        for f in range(2):
            lo = index * SPB + int(rng.integers(0, 3))
            blocks.append(block(10 * index + f, index, range(lo, (index + 1) * SPB),
                                ra=float(rng.uniform(0, 360)), dec=float(rng.uniform(-40, 40)),
                                score=float(rng.random())))
    names = {f"t{i}" for i in range(n_tel)}
    return dispatch_site(make_site(n_tel), blocks, H, available=names, now=H.start), blocks


def check_conservation(before: SiteQueues, failed: str, now: float, result) -> None:
    pending = [t for t in before.queues[failed] if t.end > now]
    after = [t for q in result.queues.queues.values() for t in q]
    for t in pending:
        placed = [a for a in after if (a.block_id, a.field_id) == (t.block_id, t.field_id)
                  and a.telescope != failed]
        in_missed = [m for m in result.missed if m.task_id == t.task_id]
        assert len(placed) + len(in_missed) == 1, t.task_id
    assert all(t.end <= now for t in result.queues.queues[failed])
    assert {t.task_id for t in result.moved} <= {t.task_id for t in after}


def test_failure_mid_horizon_moves_pending_tasks_without_overlap_or_loss():
    q, _ = busy_plan()
    now = H.start + H.duration_s / 2 + 100.0
    r = reassign(q, "t1", now)
    check_conservation(q, "t1", now, r)
    pending = [t for t in q.planned("t1") if t.end > now]
    assert pending and len(r.moved) >= len(pending) - len(r.missed)
    assert {t.telescope for t in r.moved} <= {"t0", "t2"}
    assert all(t.start >= now for t in r.moved)
    assert "t1" not in r.queues.available
    assert_valid_after(r.queues, now)
    # original tasks of the survivors that were not touched are still there
    again = reassign(q, "t1", now)
    assert again.queues.queues == r.queues.queues and again.missed == r.missed


def assert_valid_after(q: SiteQueues, now: float) -> None:
    """Nothing still to run overlaps (tasks in progress included); history is left alone."""
    for name in q.queues:
        tasks = sorted((t for t in q.planned(name) if t.end > now), key=lambda t: t.start)
        for a, b in zip(tasks, tasks[1:], strict=False):
            assert a.end <= b.start, (name, a.task_id, b.task_id)


def test_in_progress_task_restarts_from_next_slot_elsewhere():
    blocks = [block(1, 1), block(2, 2)]
    q = dispatch_site(make_site(2), blocks, H, available={"t0", "t1"}, now=H.start)
    victim = next(t for t in planned(q) if t.field_id == 1)
    other = "t1" if victim.telescope == "t0" else "t0"
    now = victim.start + 1.5 * H.slot_s
    r = reassign(q, victim.telescope, now)
    moved = next(t for t in r.moved if t.field_id == 1)
    assert moved.telescope == other and slot(moved.start) == slot(victim.start) + 2
    assert moved.end == victim.end and moved.task_id == f"{victim.block_id}/{other}"


def test_in_progress_task_too_short_to_restart_is_missed():
    q = dispatch_site(make_site(2), [block(1, 1)], H, available={"t0", "t1"}, now=H.start)
    victim = planned(q)[0]
    now = victim.end - 0.5 * H.slot_s
    r = reassign(replace(q, config=DispatchConfig(min_task_slots=2)), victim.telescope, now)
    assert [t.task_id for t in r.missed] == [victim.task_id] and r.moved == []


def hand_made(tasks: dict[str, list], reserves: dict[str, list[tuple[int, int, int]]]
              ) -> SiteQueues:
    """Queues built directly: planned (block) lists and reserve (field, lo, hi) windows."""
    queues = {}
    for name, blocks in tasks.items():
        queues[name] = [make_task(b, name, H, b.visible_slots[0], b.visible_slots[-1] + 1)
                        for b in blocks]
        queues[name] += [replace(make_task(block(f, 0), name, H, lo, hi), reserve=True,
                                 block_id=f"obs/reserve/{f}",
                                 task_id=f"obs/reserve/{f}/{name}/{k}")
                         for k, (f, lo, hi) in enumerate(reserves.get(name, []))]
    blocks = tuple(b for bs in tasks.values() for b in bs)
    return SiteQueues(make_site(len(tasks)), H, queues, [], [], frozenset(tasks), {}, blocks,
                      {f: 1.0 for rs in reserves.values() for f, _, _ in rs})


def test_reserve_time_is_used_before_planned_time_is_shared():
    q = hand_made({"t0": [block(3, 1)], "t1": [block(1, 0)], "t2": [block(2, 1)]},
                  {"t1": [(50, 0, 2 * SPB)]})
    r = reassign(q, "t0", H.start)
    assert [(t.field_id, t.telescope, slot(t.start), slot(t.end)) for t in r.moved] == [
        (3, "t1", SPB, 2 * SPB)]
    assert r.queues.planned("t2") == q.planned("t2")
    assert [t for t in r.queues.planned("t1") if t.field_id == 1] == q.planned("t1")
    reserve = r.queues.reserves("t1")
    assert [(slot(t.start), slot(t.end)) for t in reserve] == [(0, SPB)]
    assert r.missed == [] and r.displaced == []


def test_free_time_is_used_before_reserve_time():
    q = hand_made({"t0": [block(3, 1)], "t1": [block(1, 0)], "t2": [block(2, 0)]},
                  {"t1": [(50, 0, 2 * SPB)]})
    r = reassign(q, "t0", H.start)
    assert [(t.field_id, t.telescope) for t in r.moved] == [(3, "t2")]
    assert r.queues.reserves("t1") == q.reserves("t1")


def test_reserve_displaced_when_nothing_of_it_is_left():
    q = hand_made({"t0": [block(3, 1)], "t1": [block(1, 0)]}, {"t1": [(50, SPB, 2 * SPB)]})
    r = reassign(q, "t0", H.start)
    assert [t.field_id for t in r.displaced] == [50]
    assert r.queues.reserves("t1") == []
    assert [(t.field_id, t.telescope) for t in r.moved] == [(3, "t1")]


def test_failed_telescopes_reserves_move_as_reserves():
    q = hand_made({"t0": [block(3, 1)], "t1": [block(1, 1)]}, {"t0": [(50, 0, 2 * SPB)]})
    r = reassign(q, "t0", H.start)
    spare = [t for t in r.moved if t.reserve]
    assert [(t.field_id, t.telescope, t.task_id) for t in spare] == [
        (50, "t1", "obs/reserve/50/t1/0")]
    assert r.queues.reserves("t1") == spare


def test_split_shares_a_planned_task_when_no_free_time_is_left():
    blocks = [block(1, 0, ra=0.0, score=1.0), block(2, 0, ra=40.0, score=2.0)]
    q = dispatch_site(make_site(2), blocks, H, available={"t0", "t1"}, now=H.start)
    loser = next(t for t in planned(q) if t.field_id == 1)
    r = reassign(q, loser.telescope, H.start)
    survivor = "t1" if loser.telescope == "t0" else "t0"
    tasks = r.queues.planned(survivor)
    assert sorted(t.field_id for t in tasks) == [1, 2]
    assert tasks[0].end == tasks[1].start and slot(tasks[0].start) == 0
    assert slot(tasks[1].end) == SPB and r.missed == []


def test_everything_missed_when_all_telescopes_are_down():
    q, _ = busy_plan(n_tel=2)
    now = H.start + 3 * H.block_s
    first = reassign(q, "t0", now)
    last = reassign(first.queues, "t1", now)
    pending = [(t.block_id, t.field_id) for ts in q.queues.values() for t in ts if t.end > now]
    missed = [(t.block_id, t.field_id) for t in first.missed + last.missed]
    assert sorted(missed) == sorted(pending)
    assert last.moved == [] and not last.queues.available
    assert all(t.end <= now for tasks in last.queues.queues.values() for t in tasks)
    with pytest.raises(InputError, match="t1"):
        reassign(last.queues, "t1", now)


def test_close_site_misses_every_pending_task_and_reopen_replans_the_rest():
    q, blocks = busy_plan(n_tel=2)
    now = H.start + 2 * H.block_s + 10.0
    closed = close_site(q, now)
    pending = {t.task_id for tasks in q.queues.values() for t in tasks if t.end > now}
    assert {t.task_id for t in closed.missed} == pending
    assert all(t.end <= now for tasks in closed.queues.queues.values() for t in tasks)
    later = now + H.block_s
    back = reopen(closed.queues, later)
    assert_valid(future_only(back, later), later)
    done = {t.block_id for tasks in closed.queues.queues.values() for t in tasks}
    again = {t.block_id for t in planned(back) if t.end > later}
    assert again and done.isdisjoint(again)
    assert all(b.block_index >= 3 for b in blocks if b.block_id in again)


def test_spares_wait_out_a_closure_whatever_comes_first_at_one_instant():
    """A new plan taking over at the instant the dome reopens: the site's queues must not
    depend on which of the two it hears first. Before, a plan dispatched under the closed dome
    lost its spares (close_site dropped them) and the reopening dealt none: in a 20-site night
    the node graph heard the plan first, the offline run the dome, and a spare ran offline only.
    """
    now = H.start + 2 * H.slot_s
    site = make_site(2)
    kw = dict(available={"t0", "t1"}, now=now, config=DispatchConfig(n_reserve=1),
              reserve_blocks=reserves_for(site, [block(1, 1)], now))
    dome_first = dispatch_site(site, [block(1, 1)], H, **kw)
    closed = close_site(dispatch_site(site, [block(1, 1)], H, **kw), now)
    assert not any(t.reserve for t in closed.missed)  # a spare is not a missed block
    plan_first = reopen(closed.queues, now)
    assert {n: dome_first.reserves(n) for n in ("t0", "t1")} == {
        n: plan_first.reserves(n) for n in ("t0", "t1")}
    assert all(dome_first.reserves(n) for n in ("t0", "t1"))


def future_only(q: SiteQueues, now: float) -> SiteQueues:
    """The queues without history and tasks in progress (which rightly start before now)."""
    return replace(q, queues={n: [t for t in tasks if t.start >= now]
                              for n, tasks in q.queues.items()})


def test_restore_brings_a_telescope_back_without_repeating_blocks():
    q, blocks = busy_plan(n_tel=2)
    now = H.start + H.block_s + 30.0
    r = reassign(q, "t1", now)
    later = now + 2 * H.block_s
    back = restore(r.queues, "t1", later)
    assert back.available == {"t0", "t1"}
    assert any(t.telescope == "t1" and t.start >= later for t in planned(back))
    assert_valid(future_only(back, later), later)
    started = [t for t in planned(r.queues) if t.start < later]
    assert all(t in back.queues[t.telescope] for t in started)
    ids = [t.block_id for t in planned(back)]
    assert len(ids) == len(set(ids))
    assert {b.block_id for b in blocks if b.visible_slots[-1] >= slot(later)} <= set(ids) | {
        b.block_id for b in back.unassigned}
    with pytest.raises(InputError, match="zz"):
        restore(r.queues, "zz", later)
