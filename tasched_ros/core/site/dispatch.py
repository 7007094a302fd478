"""Second scheduling level: one site's scheduling blocks -> per-telescope task queues.

Works on the horizon's slot grid (all windows are slot boundaries). Per 30-minute block, the
fields the global level assigned are matched to the site's available telescopes with
``linear_sum_assignment`` on the slew time from each telescope's previous pointing; when a block
holds more fields than there are telescopes, the telescopes share it: each takes a group of
fields, ordered nearest-neighbour from its pointing, and the block's slots are split between
them within each field's visible run. Reserve tasks ("spare, run only when the telescope would
otherwise idle") are the best-scoring fields visible at the site but not planned there.
See docs/site-dispatch.md.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..errors import InputError
from ..inputs.settings import Section, setting
from ..model import (
    Horizon,
    Mode,
    ObservationTask,
    SchedulingBlock,
    Site,
    Telescope,
)
from ..slots import first_slot, longest_runs, slot_range, slot_time, visible_run
from ..telescope.slew import slew_matrix_s

Interval = tuple[float, float]
_INFEASIBLE = 1e9


@dataclass(frozen=True)
class DispatchConfig(Section):
    n_reserve: int = setting(2, "reserve tasks per telescope (spare fields not planned here)",
                             lo=0, hi=100)
    min_task_slots: int = setting(1, "shortest task worth dispatching, in slots", lo=1, hi=288)
    split_blocks: bool = setting(True, "share a block between fields when it holds more fields "
                                       "than available telescopes (else the extra fields are "
                                       "unassigned)")


@dataclass
class SiteQueues:
    """The site scheduler's state: every telescope's queue plus what it was built from.

    ``queues[t]`` holds planned tasks ordered by start (no two overlap), then reserve tasks in rank
    order (best first; their windows may overlap planned tasks: they only run in idle time).
    Tasks that ended before the last update stay in the queue as history. ``expired`` are blocks
    whose window had passed at dispatch time; ``unassigned`` blocks no telescope could take.
    """

    site: Site
    horizon: Horizon
    queues: dict[str, list[ObservationTask]]
    unassigned: list[SchedulingBlock]
    expired: list[SchedulingBlock]
    available: frozenset[str]
    down: dict[str, tuple[Interval, ...]] = field(default_factory=dict)
    blocks: tuple[SchedulingBlock, ...] = ()
    reserve_score: dict[int, float] = field(default_factory=dict)
    #: the dispatch settings the queues were built with; every later re-dispatch (fault, dome,
    #: restore) uses the same ones, so offline and node runs cannot diverge on them
    config: DispatchConfig = DispatchConfig()

    def telescope(self, name: str) -> Telescope:
        return next(t for t in self.site.telescopes if t.name == name)

    def planned(self, name: str) -> list[ObservationTask]:
        return [t for t in self.queues.get(name, []) if not t.reserve]

    def reserves(self, name: str) -> list[ObservationTask]:
        return [t for t in self.queues.get(name, []) if t.reserve]

    def score(self, task: ObservationTask) -> float:
        """Global-level score of a planned task's block, or a reserve field's score."""
        if task.reserve:
            return self.reserve_score.get(task.field_id, 0.0)
        return next((b.score for b in self.blocks if b.block_id == task.block_id), 0.0)


def dispatch_site(site: Site, blocks: Sequence[SchedulingBlock], horizon: Horizon, *,
                  available: Iterable[str], now: float,
                  down: Mapping[str, Sequence[Interval]] | None = None,
                  pointing: Mapping[str, tuple[float, float]] | None = None,
                  reserve_blocks: Sequence[SchedulingBlock] = (),
                  config: DispatchConfig = DispatchConfig(),
                  keep: Mapping[str, Sequence[ObservationTask]] | None = None) -> SiteQueues:
    """Build the site's telescope queues from ``now`` on.

    ``down`` gives per-telescope unavailable intervals, ``pointing`` each telescope's current
    (ra, dec) for the first slew. Reserve tasks come from ``reserve_blocks``: the SitePlan's
    spares, chosen by the global level (``core/planning/reserves.py``). ``keep``: tasks already
    begun that count against their blocks and that the new queues go around (a plan taking
    over with a visit in hand, :func:`.revise.take_over`).
    """
    available = frozenset(available)
    _check_inputs(site, blocks, horizon, available)
    reserve_pool = _reserve_pool(reserve_blocks, horizon)
    queues = SiteQueues(site, horizon, {}, [], [], available,
                        {k: tuple(v) for k, v in (down or {}).items()}, tuple(blocks),
                        {r.field_id: s for r, s in reserve_pool}, config)
    return plan(queues, now, keep=keep or {}, pointing=pointing or {},
                reserve_pool=reserve_pool)


def plan(state: SiteQueues, now: float, *, keep: Mapping[str, Sequence[ObservationTask]],
         pointing: Mapping[str, tuple[float, float]],
         reserve_pool: Sequence[tuple[ObservationTask, float]]) -> SiteQueues:
    """(Re)plan ``state.blocks`` from ``now`` around the tasks in ``keep`` (history, in progress).

    Blocks already executed or kept count against their ``n_telescopes``; the rest are planned.
    """
    horizon, config = state.horizon, state.config
    names = [t.name for t in state.site.telescopes if t.name in state.available]
    tels = {t.name: t for t in state.site.telescopes}
    first = first_slot(horizon, now)
    free = {n: up_mask(horizon, state.down.get(n, ()), first) for n in names}
    queues: dict[str, list[ObservationTask]] = {n: list(keep.get(n, ())) for n in state.queues}
    for n in names:
        queues.setdefault(n, list(keep.get(n, ())))
        for t in queues[n]:
            free[n][slot_range(horizon, t)] = False
    at = {n: pointing.get(n, (np.nan, np.nan)) for n in names}
    done = Counter(t.block_id for q in keep.values() for t in q if not t.reserve)

    unassigned: list[SchedulingBlock] = []
    expired: list[SchedulingBlock] = []
    for b in sorted((b for b in state.blocks if b.mode == Mode.FOLLOW_UP
                     and b.n_telescopes > done[b.block_id]), key=lambda b: (-b.score, b.block_id)):
        placed = place_follow_up(b, b.n_telescopes - done[b.block_id], horizon, free, first,
                                  config.min_task_slots)
        for task in placed:
            queues[task.telescope].append(task)
            at[task.telescope] = (task.ra_deg, task.dec_deg)
        if not placed:
            unassigned.append(b)
    demands: dict[int, list[SlotDemand]] = {}
    for b in state.blocks:
        copies = b.n_telescopes - done[b.block_id]
        if copies <= 0 or b.mode == Mode.FOLLOW_UP:
            continue
        lo, hi = visible_run(horizon, b.visible_slots, 0)
        if hi - lo < config.min_task_slots:
            unassigned.append(b)
            continue
        lo = max(lo, first)
        if hi - lo < config.min_task_slots:
            expired.append(b)
            continue
        demands.setdefault(b.block_index, []).extend(
            SlotDemand.of_block(b, lo, hi) for _ in range(copies))

    spb = horizon.slots_per_block
    for index in sorted(demands):
        todo = sorted(demands[index], key=lambda d: (-d.block.score, d.key))
        span = slice(index * spb, (index + 1) * spb)
        here = [n for n in names if free[n][span].any()]
        groups, left = _group(todo, here, [tels[n] for n in here], at, free, config)
        for n, group in groups.items():
            chunks, rest = split_slots(tels[n], at[n], group, free[n], config.min_task_slots)
            left.extend(rest)
            for d, s0, s1 in chunks:
                queues[n].append(make_task(d.block, n, horizon, s0, s1))
                free[n][s0:s1] = False
                at[n] = d.radec
        unassigned.extend(dict.fromkeys(d.block for d in left))

    for n in names:
        queues[n].sort(key=lambda t: (t.reserve, t.start))
    _deal_reserves(queues, names, reserve_pool, state, first, config)
    return replace(state, queues=queues, unassigned=unassigned, expired=expired)


def place_follow_up(block: SchedulingBlock, copies: int, horizon: Horizon,
                     free: Mapping[str, np.ndarray], first: int,
                     min_slots: int) -> list[ObservationTask]:
    """Tasks of a follow-up ``block`` on ``copies`` telescopes, all at the soonest common start.

    A follow-up block is not bound to the survey block it was planned in: its task starts at
    the first slot from ``first`` at which ``copies`` telescopes are free together within its
    visible run, and lasts the block's length (cut at the run's end if ``min_slots`` still
    fit). Every re-dispatch -- a plan revision, a telescope back in service, the dome
    reopening -- places it so, before the survey work, which then goes around it. The slots
    taken are marked busy in ``free``; none placed: the empty list.
    """
    lo, hi = visible_run(horizon, block.visible_slots, first)
    length = round((block.end - block.start) / horizon.slot_s)
    soonest = {n: _first_free(~up, lo, hi, length, min_slots) for n, up in free.items()}
    chosen = sorted((n for n in free if soonest[n] is not None),
                    key=lambda n: (soonest[n], n))[:copies]
    if len(chosen) < copies:
        return []
    s0 = _first_free(np.logical_or.reduce([~free[n] for n in chosen]), lo, hi, length,
                     min_slots)
    if s0 is None:
        return []
    s1 = min(hi, s0 + length)
    for n in chosen:
        free[n][s0:s1] = False
    return [make_task(block, n, horizon, s0, s1) for n in chosen]


def _first_free(busy: np.ndarray, lo: int, hi: int, length: int, min_slots: int) -> int | None:
    """The first slot from ``lo`` where ``length`` free slots begin, or None.

    The run may be cut at ``hi`` (the end of the visible run) if ``min_slots`` still fit.
    """
    for s in range(lo, hi - min_slots + 1):
        if not busy[s:min(hi, s + length)].any():
            return s
    return None


@dataclass(eq=False)
class SlotDemand:
    """One telescope's worth of a field (a block copy, or a task), with its window [lo, hi)."""

    key: str
    ra_deg: float
    dec_deg: float
    lo: int
    hi: int
    block: SchedulingBlock | None = None

    @classmethod
    def of_block(cls, block: SchedulingBlock, lo: int, hi: int) -> SlotDemand:
        return cls(block.block_id, block.ra_deg, block.dec_deg, lo, hi, block)

    @property
    def radec(self) -> tuple[float, float]:
        return self.ra_deg, self.dec_deg


def _group(todo: list[SlotDemand], names: list[str], tels: list[Telescope],
           at: Mapping[str, tuple[float, float]], free: Mapping[str, np.ndarray],
           config: DispatchConfig) -> tuple[dict[str, list[SlotDemand]], list[SlotDemand]]:
    """Give each telescope its fields for one block: rounds of min-slew matching, best score first.

    Round r matches the r-th chunk of ``len(names)`` demands; a telescope's pointing for the next
    round is the field it got in this one. A copy of a block never goes twice to one telescope.
    """
    if not names:
        return {}, list(todo)
    groups: dict[str, list[SlotDemand]] = {n: [] for n in names}
    left = [] if config.split_blocks else todo[len(names):]
    if not config.split_blocks:
        todo = todo[: len(names)]
    here = {n: at[n] for n in names}
    for chunk in (todo[i:i + len(names)] for i in range(0, len(todo), len(names))):
        ra = np.array([here[n][0] for n in names])
        dec = np.array([here[n][1] for n in names])
        cost = slew_matrix_s(tels, ra, dec, np.array([d.ra_deg for d in chunk]),
                             np.array([d.dec_deg for d in chunk]))
        for i, n in enumerate(names):
            taken = {d.key for d in groups[n]}
            for j, d in enumerate(chunk):
                if (d.key in taken
                        or free[n][d.lo:d.hi].sum() < config.min_task_slots):
                    cost[i, j] += _INFEASIBLE
        rows, cols = linear_sum_assignment(cost)
        placed = set()
        for i, j in zip(rows, cols, strict=True):
            if cost[i, j] < _INFEASIBLE:
                groups[names[i]].append(chunk[j])
                here[names[i]] = chunk[j].radec
                placed.add(j)
        left.extend(d for j, d in enumerate(chunk) if j not in placed)
    return {n: g for n, g in groups.items() if g}, left


def split_slots(telescope: Telescope, at: tuple[float, float], items: Sequence[SlotDemand],
                free: np.ndarray, min_slots: int
                ) -> tuple[list[tuple[SlotDemand, int, int]], list[SlotDemand]]:
    """Order ``items`` nearest-neighbour from ``at`` and cut the free slots between them.

    At each cursor the telescope takes the nearest field visible there, for an equal share of the
    slots still ahead (at least ``min_slots``, never past that field's window or a busy slot).
    Returns (item, first slot, end slot) chunks and the items that found no room.
    """
    remaining = list(items)
    chunks: list[tuple[SlotDemand, int, int]] = []
    left: list[SlotDemand] = []
    cursor = min((d.lo for d in remaining), default=0)
    while remaining:
        fits = [d for d in remaining if d.hi - max(cursor, d.lo) >= min_slots]
        left.extend(d for d in remaining if d not in fits)
        remaining = fits
        if not remaining:
            break
        visible = [d for d in remaining if d.lo <= cursor]
        if not visible:
            cursor = min(d.lo for d in remaining)
            continue
        if not free[cursor]:
            cursor += 1
            continue
        busy = np.flatnonzero(~free[cursor:])
        run_end = cursor + (int(busy[0]) if busy.size else free.size - cursor)
        cost = slew_matrix_s([telescope], np.array([at[0]]), np.array([at[1]]),
                             np.array([d.ra_deg for d in visible]),
                             np.array([d.dec_deg for d in visible]))[0]
        pick = visible[int(np.argmin(cost))]
        span_end = max(d.hi for d in remaining)
        share = max(min_slots, (span_end - cursor) // len(remaining))
        end = min(cursor + share, pick.hi, run_end)
        if end - cursor < min_slots:  # only a short free run can cut it: skip the run
            cursor = run_end
            continue
        chunks.append((pick, cursor, end))
        remaining.remove(pick)
        at = pick.radec
        cursor = end
    return chunks, left


def make_task(block: SchedulingBlock, telescope: str, horizon: Horizon, s0: int,
              s1: int) -> ObservationTask:
    """The task executing ``block`` on ``telescope`` over slots [s0, s1)."""
    return ObservationTask(
        task_id=f"{block.block_id}/{telescope}", block_id=block.block_id, field_id=block.field_id,
        ra_deg=block.ra_deg, dec_deg=block.dec_deg, site=block.site, telescope=telescope,
        start=slot_time(horizon, s0), end=slot_time(horizon, s1), filter=block.filter,
        exposure_s=block.exposure_s, priority=block.priority, mode=block.mode)


def _reserve_pool(reserve_blocks: Sequence[SchedulingBlock],
                  horizon: Horizon) -> list[tuple[ObservationTask, float]]:
    """Reserve task templates (no telescope yet) with their scores."""
    pool = []
    for b in reserve_blocks:
        lo, hi = visible_run(horizon, b.visible_slots, 0)
        pool.append((ObservationTask(
            task_id="", block_id=b.block_id, field_id=b.field_id, ra_deg=b.ra_deg,
            dec_deg=b.dec_deg, site=b.site, telescope="", start=slot_time(horizon, lo),
            end=slot_time(horizon, hi), reserve=True, filter=b.filter, exposure_s=b.exposure_s,
            priority=b.priority, mode=b.mode), b.score))
    return pool


def _deal_reserves(queues: dict[str, list[ObservationTask]], names: Sequence[str],
                   pool: Sequence[tuple[ObservationTask, float]], state: SiteQueues, first: int,
                   config: DispatchConfig) -> None:
    """Deal reserves round-robin in rank order, ``n_reserve`` per telescope: no field doubles."""
    if not names:
        return
    slots = {n: config.n_reserve - len([t for t in queues[n] if t.reserve]) for n in names}
    order = iter(sorted(pool, key=lambda p: -p[1]))
    while any(v > 0 for v in slots.values()):
        for n in names:
            if slots[n] <= 0:
                continue
            entry = next(order, None)
            if entry is None:
                return
            up = up_mask(state.horizon, state.down.get(n, ()), first)
            k = sum(t.reserve for t in queues[n])
            task = place_reserve(entry[0], n, state.horizon, up, k, config)
            if task is not None:
                queues[n].append(task)
                slots[n] -= 1


def place_reserve(task: ObservationTask, telescope: str, horizon: Horizon, allowed: np.ndarray,
                  k: int, config: DispatchConfig) -> ObservationTask | None:
    """``task`` as reserve ``k`` of ``telescope``, its window cut to the longest allowed run."""
    mask = np.zeros(horizon.n_slots, dtype=bool)
    mask[slot_range(horizon, task)] = True
    lo, hi = longest_runs((mask & allowed)[None, :])
    if hi[0] - lo[0] < config.min_task_slots:
        return None
    return replace(task, telescope=telescope,
                   task_id=f"{task.site}/reserve/{task.field_id}/{telescope}/{k}",
                   start=slot_time(horizon, lo[0]), end=slot_time(horizon, hi[0]))


def take_reserve(state: SiteQueues, telescope: str, now: float
                 ) -> tuple[SiteQueues, ObservationTask | None]:
    """The reserve ``telescope`` runs now (its own first, then another's), consumed site-wide.

    Returns the new state (the reserve gone from its owner's queue) and the task, re-addressed to
    ``telescope``, starting no earlier than ``now``; None when no reserve window holds ``now``.
    """
    if telescope not in state.available:
        raise InputError(f"telescope {telescope!r} is not available at {state.site.name}",
                         source="take_reserve: telescope", value=telescope)
    owners = [telescope] + [n for n in state.queues if n != telescope and n in state.available]
    for owner in owners:
        usable = [t for t in state.reserves(owner) if t.start <= now < t.end]
        if usable:
            best = max(usable, key=lambda t: (state.score(t), -t.field_id))
            queues = dict(state.queues)
            queues[owner] = [t for t in queues[owner] if t is not best]
            k = best.task_id.rsplit("/", 1)[-1]
            taken = replace(best, telescope=telescope, start=max(best.start, now),
                            task_id=f"{best.site}/reserve/{best.field_id}/{telescope}/{k}")
            return replace(state, queues=queues), taken
    return state, None


def up_mask(horizon: Horizon, down: Sequence[Interval], first: int) -> np.ndarray:
    """Slots from ``first`` on that overlap none of the ``down`` intervals."""
    starts = horizon.slot_starts()
    up = np.arange(horizon.n_slots) >= first
    if len(down):
        iv = np.asarray(down, dtype=np.float64).reshape(-1, 2)
        hit = ((starts[:, None] < iv[None, :, 1])
               & (starts[:, None] + horizon.slot_s > iv[None, :, 0]))
        up &= ~hit.any(axis=1)
    return up


def _check_inputs(site: Site, blocks: Sequence[SchedulingBlock], horizon: Horizon,
                  available: frozenset[str]) -> None:
    names = {t.name for t in site.telescopes}
    unknown = sorted(available - names)
    if unknown:
        raise InputError(f"unknown telescope {unknown[0]!r} at site {site.name!r}",
                         source="dispatch_site: available", value=unknown[0])
    seen: set[str] = set()
    for row, b in enumerate(blocks):
        if b.site != site.name:
            raise InputError(f"block {b.block_id!r} belongs to site {b.site!r}, not {site.name!r}",
                             source="dispatch_site: blocks", row=row, value=b.site)
        if b.block_id in seen:
            raise InputError(f"duplicate block id {b.block_id!r}", source="dispatch_site: blocks",
                             row=row, value=b.block_id)
        seen.add(b.block_id)
        bad = [s for s in b.visible_slots if not 0 <= s < horizon.n_slots]
        if bad:
            raise InputError(f"visible slot {bad[0]} outside the {horizon.n_slots}-slot horizon",
                             source="dispatch_site: blocks", row=row, value=bad[0])
        if b.n_telescopes < 1:
            raise InputError("n_telescopes must be >= 1", source="dispatch_site: blocks", row=row,
                             value=b.n_telescopes)
