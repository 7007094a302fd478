"""A plan revision mid-horizon: a follow-up block pre-empts the survey, a withdrawal undoes it."""

from __future__ import annotations

from dataclasses import replace

from test_dispatch import SPB, H, assert_valid, block, slot
from test_reassign import assert_valid_after, busy_plan, check_conservation, future_only

from tasched_ros.core.model import Mode
from tasched_ros.core.site.reassign import close_site, reassign, reopen, restore
from tasched_ros.core.site.revise import revise


def follow_up(n_telescopes: int = 1, first: int = 0, length: int = 4):
    return replace(block(-7, first // SPB, range(first, first + length), ra=10.0, dec=5.0,
                         score=1e6, n_telescopes=n_telescopes),
                   block_id="too/at1/obs", mode=Mode.FOLLOW_UP)


def test_a_follow_up_goes_in_at_the_next_boundary_and_the_survey_moves_around_it():
    q, blocks = busy_plan(n_tel=2)
    now = H.start + 3 * SPB * H.slot_s + 100.0  # inside block 3
    first = int((now - H.start) // H.slot_s) + 1
    too = follow_up(first=first - 1, length=5)
    r = revise(q, [*blocks, too], now)
    tasks = [t for n in r.queues.queues for t in r.queues.queues[n] if t.block_id == too.block_id]
    assert len(tasks) == 1 and tasks[0].mode == Mode.FOLLOW_UP
    # not before now: the slot in progress is not taken back
    assert tasks[0].start == H.start + first * H.slot_s
    assert tasks[0].end == H.start + (first - 1 + 5) * H.slot_s
    assert r.moved == tasks
    # the telescope's next task is the follow-up: it is first of what is left to run
    n = tasks[0].telescope
    ahead = sorted((t for t in r.queues.planned(n) if t.end > now), key=lambda t: t.start)
    assert ahead[0].block_id == too.block_id
    assert_valid_after(r.queues, now)
    # history is kept as it was
    before = {t.task_id for k in q.queues for t in q.queues[k] if t.end <= now}
    after = {t.task_id for k in r.queues.queues for t in r.queues.queues[k] if t.end <= now}
    assert before == after
    # every survey block pending before is still queued or reported missed, never dropped
    pending = {t.block_id for k in q.queues for t in q.planned(k) if t.end > now}
    queued = {t.block_id for k in r.queues.queues for t in r.queues.planned(k)}
    assert pending <= queued | {t.block_id for t in r.missed}


def test_n_telescopes_get_it_at_once_and_a_withdrawal_returns_the_time():
    q, blocks = busy_plan(n_tel=3)
    now = H.start + 2 * SPB * H.slot_s
    too = follow_up(n_telescopes=2, first=2 * SPB, length=6)
    r = revise(q, [*blocks, too], now)
    tasks = [t for k in r.queues.queues for t in r.queues.planned(k) if t.block_id == too.block_id]
    assert len({t.telescope for t in tasks}) == 2
    assert {(t.start, t.end) for t in tasks} == {(too.start, too.end)}
    later = now + H.slot_s * 2 + 1.0
    back = revise(r.queues, blocks, later)
    left = [t for k in back.queues.queues for t in back.queues.queues[k]
            if t.block_id == too.block_id]
    assert all(t.start < later for t in left)  # the part already running stays as history
    assert all(t.block_id != too.block_id for t in back.missed)  # withdrawn, not missed
    assert_valid_after(back.queues, later)


def test_the_exposure_in_progress_finishes_and_the_follow_up_comes_right_after():
    q, blocks = busy_plan(n_tel=1)
    running = next(t for t in q.planned("t0") if t.end - t.start >= 3 * H.slot_s)
    now = running.start + 1.5 * H.slot_s
    too = follow_up(first=int((now - H.start) // H.slot_s) + 1, length=8)
    too = replace(too, end=too.start + 2 * H.slot_s)  # needs 2 slots of its 8-slot run
    r = revise(q, [*blocks, too], now)
    (task,) = [t for t in r.queues.queues["t0"] if t.block_id == too.block_id]
    assert running in r.queues.queues["t0"]  # not cut: the driver finishes it
    assert task.start == running.end and task.end == running.end + 2 * H.slot_s


def test_a_second_follow_up_takes_the_time_left_free_not_after_the_last_one():
    q, blocks = busy_plan(n_tel=2)
    now = H.start + 2 * SPB * H.slot_s + 10.0
    later = replace(follow_up(first=5 * SPB, length=4), block_id="too/late/obs", score=2e6)
    soon = follow_up(first=2 * SPB + 1, length=8)
    soon = replace(soon, end=soon.start + 2 * H.slot_s)
    r = revise(q, [*blocks, later, soon], now)
    placed = {t.block_id: t for k in r.queues.queues for t in r.queues.planned(k)
              if t.mode == Mode.FOLLOW_UP}
    assert set(placed) == {later.block_id, soon.block_id}
    # the later one holds slots far ahead on one telescope: the sooner one still starts now
    assert placed[soon.block_id].start < placed[later.block_id].start
    assert placed[soon.block_id].start <= H.start + (2 * SPB + 2) * H.slot_s + 3 * SPB * H.slot_s
    assert_valid_after(r.queues, now)


def follow_up_tasks(q):
    return [t for k in q.queues for t in q.planned(k) if t.mode == Mode.FOLLOW_UP]


def test_a_follow_up_placed_during_a_fault_survives_the_repair():
    """The scenario night's lost target (issue 11): placed on t0 while t1 was in FAULT, after
    t0's visit in progress, and dropped by the re-dispatch of t1's return before it began."""
    q, blocks = busy_plan(n_tel=2)
    fault = H.start + SPB * H.slot_s + 10.0  # in block 1
    down = reassign(q, "t1", fault).queues
    now = fault + 2 * H.slot_s
    too = follow_up(first=SPB + 3, length=12)  # planned in block 1, visible into block 3
    too = replace(too, end=too.start + 2 * H.slot_s)
    r = revise(down, [*blocks, too], now)
    (placed,) = follow_up_tasks(r.queues)
    assert placed.telescope == "t0"
    repair = placed.start  # back in service just as the follow-up is due: it has not begun
    back = restore(r.queues, "t1", repair)
    (again,) = follow_up_tasks(back)
    assert again.start >= repair and again.end - again.start == too.end - too.start
    assert slot(again.end) <= too.visible_slots[-1] + 1
    assert_valid(future_only(back, repair), repair)
    # the dome closing and reopening re-dispatches it the same way
    shut = close_site(back, repair)
    assert too.block_id in {t.block_id for t in shut.missed}
    (reopened,) = follow_up_tasks(reopen(shut.queues, repair + H.slot_s))
    assert reopened.start >= repair + H.slot_s


def test_a_follow_up_on_a_failing_telescope_moves_whole_and_pre_empts_the_survey():
    q, blocks = busy_plan(n_tel=2)
    now = H.start + 2 * SPB * H.slot_s + 10.0
    too = follow_up(first=2 * SPB + 1, length=10)
    too = replace(too, end=too.start + 3 * H.slot_s)
    r = revise(q, [*blocks, too], now)
    (placed,) = follow_up_tasks(r.queues)
    other = "t1" if placed.telescope == "t0" else "t0"
    fails = reassign(r.queues, placed.telescope, now + 1.0)
    (moved,) = follow_up_tasks(fails.queues)
    assert moved.telescope == other and moved in fails.moved
    assert moved.end - moved.start == 3 * H.slot_s  # whole, never shared with a survey task
    assert moved.start < H.start + too.visible_slots[-1] * H.slot_s
    check_conservation(r.queues, placed.telescope, now + 1.0, fails)
    assert_valid_after(fails.queues, now + 1.0)
