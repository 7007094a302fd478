"""The global level's targets of opportunity through a horizon: plan, cancel, observe, expire.

:class:`TargetBook` holds every submitted target, keeps each state change in the ledger (so a
restarted scheduler reloads them) and the follow-up blocks of the running plan per site. Every
change that moves a block says which sites' plans changed: the node publishes those sites a new
SitePlan revision. It runs in the thread that owns the ledger.

A target moves through its visits here (a single target is the one-visit case: one code path):
a COMPLETED, quality-ok result of the visit planned counts it (``visits_done``) and plans the
next from that moment -- in this horizon if its interval allows, else with a later plan
(:meth:`TargetBook.new_plan`), at whichever site can start it soonest. The done visit's blocks
stay in the running plan like an OBSERVED target's (another copy may still be exposing); a
result of an earlier visit's block never counts again, as it is not the visit planned. Any
other result -- failed, aborted, skipped or poor -- plans the same visit again at once, and so
does silence: a visit with no result ``follow_up.result_grace_s`` after its blocks' planned
end (:meth:`TargetBook.tick`; a site dropped it, or its result is stuck behind a cut link --
should it arrive later and be good, it still counts, as any moved block's does). A new plan
taking over while a visit may be under way (a re-plan, the next horizon's) carries its blocks
as they are (:meth:`TargetBook.in_hand`) rather than planning it again: never cut, never twice.
The book numbers each site's SitePlan revisions of the running plan and keeps them in the
ledger with the blocks after every change (:meth:`~..survey.ledger.Ledger.record_follow_ups`):
a restarted global scheduler's book starts from them, so the plan it sends again holds the
visits in hand as the sites do, at the revision they hold, and its next change goes above it.

A region target is tiled into pointings (:mod:`~tasched_ros.core.planning.region`) when it is
submitted -- those observable in the running horizon first (only those if its window ends in
it) --; each pointing is a target of its own (``<id>/p<k>``, in the greedy's order, priority
scaled by the probability it adds), so planning, pre-emption, cancel, expiry and restarts are
those of any target. The region target itself is never planned: its state follows its pointings' --
SCHEDULED while one is, OBSERVED once all are final and one was observed, EXPIRED if none
was -- and its ``covered_probability`` is that of the union of the OBSERVED pointings.
Cancelling it cancels its open pointings.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TypeVar

import numpy as np

from ..errors import InputError
from ..model import FieldCatalog, Horizon, ObservationRecord, Outcome, SchedulingBlock, Site
from ..planning.follow_up import (
    FollowUpChoice,
    FollowUpConfig,
    carry_over,
    held_telescopes,
    observable,
    plan_target,
    plan_together,
)
from ..planning.region import (
    RegionSpec,
    SkyRegion,
    candidate_pointings,
    covered_curve,
    covered_probability,
    tile,
    working_level,
)
from ..sky.ephemeris import Ephemeris
from ..sky.visibility import VisibilityConfig
from ..survey.ledger import Ledger
from ..survey.targets import Target, TargetStatus


class Refused(ValueError):
    """A target (or a cancel) the book does not take; the message says why."""


@dataclass(eq=False)
class RunningPlan:
    """What the follow-up planning reads of the plan being executed.

    ``plan_id`` names it: the same plan sent again (a restart) carries every block as it is.
    """

    horizon: Horizon
    ephemeris: Ephemeris | None = None
    forecast_open: np.ndarray | None = None
    plan_id: str = ""


F = TypeVar("F", bound=Callable)


def _atomic(method: F) -> F:
    """The method's ledger writes -- the targets' states and the plan's blocks -- commit together.

    A change writes a target's row and then the blocks (two calls); a process killed between
    them would restart with a target SCHEDULED on blocks the ledger does not hold, or the reverse.
    """
    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        with self.ledger.atomic():
            return method(self, *args, **kwargs)
    return wrapper  # type: ignore[return-value]


class TargetBook:
    """Every target and the follow-up blocks of the running plan (see the module docstring)."""

    def __init__(self, ledger: Ledger, sites: Sequence[Site], *, survey: VisibilityConfig,
                 config: FollowUpConfig, fields: FieldCatalog | None = None):
        self.ledger = ledger
        self.sites = tuple(sites)
        self.fields = fields  # region pointings may go to their centres
        # a pointing covers what the narrowest field of view of the array would
        self.radius_deg = min(t.fov_deg for s in self.sites for t in s.telescopes) / 2.0
        self.regions: dict[str, SkyRegion | str] = {}  # region id -> its map (or why none)
        self.survey = survey
        self.config = config
        self.targets: dict[str, Target] = {t.target_id: t for t in ledger.targets()}
        self.blocks: dict[str, tuple[SchedulingBlock, ...]] = {}  # target id -> its blocks
        self.done: dict[str, tuple[SchedulingBlock, ...]] = {}  # ... of its done visits
        self.revisions: dict[str, int] = {}  # site -> its SitePlan revision of the running plan
        self.running: RunningPlan | None = None
        # a restart: the blocks and revisions an earlier run kept, on the plan they were on
        self.restored: RunningPlan | None = None
        kept = ledger.follow_ups()
        if kept is not None:
            horizon, plan_id, self.revisions, self.blocks, self.done = kept
            self.restored = RunningPlan(horizon, plan_id=plan_id)
        self._saved = self._state()

    def blocks_for(self, site: str) -> list[SchedulingBlock]:
        """The follow-up blocks the site's plan carries now (done cadence visits' included)."""
        return [b for held in (self.done, self.blocks) for bs in held.values() for b in bs
                if b.site == site]

    @_atomic
    def submit(self, target: Target, now: float,
               in_service: Mapping[str, int] | None = None) -> tuple[Target, set[str]]:
        """Take a new target; plan it in the running horizon if it can start there.

        Refused: a known id, or a window that closes within the running horizon without
        one start that fits (the reason names the limits).
        """
        if target.target_id in self.targets:
            raise Refused(f"target_id={target.target_id!r} already submitted "
                          f"({self.targets[target.target_id].state.name})")
        if target.region:
            stored, changed = self._submit_region(target, now, in_service)
            return stored, self._commit(changed)
        stored, changed = self._plan(target, now, in_service)
        if stored.state == TargetStatus.PENDING and self.running is not None \
                and target.window_end <= self.running.horizon.end:
            raise Refused(f"not observable in its window: {stored.reason}")
        self._keep(stored)
        return stored, self._commit(changed)

    @_atomic
    def new_plan(self, running: RunningPlan, now: float,
                 in_service: Mapping[str, int] | None = None) -> set[str]:
        """A new plan runs: re-plan every open target into it; returns the sites touched.

        Except the work in hand when it takes over (:meth:`in_hand`): those blocks go into it
        as they are, and a target whose visit they are is not planned again -- its result
        decides, as under the plan it began in. A new plan's revisions start at 0 (what it
        changes is in them); the same plan sent again (a restart) keeps the ones kept, and a
        site it changes gets the next.
        """
        again = self._sent_again(running)
        carried = self.in_hand(running)
        self.running, self.restored = running, None
        self.blocks, self.done = carried
        if not again:
            self.revisions = {s.name: 0 for s in self.sites}
        changed = self._expire(now)
        for target in [t for t in self.targets.values() if not t.state.final and not t.region]:
            if target.state == TargetStatus.SCHEDULED and target.target_id in self.blocks:
                continue
            stored, touched = self._plan(target, now, in_service)
            changed |= touched
            if stored != target:
                self._keep(stored)
        if not again:
            self._commit(set())
            return changed
        return self._commit(changed)

    def in_hand(self, running: RunningPlan) -> tuple[dict[str, tuple[SchedulingBlock, ...]],
                                                     dict[str, tuple[SchedulingBlock, ...]]]:
        """The blocks a site may have begun before the new plan ``running`` takes over.

        (planned, done visits') per target: the running plan's blocks planned to start before
        the new one does and still visible then, re-expressed on it (:func:`carry_over`). A
        follow-up visit is bound to no survey block, so one may be exposing at the take-over
        (a re-plan's start, the next horizon's): dropped, the site would cut it there and the
        target be planned again -- the same visit twice. Blocks that start later are planned
        afresh, as are those of a first plan (nothing runs yet). The running plan sent again
        (a restarted global scheduler: the same plan id, its blocks restored from the ledger)
        keeps every block as it is: the sites hold them so.
        """
        held = self._held()
        if held is None:
            return {}, {}
        if self._sent_again(running):
            return dict(self.blocks), dict(self.done)
        old, horizon = held.horizon, running.horizon

        def carried(held: dict[str, tuple[SchedulingBlock, ...]]
                    ) -> dict[str, tuple[SchedulingBlock, ...]]:
            out = {tid: tuple(c for b in bs if (c := carry_over(b, old, horizon)) is not None)
                   for tid, bs in held.items()}
            return {tid: bs for tid, bs in out.items() if bs}

        return carried(self.blocks), carried(self.done)

    def _held(self) -> RunningPlan | None:
        """The plan the book's blocks are on: the running one, or a restart's restored one."""
        return self.running if self.running is not None else self.restored

    def _sent_again(self, running: RunningPlan) -> bool:
        """Whether ``running`` is the plan the book's blocks are on, sent again (a restart)."""
        held = self._held()
        return held is not None and running.plan_id != "" and held.plan_id == running.plan_id

    @_atomic
    def cancel(self, target_id: str, reason: str, now: float) -> tuple[Target, set[str]]:
        target = self.targets.get(target_id)
        if target is None:
            raise Refused(f"target_id={target_id!r} unknown")
        if target.state.final:
            raise Refused(f"target {target_id!r} is already {target.state.name}")
        changed = self._withdraw(target_id)
        stored = target.moved(TargetStatus.CANCELLED, reason or "cancelled", now)
        self._keep(stored)
        for pointing in [p for p in self.pointings(target_id) if not p.state.final]:
            changed |= self._withdraw(pointing.target_id)
            self._keep(pointing.moved(TargetStatus.CANCELLED, f"region {target_id!r} "
                                      f"cancelled: {stored.reason}", now))
        return stored, self._commit(changed)

    @_atomic
    def on_result(self, record: ObservationRecord, now: float,
                  in_service: Mapping[str, int] | None = None) -> tuple[Target | None, set[str]]:
        """A result of one of a target's tasks: a visit done once one completed with good quality.

        OBSERVED when that was its last visit, else its next visit is planned from ``now``. Any
        other outcome plans the same visit again from ``now`` (a later start, maybe elsewhere).
        A good result of the visit's block from an earlier plan counts too (:meth:`tick`, or a
        new plan that did not carry it, moved the visit while it was under way); its newer
        blocks then leave.
        """
        good = record.outcome == Outcome.COMPLETED and record.quality_ok
        target = next((t for t in self.targets.values() if record.block_id in t.block_ids), None)
        earlier = target is None and good and self._replanned_visit(record)
        if earlier:
            target = earlier
        elif target is None or target.state != TargetStatus.SCHEDULED:
            return None, set()
        if not good:
            stored, changed = self._plan(target, now, in_service)
            self._keep(stored)
            return stored, self._commit(changed)
        done = replace(target, visits_done=target.visits_done + 1, last_visit_start=record.start)
        what = f"{record.task_id} completed at {record.end:.0f}"
        withdrawn = self._withdraw_planned(done.target_id) if earlier else set()
        if done.visits_done < done.n_visits:
            # its blocks stay in the plan: another copy may still be exposing (n_telescopes > 1)
            self.done[done.target_id] = (*self.done.get(done.target_id, ()),
                                         *self.blocks.pop(done.target_id, ()))
            stored, changed = self._plan(done, now, in_service)
            changed |= withdrawn
            stored = replace(stored, reason=f"{done.visits_note()} ({what}); {stored.reason}")
            self._keep(stored)
            return stored, self._commit(changed)
        where = ((record.site,), (record.block_id,), record.start) if earlier else (
            target.sites, target.block_ids, target.start)
        stored = done.moved(TargetStatus.OBSERVED, (f"{done.visits_note()}, last: " if
                                                    done.cadence else "") + what, now,
                            sites=where[0], block_ids=where[1], start=where[2])
        self._keep(stored)  # its blocks stay in the plan, as above
        return stored, self._commit(withdrawn)

    def _replanned_visit(self, record: ObservationRecord) -> Target | None:
        """The open target whose next visit ``record``'s block was, as an earlier plan had it.

        The block is ``too/<target id>/<site>/<start>/v<visit>`` with the target's field id:
        only the visit not yet done matches, so a late copy of a counted visit never counts
        again. A block id without ``/v<visit>`` (a single target's, in a ledger written
        before every target had visits) is visit 1.
        """
        block_id = record.block_id
        head, _, tail = block_id.rpartition("/v")
        visit = int(tail) if head and tail.isdigit() else 1
        return next((t for t in self.targets.values()
                     if not t.state.final and not t.region and t.field_id == record.field_id
                     and block_id not in t.block_ids and block_id.startswith(f"too/{t.target_id}/")
                     and visit == t.visits_done + 1), None)

    def _withdraw_planned(self, target_id: str) -> set[str]:
        """Take a target's planned (not done) blocks out of the plan; the sites changed."""
        return {b.site for b in self.blocks.pop(target_id, ())}

    @_atomic
    def expire(self, now: float) -> set[str]:
        """Open targets whose window has ended expire; returns the sites whose plan changed.

        So does a cadence target whose next visit is not planned (PENDING) when the maximum
        interval after its last visit has passed: no later start could keep it. A planned
        visit starts by then by construction; its result decides.
        """
        return self._commit(self._expire(now))

    def _expire(self, now: float) -> set[str]:
        changed: set[str] = set()
        for target in [t for t in self.targets.values() if not t.state.final and not t.region]:
            if now >= target.window_end:
                why = ("its window ended without a completed, quality-ok observation"
                       if not target.cadence else f"its window ended with {target.visits_note()}")
            elif target.state == TargetStatus.PENDING and now > target.next_start_bounds()[1]:
                why = (f"visit {target.visits_done + 1} did not start within max_interval_s="
                       f"{target.max_interval_s:g} of visit {target.visits_done} (at "
                       f"{target.last_visit_start:.0f}; {target.visits_note()})")
            else:
                continue
            changed |= self._withdraw(target.target_id)
            why += f" (last: {target.reason})" if target.reason else ""
            self._keep(target.moved(TargetStatus.EXPIRED, why, now))
        return changed

    @_atomic
    def tick(self, now: float, in_service: Mapping[str, int] | None = None) -> set[str]:
        """The book's clock (the node: each wall second): expiry, then the silent visits.

        A SCHEDULED visit none of whose blocks sent any result by the latest planned end, plus
        one scheduling block, plus ``follow_up.result_grace_s`` is planned again from ``now``
        -- a later start, maybe elsewhere, or PENDING for the next plan -- rather than held
        until a new plan: the site may have dropped it, or lost the link. The block: a site
        starts the visit when a telescope is free, which a survey visit in progress (at most
        a block long) may delay -- withdrawing the block before then would abort the visit
        while it exposes (a pair night's GRB, placed while one of ALMA's two telescopes was
        in FAULT, did just that behind the other's 30-min visit with 600 s alone); the grace
        is the result's way back. Returns the sites whose plan changed.
        """
        changed = self._expire(now)
        grace = self.config.result_grace_s
        held = self._held()
        wait = held.horizon.block_s if held is not None else 0.0
        for target_id, blocks in list(self.blocks.items()):
            target = self.targets[target_id]
            due = max(b.end for b in blocks) + wait + grace
            if target.state != TargetStatus.SCHEDULED or now < due:
                continue  # an OBSERVED target's blocks stay in the plan
            stored, touched = self._plan(target, now, in_service)
            stored = replace(stored, reason=f"no result of {', '.join(target.block_ids)} by "
                             f"{due:.0f} (planned end + block_s={wait:g} + result_grace_s="
                             f"{grace:g}); {stored.reason}")
            self._keep(stored)
            changed |= touched
        return self._commit(changed)

    # -- region targets -------------------------------------------------------------------

    def pointings(self, region_id: str) -> list[Target]:
        """A region target's pointings, best first (none for any other target)."""
        region = self.targets.get(region_id)
        return [self.targets[i] for i in region.pointing_ids] if region is not None else []

    def coverage(self, region_id: str) -> list[tuple[float, float, str, float]]:
        """The covered probability after each OBSERVED pointing, in the order they were judged.

        Rows (judged at, observation start, pointing id, covered probability). Empty when
        the region's map cannot be read (after a restart).
        """
        region = self._region(self.targets[region_id])
        observed = sorted((t for t in self.pointings(region_id)
                           if t.state == TargetStatus.OBSERVED), key=lambda t: t.updated)
        if not isinstance(region, SkyRegion) or not observed:
            return []
        curve = covered_curve(region, [p.ra_deg for p in observed],
                              [p.dec_deg for p in observed], self.radius_deg)
        return [(t.updated, t.last_visit_start, t.target_id, float(c))
                for t, c in zip(observed, curve, strict=True)]

    def _submit_region(self, target: Target, now: float,
                       in_service: Mapping[str, int] | None) -> tuple[Target, set[str]]:
        """Tile a region target, then plan each pointing; refused as a point target would be."""
        spec = RegionSpec.from_json(target.region)
        try:
            region = spec.load(working_level(self.radius_deg))
        except InputError as exc:
            raise Refused(str(exc)) from exc
        fields = self.fields
        ra, dec = candidate_pointings(region, self.radius_deg, self.config.region_pointings,
                                      np.zeros(0) if fields is None else fields.ra_deg,
                                      np.zeros(0) if fields is None else fields.dec_deg)
        running, usable = self.running, None
        ends_here = running is not None and target.window_end <= running.horizon.end
        if running is not None:
            def usable(at: np.ndarray) -> np.ndarray:
                return observable(target, ra[at], dec[at], self.sites, running.horizon, now,
                                  survey=self.survey, config=self.config, in_service=in_service,
                                  ephemeris=running.ephemeris,
                                  forecast_open=running.forecast_open)
        tiling = tile(region, ra, dec, self.radius_deg,
                      spec.max_pointings or self.config.region_max_pointings, usable=usable,
                      only_usable=ends_here)
        mode = self.config.region_pointings
        if not len(tiling) and ends_here:
            raise Refused(f"not observable in its window: no pointing ({mode}) holding any of "
                          f"{region.source}'s probability has a whole visit at a site in "
                          "service under the follow_up limits")
        if not len(tiling):
            raise Refused(f"no pointing ({mode}) covers any of {region.source}'s probability")
        pointings = [replace(target, target_id=f"{target.target_id}/p{k + 1}",
                             name=f"{target.name} p{k + 1}", ra_deg=float(tiling.ra_deg[k]),
                             dec_deg=float(tiling.dec_deg[k]), region="",
                             parent_id=target.target_id, probability=float(gain),
                             priority=target.priority * float(gain) / float(tiling.gain.max()))
                     for k, gain in enumerate(tiling.gain)]
        planned, changed = [], set()
        for pointing, choice in zip(pointings, self._choose_together(pointings, now, in_service)):
            stored, touched = self._plan(pointing, now, in_service, choice)
            planned.append(stored)
            changed |= touched
        if all(p.state == TargetStatus.PENDING for p in planned) and self.running is not None \
                and target.window_end <= self.running.horizon.end:
            raise Refused(f"no pointing observable in its window: {planned[0].reason}")
        self.regions[target.target_id] = region
        self.targets.update((p.target_id, p) for p in planned)  # known before each settles
        self._keep(replace(target, ra_deg=float(tiling.ra_deg[0]),  # the best pointing's
                           dec_deg=float(tiling.dec_deg[0]), probability=tiling.total,
                           pointing_ids=tuple(p.target_id for p in planned), updated=now,
                           reason=f"{len(tiling)} pointings"))
        for pointing in planned:
            self._keep(pointing)  # each settles the region's state
        return self.targets[target.target_id], changed

    def _region(self, target: Target) -> SkyRegion | str:
        """A region target's map: read again after a restart (a string says why it cannot be)."""
        if target.target_id not in self.regions:
            try:
                self.regions[target.target_id] = RegionSpec.from_json(target.region).load(
                    working_level(self.radius_deg))
            except InputError as exc:
                self.regions[target.target_id] = str(exc)
        return self.regions[target.target_id]

    def _settle(self, region_id: str, changed: Target) -> None:
        """A pointing changed: the region target's state and covered probability follow."""
        region = self.targets[region_id]
        if region.state.final:  # cancelled: its pointings are being cancelled
            return
        pointings = self.pointings(region_id)
        observed = [p for p in pointings if p.state == TargetStatus.OBSERVED]
        scheduled = [p for p in pointings if p.state == TargetStatus.SCHEDULED]
        covered, frozen = region.covered_probability, ""
        if changed.state == TargetStatus.OBSERVED:
            sky = self._region(region)
            if isinstance(sky, SkyRegion):
                covered = covered_probability(sky, [p.ra_deg for p in observed],
                                              [p.dec_deg for p in observed], self.radius_deg)
            else:
                frozen = f"; covered probability not updated: {sky}"
        if all(p.state.final for p in pointings):
            state = TargetStatus.OBSERVED if observed else TargetStatus.EXPIRED
            self.regions.pop(region_id, None)
        else:
            state = TargetStatus.SCHEDULED if scheduled else TargetStatus.PENDING
        reason = (f"{len(observed)}/{len(pointings)} pointings observed, {len(scheduled)} "
                  f"scheduled; covered probability {covered:.3f} of {region.probability:.3f} "
                  f"tiled{frozen}")
        start = min((p.start for p in scheduled), default=math.nan)
        moved = start != region.start and not (math.isnan(start) and math.isnan(region.start))
        if moved or (state, reason, covered) != (region.state, region.reason,
                                                 region.covered_probability):
            self._keep(replace(region, state=state, reason=reason, covered_probability=covered,
                               start=start, updated=changed.updated))

    # -- internals ------------------------------------------------------------------------

    def _choose_together(self, targets: Sequence[Target], now: float,
                         in_service: Mapping[str, int] | None) -> list[FollowUpChoice | None]:
        """A region's pointings placed together on the telescopes other targets leave free."""
        running = self.running
        if running is None:
            return [None] * len(targets)
        return plan_together(targets, self.sites, running.horizon, now,
                             **self._planning(running, in_service))

    def _planning(self, running: RunningPlan, in_service: Mapping[str, int] | None,
                  target_id: str = "") -> dict[str, object]:
        """The planning arguments of :func:`plan_target` and :func:`plan_together`.

        The running plan's horizon ephemeris and forecast, the telescopes in service, and
        those the blocks of every target but ``target_id`` hold.
        """
        others = [b for kept in (self.done, self.blocks) for tid, bs in kept.items()
                  if tid != target_id for b in bs]
        return dict(survey=self.survey, config=self.config, in_service=in_service,
                    ephemeris=running.ephemeris, forecast_open=running.forecast_open,
                    held=held_telescopes(others, self.sites, running.horizon))

    def _plan(self, target: Target, now: float, in_service: Mapping[str, int] | None,
              choice: FollowUpChoice | None = None) -> tuple[Target, set[str]]:
        """Plan ``target`` (soonest, :func:`plan_target`) unless ``choice`` already places it."""
        running = self.running
        if running is None:
            return target.moved(TargetStatus.PENDING, "waiting for the first plan", now), set()
        if choice is None:
            choice = plan_target(target, self.sites, running.horizon, now,
                                 **self._planning(running, in_service, target.target_id))
        old = {b.site for b in self.blocks.pop(target.target_id, ())}
        if not choice.blocks:
            return target.moved(TargetStatus.PENDING, choice.reason, now), old
        self.blocks[target.target_id] = choice.blocks
        stored = target.moved(TargetStatus.SCHEDULED, choice.reason, now, sites=choice.sites,
                              block_ids=tuple(b.block_id for b in choice.blocks),
                              start=choice.start)
        return stored, old | set(choice.sites)

    def _withdraw(self, target_id: str) -> set[str]:
        """Take every block of a target out of the plan; the sites whose plan changed."""
        held = (*self.done.pop(target_id, ()), *self.blocks.pop(target_id, ()))
        return {b.site for b in held}

    def _state(self) -> tuple:
        held = self._held()
        return (held and (held.horizon, held.plan_id), dict(self.revisions), dict(self.blocks),
                dict(self.done))

    def _commit(self, changed: set[str]) -> set[str]:
        """The sites whose plan ``changed`` get their next revision; the ledger keeps it all.

        Returns ``changed``. Written only when something differs from what was kept last (a
        tick that changes nothing writes nothing).
        """
        for site in changed:
            self.revisions[site] = self.revisions.get(site, 0) + 1
        state, held = self._state(), self._held()
        if held is not None and state != self._saved:
            self.ledger.record_follow_ups(held.horizon, held.plan_id, self.revisions,
                                          self.blocks, self.done)
            self._saved = state
        return changed

    def _keep(self, target: Target) -> None:
        self.targets[target.target_id] = target
        self.ledger.record_target(target)
        if target.parent_id:
            self._settle(target.parent_id, target)
