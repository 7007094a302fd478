"""Follow-up planning: where and when a target of opportunity can start soonest.

A target is one point for a few telescopes during a window; it does not need the survey MILP.
Its visibility over the rest of the running horizon is computed for every site at once
(:func:`~tasched_ros.core.sky.visibility.compute_visibility` with one field) under the
follow-up limits -- the survey's, relaxed by the ``follow_up`` section (lower altitude, brighter
twilight, closer moon) but never into daylight -- and the earliest slot at which enough
telescopes can observe it for its whole duration wins: at one site if one site has
``n_telescopes`` in service (the soonest such site), else across sites at a common start
(simultaneous multi-band follow-up). Telescopes that other targets' blocks of the running
plan hold are not counted free, so targets spread over the sites rather than queue at the
first one; only when no start has enough free telescopes is the target planned over them
(the site shares them out). The result is one MODE_FOLLOW_UP block per chosen site,
with a score above any survey block so the site puts it first.

A cadence target's next visit is planned the same way inside the interval rule's start window
(:meth:`~tasched_ros.core.survey.targets.Target.next_start_bounds`), never so late that the
visits still to come cannot fit their minimum intervals into the target's window; its blocks'
``visible_slots`` stop where a later start would break the maximum interval.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy import sparse
from scipy.optimize import Bounds, LinearConstraint, milp

from ..inputs.settings import Section, setting
from ..model import FieldCatalog, Horizon, Mode, SchedulingBlock, Site
from ..sky.ephemeris import Ephemeris
from ..sky.visibility import VisibilityConfig, compute_visibility
from ..slots import first_slot, slot_time
from ..survey.targets import Target

#: Score of a follow-up block: above any survey block's (those are O(priority * weight)).
FOLLOW_UP_SCORE = 1e6
#: Widest slew a follow-up task allows for (half the sky), degrees.
WORST_SLEW_DEG = 180.0
#: :func:`plan_together`: starts per target and site it weighs, the share of a target's
#: priority a start at the window's last start loses, and the solver's time limit (s).
JOINT_STARTS = 16
JOINT_DELAY = 0.1
JOINT_TIME_LIMIT_S = 2.0


@dataclass(frozen=True)
class FollowUpConfig(Section):
    min_altitude_deg: float = setting(20.0, "lowest target altitude for follow-up (deg); the "
                                      "survey's airmass limit does not apply", lo=0.0, hi=90.0)
    twilight_deg: float = setting(-12.0, "sun altitude at or below which follow-up may observe "
                                  "(deg); at most 0: never in daylight", lo=-90.0, hi=0.0)
    min_moon_separation_deg: float = setting(10.0, "closest target-moon distance (deg); 0 = no "
                                             "limit", lo=0.0, hi=180.0)
    exposure_s: float = setting(60.0, "longest single exposure of a follow-up visit (s); a "
                                "shorter target duration is one exposure", lo=1.0, hi=3600.0)
    result_grace_s: float = setting(600.0, "a planned visit with no result this long after its "
                                    "blocks' planned end plus one scheduling block (a survey "
                                    "visit in progress may delay its start that long) is "
                                    "planned again at once (s): the result's way back",
                                    lo=0.0, hi=86400.0)
    region_max_pointings: int = setting(10, "pointings a region target is tiled into at most "
                                        "when its request asks 0", lo=1, hi=500)
    region_pointings: str = setting("fields+grid", "where region pointings may go: the survey's "
                                    "field centres, an ad-hoc grid of field-of-view pointings, "
                                    "or both", choices=("fields", "grid", "fields+grid"))

    def limits(self, survey: VisibilityConfig) -> VisibilityConfig:
        """The survey's constraints with this section's relaxations (any moon phase)."""
        return replace(survey, min_altitude_deg=self.min_altitude_deg, max_airmass=0.0,
                       twilight_deg=self.twilight_deg,
                       min_moon_separation_deg=self.min_moon_separation_deg,
                       moon_illumination_min=0.0, moon_illumination_max=1.0, moon_up="any")


@dataclass(frozen=True)
class FollowUpChoice:
    """Where a target goes: one block per site (``blocks`` empty: nowhere, see ``reason``)."""

    blocks: tuple[SchedulingBlock, ...]
    start: float
    reason: str

    @property
    def sites(self) -> tuple[str, ...]:
        return tuple(b.site for b in self.blocks)


def needed_slots(target: Target, sites: Sequence[Site], exposure_s: float,
                 slot_s: float) -> int:
    """Slots that hold the target's exposures with readouts and the slowest worst-case slew."""
    tels = [t for s in sites for t in s.telescopes]
    readout = max(t.readout_s for t in tels)
    slew = max(WORST_SLEW_DEG / t.slew_rate_deg_s + t.settle_s for t in tels)
    n_exposures = math.ceil(target.duration_s / min(exposure_s, target.duration_s))
    return max(1, math.ceil((target.duration_s + n_exposures * readout + slew) / slot_s))


def held_telescopes(blocks: Iterable[SchedulingBlock], sites: Sequence[Site],
                    horizon: Horizon) -> np.ndarray:
    """Telescopes ``blocks`` (other targets' visits in this plan) hold, per [site, slot]."""
    at = {s.name: k for k, s in enumerate(sites)}
    held = np.zeros((len(sites), horizon.n_slots), np.int64)
    for b in blocks:
        if b.site in at:
            first, end = (max(0, round((t - horizon.start) / horizon.slot_s))
                          for t in (b.start, b.end))
            held[at[b.site], first:end] += b.n_telescopes
    return held


def plan_target(target: Target, sites: Sequence[Site], horizon: Horizon, now: float, *,
                survey: VisibilityConfig, config: FollowUpConfig,
                in_service: Mapping[str, int] | None = None,
                ephemeris: Ephemeris | None = None,
                forecast_open: np.ndarray | None = None,
                held: np.ndarray | None = None) -> FollowUpChoice:
    """The soonest start of ``target`` in ``horizon`` from ``now`` (see the module docstring).

    ``in_service[site]``: telescopes the site can use now (default: all of them); a site with
    none is not considered. ``ephemeris`` may be the horizon's, computed once for all targets;
    ``forecast_open[site, slot]`` the weather forecast the plan was made with; ``held[site,
    slot]`` the telescopes other targets' blocks hold (:func:`held_telescopes`).
    """
    window = _window(target, sites, horizon, now, config)
    if isinstance(window, str):
        return FollowUpChoice((), math.nan, window)
    lo, hi, last, need = window
    limits = config.limits(survey)
    mask = _mask([target.ra_deg], [target.dec_deg], sites, horizon, limits, ephemeris,
                 forecast_open)
    ok, runs = _runs(mask[:, 0, :], lo, hi, last, need)
    capacity = _capacity(sites, in_service)
    n = target.n_telescopes
    everyone = np.broadcast_to(capacity[:, None], runs.shape)
    pick = None
    if held is not None:  # free: in service and not held over the whole visit
        pick = _choose(runs, _over_visit(_free(capacity, held), need), n)
    pick = pick or _choose(runs, everyone, n)
    if pick is None:
        return FollowUpChoice((), math.nan, _never(target, limits, need, runs, capacity))
    return _choice(target, sites, horizon, ok, last, need, *pick, config)


def plan_together(targets: Sequence[Target], sites: Sequence[Site], horizon: Horizon,
                  now: float, *, survey: VisibilityConfig, config: FollowUpConfig,
                  in_service: Mapping[str, int] | None = None,
                  ephemeris: Ephemeris | None = None,
                  forecast_open: np.ndarray | None = None,
                  held: np.ndarray | None = None) -> list[FollowUpChoice | None]:
    """Places for ``targets`` that share a window, chosen together (a region's pointings).

    Planned one by one, the best pointing takes the soonest free telescope even where a later
    pointing had its only chance, which then waits or is lost. Here every start of every
    target on free telescopes (the first :data:`JOINT_STARTS` per target and site) is a 0/1
    column of one small MILP (scipy's HiGHS): each target at most once, no site's free
    telescopes oversubscribed in any slot; it maximises the priority placed (a region
    pointing's is its share of the probability), each start discounted by up to
    :data:`JOINT_DELAY` of it for its delay in the window: a target is left out only where
    placing it would cost the others more than its own priority in delay, and among the
    placements that cover as much the soonest win. The targets must share
    the window, duration and ``n_telescopes`` of the first (one site holds them all). ``None``
    for a target it does not place: plan it alone (:func:`plan_target`, which may also share
    out held telescopes or split it over sites).
    """
    first = targets[0] if targets else None
    window = None if first is None else _window(first, sites, horizon, now, config)
    if window is None or isinstance(window, str):
        return [None] * len(targets)
    lo, hi, last, need = window
    n = first.n_telescopes
    mask = _mask([t.ra_deg for t in targets], [t.dec_deg for t in targets], sites, horizon,
                 config.limits(survey), ephemeris, forecast_open)
    ok, runs = _runs(mask, lo, hi, last, need)  # [site, target, slot], [site, target, start]
    capacity = _capacity(sites, in_service)
    if held is None:
        held = np.zeros((len(sites), horizon.n_slots), np.int64)
    free = _free(capacity, held)
    fits = _over_visit(free, need) >= n
    cand = runs & fits[:, None, :]
    cand &= np.cumsum(cand, axis=2) <= JOINT_STARTS
    site, k, start = np.nonzero(cand)
    if not len(k):
        return [None] * len(targets)
    weight = np.array([t.priority for t in targets], np.float64)[k]
    cost = -weight * (1.0 - JOINT_DELAY * (start - lo) / max(1, last - lo))
    cols = np.arange(len(k))
    once = sparse.csr_matrix((np.ones(len(k)), (k, cols)), shape=(len(targets), len(cols)))
    row = np.repeat(site, need) * free.shape[1] + (start[:, None] + np.arange(need)).ravel()
    use = sparse.csr_matrix((np.full(row.size, float(n)), (row, np.repeat(cols, need))),
                            shape=(free.size, len(cols)))  # [site x slot, column]: telescopes
    answer = milp(cost, integrality=np.ones(len(cols)), bounds=Bounds(0, 1),
                  constraints=[LinearConstraint(once, -np.inf, 1),
                               LinearConstraint(use, -np.inf, free.ravel())],
                  options={"time_limit": JOINT_TIME_LIMIT_S})
    choices: list[FollowUpChoice | None] = [None] * len(targets)
    if answer.x is None:
        return choices
    for j in np.flatnonzero(answer.x > 0.5):
        t = int(k[j])
        choices[t] = _choice(targets[t], sites, horizon, ok[:, t], last, need, int(start[j]),
                             [(int(site[j]), n)], config)
    return choices


def _choice(target: Target, sites: Sequence[Site], horizon: Horizon, ok: np.ndarray,
            last: int, need: int, i: int, chosen: Sequence[tuple[int, int]],
            config: FollowUpConfig) -> FollowUpChoice:
    """The blocks of ``target`` starting at slot ``i`` on ``chosen`` (site, telescopes).

    ``ok[site, slot]``: observable in its window; a block's visible run goes on to where that
    ends (or the last start's visit does).
    """
    run_end = {s: min(last + need, i + int(np.argmin(np.append(ok[s, i:], False))))
               for s, _ in chosen}
    blocks = tuple(_block(target, sites[s], horizon, i, need, run_end[s], n, config)
                   for s, n in chosen)
    where = ", ".join(f"{b.site} x{b.n_telescopes}" for b in blocks)
    return FollowUpChoice(blocks, slot_time(horizon, i), f"{_visit(target)}starts "
                          f"{slot_time(horizon, i):.0f} at {where}")


def observable(target: Target, ra_deg: np.ndarray, dec_deg: np.ndarray,
               sites: Sequence[Site], horizon: Horizon, now: float, *,
               survey: VisibilityConfig, config: FollowUpConfig,
               in_service: Mapping[str, int] | None = None,
               ephemeris: Ephemeris | None = None,
               forecast_open: np.ndarray | None = None) -> np.ndarray:
    """Which positions ``target`` could be observed at in ``horizon`` (a region's candidates).

    A whole visit in its window at some site in service: :func:`plan_target`'s test, for many
    positions at once. Whether enough telescopes are free is left to it.
    """
    window = _window(target, sites, horizon, now, config)
    n = len(ra_deg)
    if isinstance(window, str) or n == 0:
        return np.zeros(n, bool)
    lo, hi, last, need = window
    mask = _mask(ra_deg, dec_deg, sites, horizon, config.limits(survey), ephemeris,
                 forecast_open)
    capacity = _capacity(sites, in_service)
    _, runs = _runs(mask[capacity > 0], lo, hi, last, need)
    return runs.any(axis=(0, -1))


def _capacity(sites: Sequence[Site], in_service: Mapping[str, int] | None) -> np.ndarray:
    """Telescopes each site can use now: ``in_service``'s count, else all of them."""
    return np.array([(in_service or {}).get(s.name, s.n_telescopes) for s in sites])


def _free(capacity: np.ndarray, held: np.ndarray) -> np.ndarray:
    """Telescopes in service that other targets' blocks do not hold, per [site, slot]."""
    return np.maximum(capacity[:, None] - held, 0)


def _over_visit(free: np.ndarray, need: int) -> np.ndarray:
    """Telescopes free through a whole visit of ``need`` slots, per [site, start slot]."""
    return np.lib.stride_tricks.sliding_window_view(free, need, axis=1).min(axis=2)


def _mask(ra_deg: Sequence[float] | np.ndarray, dec_deg: Sequence[float] | np.ndarray,
          sites: Sequence[Site], horizon: Horizon, limits: VisibilityConfig,
          ephemeris: Ephemeris | None, forecast_open: np.ndarray | None) -> np.ndarray:
    """Whether each position is observable under ``limits``, per [site, position, slot]."""
    ra, dec = np.asarray(ra_deg, np.float64), np.asarray(dec_deg, np.float64)
    fields = FieldCatalog(np.arange(ra.size), ra, dec, np.ones(ra.size))
    return compute_visibility(sites, fields, horizon, limits, ephemeris=ephemeris,
                              forecast_open=forecast_open).mask


def _visit(target: Target) -> str:
    return f"visit {target.visits_done + 1}/{target.n_visits} " if target.cadence else ""


def _window(target: Target, sites: Sequence[Site], horizon: Horizon, now: float,
            config: FollowUpConfig) -> tuple[int, int, int, int] | str:
    """The slots the target's next visit may use in ``horizon``, or why there are none.

    (first start, end of the window, last start, slots a visit needs).
    """
    earliest, latest = target.next_start_bounds()
    visit = _visit(target)
    lo = max(first_slot(horizon, now), first_slot(horizon, earliest))
    end = min(target.window_end, horizon.end)
    if end <= horizon.start or earliest >= horizon.end:
        return (f"{visit}window outside this horizon"
                + (f" (not before {earliest:.0f})" if target.visits_done else ""))
    need = needed_slots(target, sites, config.exposure_s, horizon.slot_s)
    hi = int((end - horizon.start) // horizon.slot_s)  # slots ending by the window end
    if hi - lo < need:
        return (f"{visit}window left ({max(0, hi - lo)} slots) shorter than the {need} slots "
                "the target needs")
    # the latest start: the interval rule's, and room for the visits after this one
    later = (target.n_visits - target.visits_done - 1) * target.min_interval_s
    latest = min(latest, target.window_end - need * horizon.slot_s - later)
    last = int(math.floor((latest - horizon.start) / horizon.slot_s + 1e-9))
    if last < lo:
        return f"{visit}cannot start by {latest:.0f} (its interval or the later visits' room)"
    return lo, hi, last, need


def _runs(mask: np.ndarray, lo: int, hi: int, last: int,
          need: int) -> tuple[np.ndarray, np.ndarray]:
    """``mask[..., slot]`` cut to the window, and whether a visit can start at each slot.

    Start i: slots i .. i+need-1 all observable, and i <= last.
    """
    ok = mask.copy()
    ok[..., :lo] = False
    ok[..., hi:] = False
    count = np.concatenate([np.zeros((*ok.shape[:-1], 1), np.int32),
                            np.cumsum(ok, axis=-1, dtype=np.int32)], axis=-1)
    runs = count[..., need:] - count[..., :-need] == need  # observable slots in i .. i+need-1
    runs[..., last + 1:] = False
    return ok, runs


def _choose(runs: np.ndarray, free: np.ndarray,
            n: int) -> tuple[int, list[tuple[int, int]]] | None:
    """The soonest start slot with ``n`` telescopes and (site, telescopes) there, or None.

    ``runs[site, i]``: observable from slot i for the whole visit; ``free[site, i]`` the
    telescopes usable then. One site holding all ``n`` wins over an earlier start shared
    across sites; a shared start takes the sites with the most telescopes first.
    """
    one_site = runs & (free >= n)
    if one_site.any():
        i = int(np.flatnonzero(one_site.any(axis=0))[0])
        return i, [(int(np.flatnonzero(one_site[:, i])[0]), n)]
    together = (runs * free).sum(axis=0) >= n
    if not together.any():
        return None
    i = int(np.flatnonzero(together)[0])
    chosen, left = [], n
    for s in sorted(np.flatnonzero(runs[:, i]).tolist(), key=lambda s: -free[s, i]):
        take = min(left, int(free[s, i]))
        chosen.append((s, take))
        left -= take
        if not left:
            break
    return i, chosen


def _never(target: Target, limits: VisibilityConfig, need: int, runs: np.ndarray,
           capacity: np.ndarray) -> str:
    if not runs.any():
        return (f"never observable for {need} slots in its window this horizon (altitude >= "
                f"{limits.min_altitude_deg:g} deg, sun <= {limits.twilight_deg:g} deg, moon >= "
                f"{limits.min_moon_separation_deg:g} deg)")
    return (f"never {target.n_telescopes} telescopes at once in its window (at most "
            f"{int((runs * capacity[:, None]).sum(axis=0).max())} in service where it is up)")


def _block(target: Target, site: Site, horizon: Horizon, first: int, need: int, run_end: int,
           n: int, config: FollowUpConfig) -> SchedulingBlock:
    """The block of ``target`` at ``site``: its visit planned over [first, first + need).

    ``visible_slots`` run on to ``run_end``: a site whose telescopes first finish a visit in
    progress starts it later within that run. Its id is ``too/<target>/<site>/<start>/v<visit>``
    (``start`` in UTC POSIX seconds, not the slot number, which restarts with each horizon and
    re-plan): each visit of a target, single or cadence, is a block (and task ids) of its own in
    every horizon, so no result of an earlier attempt shadows a later one's in the ledger.
    """
    start = slot_time(horizon, first)
    return SchedulingBlock(
        block_id=f"too/{target.target_id}/{site.name}/{start:.0f}/v{target.visits_done + 1}",
        field_id=target.field_id,
        ra_deg=target.ra_deg, dec_deg=target.dec_deg, site=site.name,
        block_index=first // horizon.slots_per_block, start=start,
        end=slot_time(horizon, first + need), visible_slots=tuple(range(first, run_end)),
        priority=target.priority, score=FOLLOW_UP_SCORE * target.priority, mode=Mode.FOLLOW_UP,
        filter=target.filter, exposure_s=min(config.exposure_s, target.duration_s),
        n_telescopes=n)


def carry_over(block: SchedulingBlock, old: Horizon, new: Horizon) -> SchedulingBlock | None:
    """``block`` of a plan on ``old``, as a plan on ``new`` taking over at its start holds it.

    A follow-up visit a site may have begun before the take-over (planned to start before it)
    stays the block it is -- its id, site and telescopes --, renumbered on ``new``'s slots and
    starting there at the earliest, its length kept: the site keeps the task it began under that
    id, and places it from the take-over on if it had not begun. ``None``: not begun before
    ``new`` starts, its visible run over by then, or the two grids do not line up (it is planned
    afresh).
    """
    shift = (new.start - old.start) / new.slot_s
    if block.start >= new.start or new.slot_s != old.slot_s or shift != round(shift):
        return None
    slots = tuple(s - round(shift) for s in block.visible_slots
                  if 0 <= s - round(shift) < new.n_slots)
    if not slots:
        return None
    end = min(new.end, new.start + (block.end - block.start))
    return replace(block, block_index=0, start=new.start, end=end, visible_slots=slots)
