"""Dynamic adjustment at a site (paper 3.4): move work when a telescope or the dome drops out.

Telescopes of one site see the same sky, so their tasks are interchangeable. A failed
telescope's pending tasks go to the others in one call, best score first, in three passes:
free time (no planned task, no reserve window), then time only a reserve would have used
(that reserve is trimmed or displaced), then a planned task's time shared with it. A task in
progress at the failure restarts elsewhere from the next slot boundary if enough of its window
is left. A follow-up task (a target of opportunity) goes first, to the telescope that can
start it soonest within its block's visible run, and pre-empts the survey work there, which
then moves like the failed telescope's own. Whatever finds no room is ``missed`` and goes back
to the global level.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..errors import InputError
from ..model import Horizon, Mode, ObservationTask
from ..slots import first_slot, longest_runs, slot_range, slot_time
from ..telescope.slew import slew_matrix_s
from .dispatch import (
    DispatchConfig,
    SiteQueues,
    SlotDemand,
    place_follow_up,
    place_reserve,
    plan,
    split_slots,
    up_mask,
)


@dataclass
class Reassignment:
    """The new site state, the tasks as moved (on their new telescope) and those given up."""

    queues: SiteQueues
    moved: list[ObservationTask]
    missed: list[ObservationTask]
    displaced: list[ObservationTask]


def reassign(state: SiteQueues, failed: str, now: float) -> Reassignment:
    """Take ``failed`` out of service at ``now`` and move its pending tasks to the others.

    With the dispatch settings the state was built with (``state.config``).
    """
    config = state.config
    if failed not in state.available:
        raise InputError(f"telescope {failed!r} is not in service at {state.site.name}",
                         source="reassign: failed", value=failed)
    horizon = state.horizon
    first = first_slot(horizon, now)
    others = [t.name for t in state.site.telescopes if t.name in state.available - {failed}]
    queues = {n: list(q) for n, q in state.queues.items()}
    history = [t for t in queues[failed] if t.end <= now]
    pending = [t for t in queues[failed] if t.end > now]
    queues[failed] = history
    missed: list[ObservationTask] = []
    moved: list[ObservationTask] = []
    displaced: list[ObservationTask] = []

    up = {n: up_mask(horizon, state.down.get(n, ()), first) for n in others}
    survey = [t for t in pending if not t.reserve and t.mode != Mode.FOLLOW_UP]
    for task in sorted((t for t in pending if t.mode == Mode.FOLLOW_UP and not t.reserve),
                       key=lambda t: (-state.score(t), t.task_id)):
        placed = _follow_up_elsewhere(state, queues, others, up, task, now)
        if placed is None:
            missed.append(task)
            continue
        moved.append(placed)
        hit = [t for t in queues[placed.telescope] if not t.reserve and t.start >= now
               and t is not placed and _overlaps(horizon, t, *_span(horizon, placed))]
        queues[placed.telescope] = [t for t in queues[placed.telescope] if t not in hit]
        survey += hit  # pre-empted: moved like the failed telescope's own work
    todo: list[tuple[ObservationTask, int, int]] = []
    for task in sorted(survey,
                       key=lambda t: (-state.score(t), t.task_id)):
        window = slot_range(horizon, task)
        lo, hi = max(window.start, first), window.stop
        if hi - lo >= config.min_task_slots and others:
            todo.append((task, lo, hi))
        else:
            missed.append(task)

    # the masks of a telescope's queue, kept until a placement changes that queue (``changed``):
    # the passes ask for them once per task and telescope (the fault -> queue time, #11)
    masks: dict[tuple[str, str, int], np.ndarray] = {}
    version = dict.fromkeys(others, 0)

    def changed(n: str) -> None:
        version[n] += 1

    def busy(n: str) -> np.ndarray:
        key = ("busy", n, version[n])
        if key not in masks:
            mask = ~up[n]
            for t in queues[n]:
                if not t.reserve:
                    mask[slot_range(horizon, t)] = True
            masks[key] = mask
        return masks[key]

    def reserved(n: str) -> np.ndarray:
        key = ("reserved", n, version[n])
        if key not in masks:
            mask = np.zeros(horizon.n_slots, dtype=bool)
            for t in queues[n]:
                if t.reserve and t.end > now:
                    mask[slot_range(horizon, t)] = True
            masks[key] = mask
        return masks[key]

    def into(blocked: Callable[[str], np.ndarray]) -> None:
        """One pass: place each remaining task in the longest run ``blocked`` leaves open."""
        rest = []
        for task, lo, hi in todo:
            best = None
            for n in others:
                if any(t.block_id == task.block_id for t in queues[n]):
                    continue
                window = np.zeros(horizon.n_slots, dtype=bool)
                window[lo:hi] = True
                s0, s1 = (int(x[0]) for x in longest_runs((window & ~blocked(n))[None, :]))
                if s1 - s0 < config.min_task_slots:
                    continue
                key = (-(s1 - s0), _slew_to(state, queues[n], n, task, s0))
                if best is None or key < best[0]:
                    best = (key, n, s0, s1)
            if best is None:
                rest.append((task, lo, hi))
                continue
            _, n, s0, s1 = best
            placed = _moved(task, n, horizon, s0, s1)
            displaced.extend(_trim_reserves(queues, n, state, s0, s1, now, config))
            queues[n].append(placed)
            changed(n)
            moved.append(placed)
        todo[:] = rest

    into(lambda n: busy(n) | reserved(n))
    into(busy)
    for task, lo, hi in todo:
        placed = _share(state, queues, others, busy, task, lo, hi, now, config)
        if placed is None:
            missed.append(task)
        else:
            changed(placed.telescope)
            moved.append(placed)

    for task in [t for t in pending if t.reserve]:
        target = min(others, key=lambda n: sum(t.reserve for t in queues[n]), default=None)
        new = None if target is None else place_reserve(
            task, target, horizon, up[target], sum(t.reserve for t in queues[target]), config)
        if new is None:
            missed.append(task)
        else:
            queues[target].append(new)
            moved.append(new)
    for n in queues:
        queues[n].sort(key=lambda t: (t.reserve, t.start))
    new_state = replace(state, queues=queues, available=frozenset(others))
    return Reassignment(new_state, moved, missed, displaced)


def close_site(state: SiteQueues, now: float) -> Reassignment:
    """The dome closes at ``now``: the planned tasks not finished are missed; spares wait.

    Every planned task not finished (in progress included) is missed; the spares wait for the
    reopening (:func:`reopen` deals them afresh). A spare is no block of the plan. Dropped
    here, a plan taken over under the closed dome had none once the dome reopened, and a
    closure and a take-over at one instant gave different queues in the order the node graph
    heard them and in the offline run's.
    """
    queues = {n: [t for t in q if t.end <= now or t.reserve] for n, q in state.queues.items()}
    missed = [t for q in state.queues.values() for t in q if t.end > now and not t.reserve]
    return Reassignment(replace(state, queues=queues), [], missed, [])


def restore(state: SiteQueues, telescope: str, now: float) -> SiteQueues:
    """``telescope`` is back in service: re-dispatch the site's remaining blocks from ``now``."""
    if telescope not in {t.name for t in state.site.telescopes}:
        raise InputError(f"unknown telescope {telescope!r} at {state.site.name}",
                         source="restore: telescope", value=telescope)
    return reopen(replace(state, available=state.available | {telescope}), now)


def reopen(state: SiteQueues, now: float) -> SiteQueues:
    """Re-dispatch the remaining blocks from ``now`` (dome reopened, or telescopes changed).

    Finished tasks stay as history and tasks in progress carry on; blocks they execute are not
    planned again. Blocks missed earlier whose window is still ahead are planned again. Pending
    reserves are dealt afresh.
    """
    keep = {n: [t for t in q if not t.reserve and (t.end <= now or t.start < now)]
            for n, q in state.queues.items()}
    pool = [(replace(t, telescope="", task_id=""), state.score(t))
            for q in state.queues.values() for t in q if t.reserve and t.end > now]
    at = {n: (q[-1].ra_deg, q[-1].dec_deg) for n, q in keep.items() if q}
    return plan(state, now, keep=keep, pointing=at, reserve_pool=pool)


def _follow_up_elsewhere(state: SiteQueues, queues: dict[str, list[ObservationTask]],
                         others: list[str], up: dict[str, np.ndarray], task: ObservationTask,
                         now: float) -> ObservationTask | None:
    """The failed telescope's follow-up ``task`` on another telescope, or None (no room).

    Placed as every re-dispatch places a follow-up block (:func:`.dispatch.place_follow_up`):
    at the soonest start in the block's visible run where a telescope has no work in progress,
    no other follow-up and no copy of the block; the survey work it covers is pre-empted.
    """
    block = next((b for b in state.blocks if b.block_id == task.block_id), None)
    if block is None:
        return None
    horizon = state.horizon
    free = {}
    for n in others:
        if any(t.block_id == task.block_id for t in queues[n]):
            continue
        free[n] = up[n].copy()
        for t in queues[n]:
            if not t.reserve and t.end > now and (t.start < now or t.mode == Mode.FOLLOW_UP):
                free[n][slot_range(horizon, t)] = False
    placed = place_follow_up(block, 1, horizon, free, first_slot(horizon, now),
                             state.config.min_task_slots)
    if not placed:
        return None
    queues[placed[0].telescope].append(placed[0])
    return placed[0]


def _span(horizon: Horizon, task: ObservationTask) -> tuple[int, int]:
    r = slot_range(horizon, task)
    return r.start, r.stop


def _moved(task: ObservationTask, telescope: str, horizon: Horizon, s0: int,
           s1: int) -> ObservationTask:
    return replace(task, telescope=telescope, task_id=f"{task.block_id}/{telescope}",
                   start=slot_time(horizon, s0), end=slot_time(horizon, s1))


def _slew_to(state: SiteQueues, queue: list[ObservationTask], name: str, task: ObservationTask,
             s0: int) -> float:
    """Slew seconds from where ``name`` points before slot ``s0`` to ``task``'s field."""
    t0 = slot_time(state.horizon, s0)
    before = [t for t in queue if not t.reserve and t.end <= t0]
    if not before:
        return 0.0
    last = max(before, key=lambda t: t.end)
    return float(slew_matrix_s([state.telescope(name)], np.array([last.ra_deg]),
                               np.array([last.dec_deg]), np.array([task.ra_deg]),
                               np.array([task.dec_deg]))[0, 0])


def _trim_reserves(queues: dict[str, list[ObservationTask]], name: str, state: SiteQueues,
                   s0: int, s1: int, now: float, config: DispatchConfig) -> list[ObservationTask]:
    """Cut slots [s0, s1) out of ``name``'s reserve windows; return the reserves left too short."""
    horizon = state.horizon
    allowed = np.ones(horizon.n_slots, dtype=bool)
    allowed[s0:s1] = False
    allowed[: first_slot(horizon, now)] = False
    kept, gone = [], []
    for t in queues[name]:
        if not t.reserve or t.end <= now or not _overlaps(horizon, t, s0, s1):
            kept.append(t)
            continue
        k = int(t.task_id.rsplit("/", 1)[-1])
        trimmed = place_reserve(t, name, horizon, allowed, k, config)
        (kept if trimmed is not None else gone).append(trimmed if trimmed is not None else t)
    queues[name] = kept
    return gone


def _overlaps(horizon: Horizon, task: ObservationTask, s0: int, s1: int) -> bool:
    r = slot_range(horizon, task)
    return r.start < s1 and s0 < r.stop


def _share(state: SiteQueues, queues: dict[str, list[ObservationTask]], others: list[str],
           busy: Callable[[str], np.ndarray], task: ObservationTask, lo: int, hi: int, now: float,
           config: DispatchConfig) -> ObservationTask | None:
    """Split a not-yet-started planned task's time between it and ``task`` (paper: shared SB).

    Tries the planned tasks overlapping ``task``'s window, largest overlap first; both must keep
    ``min_task_slots``. The order of the two is nearest-neighbour from the telescope's pointing.
    """
    horizon = state.horizon
    first = first_slot(horizon, now)
    options = []
    for n in others:
        if any(t.block_id == task.block_id for t in queues[n]):
            continue
        for p in queues[n]:
            r = slot_range(horizon, p)
            overlap = min(r.stop, hi) - max(r.start, lo)
            if not p.reserve and p.mode != Mode.FOLLOW_UP and r.start >= first and overlap > 0:
                options.append((-overlap, others.index(n), n, p, r))
    for *_, n, p, r in sorted(options, key=lambda o: o[:2]):
        free = ~busy(n)
        free[r] = True
        mine = SlotDemand(p.block_id, p.ra_deg, p.dec_deg, r.start, r.stop)
        theirs = SlotDemand(task.block_id, task.ra_deg, task.dec_deg, lo, hi)
        before = [t for t in queues[n] if not t.reserve and t.end <= p.start]
        at = (before[-1].ra_deg, before[-1].dec_deg) if before else (np.nan, np.nan)
        chunks, left = split_slots(state.telescope(n), at, [mine, theirs], free,
                                   config.min_task_slots)
        if left:
            continue
        span = {id(d): (s0, s1) for d, s0, s1 in chunks}
        queues[n].remove(p)
        queues[n].append(_moved(p, n, horizon, *span[id(mine)]))
        placed = _moved(task, n, horizon, *span[id(theirs)])
        queues[n].append(placed)
        queues[n].sort(key=lambda t: (t.reserve, t.start))
        return placed
    return None

