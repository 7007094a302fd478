"""A new revision of the site's plan mid-horizon: follow-up blocks pre-empt the survey.

The global level revises a site's slice of the running plan when a target of opportunity is
added or withdrawn (same plan id, higher revision). The site keeps what already happened --
finished tasks as history, tasks in progress carry on -- and a follow-up block takes the
telescopes that are free soonest: its task starts at the first slot boundary after their
visits in progress (all ``n_telescopes`` at one start) and lasts the block's length within its
visible run; the pending survey work it displaces is re-dispatched around it, like after a
fault (:func:`.dispatch.plan`), and what finds no room is missed and goes back to the global
level. The exposure in progress is not aborted: a queue change cannot free the mount before
the driver's visit ends (the driver keeps it busy until the visit's planned end). A withdrawn
block's pending tasks leave the queues and its time returns to the survey.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from ..model import Horizon, Mode, ObservationTask, SchedulingBlock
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
    min_slots = state.config.min_task_slots
    for b in sorted(blocks, key=lambda b: (-b.score, b.block_id)):
        if b.mode != Mode.FOLLOW_UP or b.block_id in started:
            continue
        lo, hi = visible_run(horizon, b.visible_slots, first)
        length = round((b.end - b.start) / horizon.slot_s)
        busy = {n: _busy(horizon, keep.setdefault(n, []), now) for n in state.available}
        soonest = {n: _first_free(busy[n], lo, hi, length, min_slots) for n in busy}
        chosen = sorted((n for n in busy if soonest[n] is not None),
                        key=lambda n: (soonest[n], n))[: b.n_telescopes]
        together = np.logical_or.reduce([busy[n] for n in chosen]) if chosen else None
        s0 = None if len(chosen) < b.n_telescopes else _first_free(together, lo, hi, length,
                                                                    min_slots)
        if s0 is None:
            continue  # dispatch places what it can; the rest is reported missed
        s1 = min(hi, s0 + length)
        for n in chosen:
            task = make_task(b, n, horizon, s0, s1)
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


def _busy(horizon: Horizon, kept: Sequence[ObservationTask], now: float) -> np.ndarray:
    """Slots a telescope cannot give a follow-up: the past, its kept work still to run."""
    mask = np.zeros(horizon.n_slots, dtype=bool)
    mask[: first_slot(horizon, now)] = True
    for t in kept:
        if t.end > now:
            mask[slot_range(horizon, t)] = True
    return mask


def _first_free(busy: np.ndarray, lo: int, hi: int, length: int, min_slots: int) -> int | None:
    """The first slot from ``lo`` where ``length`` free slots begin, or None.

    The run may be cut at ``hi`` (the end of the visible run) if ``min_slots`` still fit.
    """
    for s in range(lo, hi - min_slots + 1):
        if not busy[s:min(hi, s + length)].any():
            return s
    return None
