"""A new revision of the site's plan mid-horizon: follow-up blocks pre-empt the survey.

The global level revises a site's slice of the running plan when a target of opportunity is
added or withdrawn (same plan id, higher revision). The site keeps what already happened --
finished tasks as history, survey tasks in progress carry on -- except on the telescopes a
follow-up block takes: there its task goes in at the next slot boundary and whatever it
displaces is re-dispatched, like after a fault, around it (:func:`.dispatch.plan`); survey work
that finds no room is missed and goes back to the global level. A withdrawn block's pending
tasks leave the queues and its time returns to the survey.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from ..model import Mode, ObservationTask, SchedulingBlock
from ..slots import first_slot, slot_range, visible_run
from .dispatch import SiteQueues, make_task, plan
from .reassign import Reassignment


def revise(state: SiteQueues, blocks: Sequence[SchedulingBlock], now: float) -> Reassignment:
    """Re-dispatch ``state`` for the revised ``blocks`` from ``now``.

    ``moved`` holds the follow-up tasks placed, ``missed`` the pending survey tasks of blocks
    still in the plan that found no room; a withdrawn block's tasks are neither. The pending
    reserves are dealt afresh.
    """
    horizon = state.horizon
    first = first_slot(horizon, now)
    wanted = {b.block_id for b in blocks}
    keep = {n: [t for t in q if not t.reserve and (t.end <= now or t.start < now)
                and (t.end <= now or t.block_id in wanted)]
            for n, q in state.queues.items()}
    started = {t.block_id for q in keep.values() for t in q}
    follow_ups: list[ObservationTask] = []
    for b in sorted(blocks, key=lambda b: (-b.score, b.block_id)):
        if b.mode != Mode.FOLLOW_UP or b.block_id in started:
            continue
        lo, hi = visible_run(horizon, b.visible_slots, first)
        if hi - lo < state.config.min_task_slots:
            continue
        free = [n for n in _by_idleness(state, keep, lo, hi) if n in state.available]
        for n in free[: b.n_telescopes]:
            # pre-empt: the telescope's survey task in progress yields at the boundary
            keep[n] = [t for t in keep[n] if t.end <= now or t.mode == Mode.FOLLOW_UP]
            task = make_task(b, n, horizon, lo, hi)
            keep[n].append(task)
            follow_ups.append(task)
    pool = [(replace(t, telescope="", task_id=""), state.score(t))
            for q in state.queues.values() for t in q if t.reserve and t.end > now]
    at = {n: (q[-1].ra_deg, q[-1].dec_deg) for n, q in keep.items() if q}
    new = plan(replace(state, blocks=tuple(blocks)), now, keep=keep, pointing=at,
               reserve_pool=pool)
    placed = {t.block_id for q in new.queues.values() for t in q if not t.reserve}
    pending = [t for q in state.queues.values() for t in q if not t.reserve and t.end > now]
    missed = [t for t in pending if t.block_id in wanted and t.block_id not in placed]
    return Reassignment(new, follow_ups, missed, [])


def _by_idleness(state: SiteQueues, keep: dict[str, list[ObservationTask]], lo: int,
                 hi: int) -> list[str]:
    """Telescopes ordered by how little kept work (in progress) overlaps slots [lo, hi)."""
    def busy(n: str) -> tuple[int, str]:
        taken = 0
        for t in keep.get(n, ()):
            r = slot_range(state.horizon, t)
            taken += max(0, min(r.stop, hi) - max(r.start, lo))
        return taken, n
    return sorted((t.name for t in state.site.telescopes), key=busy)
