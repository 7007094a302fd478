"""Re-plans: what one covers, how plans of a horizon are ordered, and when one is due.

A replan covers the rest of the running horizon with the telescopes still in service; the
node's Replan service and the automatic re-plans use the same functions, so a replanned block
lines up with the blocks it replaces. Plans of a horizon are ``<plan>``, ``<plan>-replan1``, ...:
a site orders them by that number (:func:`replan_number`) and never goes back to an older one.
:class:`ReplanWatch` turns the sites' reports into automatic re-plans (``replan`` section).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..model import Horizon, Site
from ..planning.replan_config import ReplanConfig

REPLAN_MARK = "-replan"


def replan_id(first_plan_id: str, n: int) -> str:
    """The id of the horizon's ``n``-th re-plan."""
    return f"{first_plan_id}{REPLAN_MARK}{n}"


def replan_number(plan_id: str) -> int:
    """0 for a horizon's first plan, ``n`` for ``<plan>-replan<n>``."""
    _, mark, n = plan_id.rpartition(REPLAN_MARK)
    return int(n) if mark and n.isdigit() else 0


def first_plan_id(plan_id: str) -> str:
    """The horizon's first plan's id, for any plan of it."""
    return plan_id.rpartition(REPLAN_MARK)[0] if replan_number(plan_id) else plan_id


def superseded(plan_id: str, held: str) -> bool:
    """``plan_id`` is an older plan of the horizon ``held`` belongs to (a site ignores it).

    A latched or pulled first plan arriving after its re-plan, or a re-plan after a later one:
    the site keeps what it executes, so it never runs a stale and a new plan at once.
    """
    return (bool(held) and first_plan_id(plan_id) == first_plan_id(held)
            and replan_number(plan_id) < replan_number(held))


def in_force_until(starts: Mapping[str, float]) -> dict[str, float]:
    """Per plan id, the instant the next re-plan of its horizon took over (``inf``: none did).

    ``starts``: plan id -> its horizon's start. A plan's blocks before that instant are what
    ran under it; from there on the re-plan's blocks were the sites' work. The feedback weights
    and the night's accounting both count a plan's blocks only up to it.
    """
    by_horizon: dict[str, list[str]] = {}
    for plan_id in starts:
        by_horizon.setdefault(first_plan_id(plan_id), []).append(plan_id)
    until = dict.fromkeys(starts, math.inf)
    for same in by_horizon.values():
        same.sort(key=replan_number)
        for plan_id, after in zip(same, same[1:]):
            until[plan_id] = starts[after]
    return until


def replan_horizon(horizon: Horizon, t: float) -> Horizon | None:
    """The part of ``horizon`` from the first block boundary at or after ``t``.

    Blocks keep the original grid, so a replanned block lines up with the ones it replaces;
    ``None`` when no block is left.
    """
    k = max(0, math.ceil((t - horizon.start) / horizon.block_s))
    start = horizon.block_start(k)
    if start >= horizon.end:
        return None
    return Horizon(start, horizon.end - start, horizon.slot_s, horizon.block_s)


def take_over_instant(horizon: Horizon, now: float) -> float:
    """Where a plan of the running day, on ``horizon``, heard at ``now`` takes over.

    From its start while that is less than one block ago: what began under the held plan since
    never ran (the driver undoes it, as offline). Later -- the link was down, or the site deaf
    -- from the next block boundary at or after ``now`` (the horizon's end at the latest): the
    held plan's survey visits end there with their block, where a take-over from ``now``
    itself would cut those in progress that the new plan does not carry.
    """
    if now < horizon.start + horizon.block_s:
        return horizon.start
    return min(horizon.block_start(math.ceil((now - horizon.start) / horizon.block_s)),
               horizon.end)


def replan_capacity(sites: Sequence[Site], in_service: Mapping[str, int],
                    horizon: Horizon) -> np.ndarray:
    """int[site, block]: each site's telescopes in service (every one where unknown)."""
    counts = [in_service.get(s.name, s.n_telescopes) for s in sites]
    return np.repeat(np.array(counts, np.int64)[:, None], horizon.n_blocks, axis=1)


@dataclass(frozen=True)
class ReplanRequest:
    """One re-plan of a running horizon: the rest it covers, its id, the telescopes, why."""

    horizon: Horizon  # from the block boundary at or after the instant it was decided
    plan_id: str
    capacity: np.ndarray  # int[site, block] of ``horizon``
    reason: str
    decided_at: float  # sim time: it plans from the observations ended by then


@dataclass(frozen=True)
class Trigger:
    """An automatic re-plan due now: why, and the telescopes per site it may plan on."""

    reasons: tuple[str, ...]
    in_service: dict[str, int]

    @property
    def reason(self) -> str:
        return "automatic: " + "; ".join(self.reasons)


@dataclass
class ReplanWatch:
    """Which telescopes each site has had out, since when, against what the plan counted on.

    Fed by the sites' reports (sim-time stamps: a report goes out on every change of a
    telescope or the dome) and the global scheduler's silent sites. A site reporting no
    telescope at all is *closed* (dome shut, or everything down) once that lasted
    ``closed_after_s`` of the time the day's forecast (:meth:`forecast`) had it open -- a
    closure the forecast foresaw is already in the plan's visibility --; otherwise a telescope
    missing from its reports is *out* after ``out_of_service_after_s``; a silent site has none
    (``on_silent``). When what that leaves differs from what the running plan was made for and
    ``min_interval_s`` passed since that plan, :meth:`due` returns a :class:`Trigger`; the
    re-plan's :meth:`planned` resets both.
    """

    sites: Sequence[Site]
    down_since: dict[tuple[str, str], float] = field(default_factory=dict)
    assumed: dict[str, int] = field(default_factory=dict)  # per site, what the plan counted on
    planned_at: float = -math.inf
    day: Horizon | None = None  # the horizon of ``open_slots``
    open_slots: np.ndarray | None = None  # bool[site, slot] forecast open (None: all open)
    heard_at: float = -math.inf  # the instant of the latest report that changed a site's list
    heard: dict[str, frozenset[str]] = field(default_factory=dict)  # each site's latest list

    def forecast(self, day: Horizon, open_slots: np.ndarray | None) -> None:
        """The forecast the day's plans were made with (``None``: clear, no weather model)."""
        self.day, self.open_slots = day, open_slots

    def unforeseen_s(self, site: int, since: float, t: float) -> float:
        """Seconds of ``[since, t]`` the forecast had ``site`` open (outside the day: all)."""
        if self.open_slots is None or self.day is None:
            return t - since
        h = self.day
        edges = h.start + h.slot_s * np.arange(h.n_slots + 1)
        inside = np.clip(np.minimum(edges[1:], t) - np.maximum(edges[:-1], since), 0.0, None)
        outside = max(t - since, 0.0) - float(inside.sum())
        return float(inside[self.open_slots[site]].sum()) + outside

    def report(self, site: str, available: Iterable[str], t: float) -> bool:
        """A site's report at sim time ``t`` naming its telescopes in service; True if news.

        One that repeats the site's last list (a sign of life, a result's report) changes
        nothing, so it does not move :attr:`heard_at` either: in the node graph such reports
        come stamped at the instant the sim clock holds, just past the one a re-plan fell due
        at, and read as news they moved that re-plan a block later than the offline run's.
        """
        up = frozenset(available)
        if self.heard.get(site) == up:
            return False
        self.heard[site] = up
        self.heard_at = max(self.heard_at, t)
        for s in self.sites:
            if s.name != site:
                continue
            for tel in s.telescopes:
                if tel.name in up:
                    self.down_since.pop((site, tel.name), None)
                else:
                    self.down_since.setdefault((site, tel.name), t)
        return True

    def planned(self, in_service: Mapping[str, int], t: float) -> None:
        """A plan made at sim time ``t`` for ``in_service`` telescopes (missing: all of them)."""
        self.assumed = {s.name: in_service.get(s.name, s.n_telescopes) for s in self.sites}
        self.planned_at = t

    def settled(self, t: float, config: ReplanConfig,
                silent: Iterable[str] = ()) -> dict[str, int]:
        """Telescopes per site once the rules of the class docstring are applied at ``t``."""
        silent = set(silent) if config.on_silent else set()
        out = {}
        for i, s in enumerate(self.sites):
            since = [self.down_since[s.name, tel.name] for tel in s.telescopes
                     if (s.name, tel.name) in self.down_since]
            if s.name in silent or (len(since) == s.n_telescopes
                                    and t >= self.closes_at(i, config.closed_after_s)):
                out[s.name] = 0
            elif len(since) == s.n_telescopes:  # closed, not for long enough: as planned
                out[s.name] = self.assumed.get(s.name, s.n_telescopes)
            else:  # instants compared, not durations: the same float rule as next_due's
                out[s.name] = s.n_telescopes - sum(t >= d + config.out_of_service_after_s
                                                   for d in since)
        return out

    def due(self, t: float, config: ReplanConfig, silent: Iterable[str] = ()) -> Trigger | None:
        """The re-plan due at ``t`` (``None``: off, too soon, or nothing changed)."""
        if not config.enabled or t < self.planned_at + config.min_interval_s:
            return None
        silent = set(silent)
        now = self.settled(t, config, silent)
        reasons = []
        for s in self.sites:
            before, after = self.assumed.get(s.name, s.n_telescopes), now[s.name]
            if after < before:
                reasons.append(self.why_down(s, t, config, silent))
            elif after > before and config.on_return:
                reasons.append(f"{s.name} back ({after} of {s.n_telescopes} telescope(s))")
        return Trigger(tuple(reasons), now) if reasons else None

    def why_down(self, site: Site, t: float, config: ReplanConfig, silent: set[str]) -> str:
        if site.name in silent and config.on_silent:
            return f"{site.name} silent"
        down = {tel.name: t - self.down_since[site.name, tel.name] for tel in site.telescopes
                if (site.name, tel.name) in self.down_since}
        if len(down) == site.n_telescopes:
            closed = self.closed_s(list(self.sites).index(site), t)
            return f"{site.name} closed for {closed / 60:.0f} min (forecast open)"
        return ", ".join(f"{site.name}/{n} out for {d / 60:.0f} min" for n, d in down.items()
                         if d >= config.out_of_service_after_s)

    def next_due(self, t0: float, t1: float, config: ReplanConfig) -> float | None:
        """The first instant of ``[t0, t1)`` at which :meth:`due` fires if no report comes.

        Between reports :meth:`due` changes only where a rule's time runs out (the interval
        since the plan, a telescope's ``out_of_service_after_s``, a closure's
        ``closed_after_s`` of forecast-open time): those instants are tried in order. The
        offline run stops every site there to re-plan, where the node's clock finds it due.
        Silent sites are the node's alone (wall time): none here. Nothing is due before the
        latest report: the rules read the reports as they stand.
        """
        if not config.enabled:
            return None
        t0 = max(t0, self.heard_at)
        gate = self.planned_at + config.min_interval_s
        tries = {t0, gate}
        for i, s in enumerate(self.sites):
            down = [self.down_since[s.name, tel.name] for tel in s.telescopes
                    if (s.name, tel.name) in self.down_since]
            tries.update(d + config.out_of_service_after_s for d in down)
            if len(down) == s.n_telescopes:
                tries.add(self.closes_at(i, config.closed_after_s))
        return next((t for t in sorted(tries) if t0 <= t < t1 and t >= gate
                     and self.due(t, config) is not None), None)

    def closes_at(self, site: int, need_s: float) -> float:
        """When the site's present closure will have lasted ``need_s`` of forecast-open time.

        The inverse of :meth:`closed_s`: the open slots of the day's forecast count, and all
        the time outside the day.
        """
        since = self.closed_since(site)
        if self.open_slots is None or self.day is None:
            return since + need_s
        h = self.day
        edges = h.start + h.slot_s * np.arange(h.n_slots + 1)
        is_open = self.open_slots[site]
        lo = np.concatenate([[-math.inf], edges[:-1][is_open], [h.end]])
        hi = np.concatenate([[h.start], edges[1:][is_open], [math.inf]])
        begin = np.maximum(lo, since)
        length = np.clip(hi - begin, 0.0, None)
        before = np.concatenate([[0.0], np.cumsum(length)[:-1]])
        k = int(np.searchsorted(before + length, need_s))  # the interval where it is reached
        return float(begin[k] + need_s - before[k])

    def closed_s(self, site: int, t: float) -> float:
        """How long of the site's present closure (all telescopes down) the forecast had open."""
        return self.unforeseen_s(site, self.closed_since(site), t)

    def closed_since(self, site: int) -> float:
        """When the site's present closure began: its last telescope's report, to the nearest ms.

        The graph stamps a report a microsecond after the modelled instant it shows (the sim
        clock holds there until every driver took the change in); offline it is the instant
        itself. Counted from the millisecond, both closures reach ``closed_after_s`` at the
        same instant -- else one that reaches it exactly at the end of a forecast-open slot
        offline would reach it a whole forecast-closed stretch later in the graph.
        """
        s = self.sites[site]
        since = max(self.down_since[s.name, tel.name] for tel in s.telescopes)
        return round(since * 1e3) / 1e3
