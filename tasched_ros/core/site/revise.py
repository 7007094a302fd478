"""A new revision of the site's plan mid-horizon, or a new plan taking over from the one held.

The global level revises a site's slice of the running plan when a target of opportunity is
added or withdrawn (same plan id, higher revision). The site keeps what already happened --
finished tasks as history, tasks in progress carry on -- and a follow-up block takes the
telescopes that are free soonest: its task starts at the first slot boundary after their
visits in progress (all ``n_telescopes`` at one start) and lasts the block's length within its
visible run; the pending survey work it displaces is re-dispatched around it, like after a
fault (:func:`.dispatch.plan`), and what finds no room is missed and goes back to the global
level. The exposure in progress is not aborted: a queue change cannot free the mount before
the driver's visit ends (the driver keeps it busy until the visit's planned end). A withdrawn
block's pending tasks leave the queues and its time returns to the survey. A new plan (a
re-plan, the next horizon's) takes over from the plan held at its start (:func:`take_over`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import replace

from ..model import Horizon, Mode, SchedulingBlock, Site
from .dispatch import DispatchConfig, SiteQueues, dispatch_site, plan
from .reassign import Reassignment


def revise(state: SiteQueues, blocks: Sequence[SchedulingBlock], now: float) -> Reassignment:
    """Re-dispatch ``state`` for the revised ``blocks`` from ``now``.

    ``moved`` holds the follow-up tasks placed, ``missed`` the pending survey tasks of blocks
    still in the plan that found no room; a withdrawn block's tasks are neither. The pending
    reserves are dealt afresh. The follow-up placement itself is :func:`.dispatch.plan`'s, so
    a later re-dispatch (a telescope back, the dome reopening) places the block the same way.
    """
    wanted = {b.block_id for b in blocks}
    keep = {n: [t for t in q if not t.reserve and (t.end <= now or t.start < now)
                and (t.end <= now or t.block_id in wanted)]
            for n, q in state.queues.items()}
    kept = {t.task_id for q in keep.values() for t in q}
    pool = [(replace(t, telescope="", task_id=""), state.score(t))
            for q in state.queues.values() for t in q if t.reserve and t.end > now]
    at = {n: (q[-1].ra_deg, q[-1].dec_deg) for n, q in keep.items() if q}
    new = plan(replace(state, blocks=tuple(blocks)), now, keep=keep, pointing=at,
               reserve_pool=pool)
    follow_ups = [t for q in new.queues.values() for t in q
                  if t.mode == Mode.FOLLOW_UP and t.task_id not in kept]
    placed = {t.block_id for q in new.queues.values() for t in q if not t.reserve}
    pending = [t for q in state.queues.values() for t in q if not t.reserve and t.end > now]
    missed = [t for t in pending if t.block_id in wanted and t.block_id not in placed]
    return Reassignment(new, follow_ups, missed, [])


def take_over(state: SiteQueues | None, site: Site, blocks: Sequence[SchedulingBlock],
              horizon: Horizon, *, available: Iterable[str], at: float,
              reserve_blocks: Sequence[SchedulingBlock] = (),
              config: DispatchConfig = DispatchConfig()) -> SiteQueues:
    """A new plan's queues from ``at``, the instant it takes over from ``state`` (the plan held).

    A re-plan, or the next horizon's plan, takes over at a block boundary, where the survey
    visits of the plan held have ended; a follow-up visit is bound to no block and may be
    exposing there. The global level carries such a block into the new plan under its id
    (:meth:`~..loop.targets.TargetBook.new_plan`), and what the plan held began of a block the
    new plan carries stays as it ran -- a visit in progress goes on to its end, one done is
    history -- and counts against the block: the work in hand is neither cut nor done twice.
    Everything else is the new plan's dispatch from ``at``; ``state`` ``None`` (no plan held):
    :func:`.dispatch.dispatch_site`.
    """
    wanted = {b.block_id for b in blocks}
    keep = {} if state is None else {
        n: [t for t in q if not t.reserve and t.start < at and t.block_id in wanted]
        for n, q in state.queues.items()}
    keep = {n: q for n, q in keep.items() if q}
    pointing = {n: (q[-1].ra_deg, q[-1].dec_deg) for n, q in keep.items()}
    return dispatch_site(site, blocks, horizon, available=available, now=at, pointing=pointing,
                         reserve_blocks=reserve_blocks, config=config, keep=keep)
