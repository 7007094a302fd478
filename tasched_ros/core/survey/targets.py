"""Targets of opportunity: what was submitted and where each one stands.

A target is a point of the sky to observe within a window (follow-up mode, paper 2.2). Its
state moves PENDING -> SCHEDULED -> OBSERVED, or ends EXPIRED (the window closed without a
good observation) or CANCELLED (withdrawn); a SCHEDULED target whose plan is replaced goes
back through planning. The ledger keeps every target with its state (``targets`` table), so a
restarted global scheduler knows them all.

A region target (``region`` set) is never planned itself: it is tiled into pointings, each a
target of its own (``<id>/p<k>``, ``parent_id`` its id, best first), and its state follows
theirs (:class:`~tasched_ros.core.loop.targets.TargetBook`).

Every target asks for ``n_visits`` visits (1 unless it is a cadence target), each starting
``min_interval_s`` to ``max_interval_s`` (0: no limit) after the previous visit's start: a
single target is the one-visit case, planned, counted and re-planned by the same code. Between
visits it stays SCHEDULED (the next visit is planned) or PENDING (it waits for a plan that can
hold it); only COMPLETED, quality-ok visits count, as in the survey; it is OBSERVED once all
are done and EXPIRED when its window or the next visit's latest start passes first.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, replace
from enum import IntEnum


class TargetStatus(IntEnum):
    """Values of ``TargetState.state`` (docs/interfaces.md)."""

    PENDING = 0
    SCHEDULED = 1
    OBSERVED = 2
    EXPIRED = 3
    CANCELLED = 4

    @property
    def final(self) -> bool:
        """No later event changes a target in this state."""
        return self in (TargetStatus.OBSERVED, TargetStatus.EXPIRED, TargetStatus.CANCELLED)


@dataclass(frozen=True)
class Target:
    """One submitted target (a SubmitTarget request that passed validation) and its state.

    ``field_id`` is the negative id its blocks and results carry: never a catalogue field, so
    the survey's history and metrics ignore it. ``sites``/``block_ids`` name where it is
    planned (one block per site), ``start`` the planned start (NaN when not scheduled) -- of
    its next visit for a cadence target, whose ``visits_done`` good visits so far started last
    at ``last_visit_start`` (the observed start: the interval rule is about what happened).
    """

    target_id: str
    name: str
    ra_deg: float
    dec_deg: float
    window_start: float
    window_end: float
    priority: float
    duration_s: float
    filter: str
    n_telescopes: int = 1
    state: TargetStatus = TargetStatus.PENDING
    reason: str = ""
    sites: tuple[str, ...] = ()
    block_ids: tuple[str, ...] = ()
    start: float = float("nan")
    updated: float = 0.0
    n_visits: int = 1
    min_interval_s: float = 0.0
    max_interval_s: float = 0.0
    visits_done: int = 0
    last_visit_start: float = float("nan")
    region: str = ""  # a region target: its RegionSpec as JSON (planning/region.py)
    parent_id: str = ""  # a region's pointing: the region target's id
    probability: float = 0.0  # pointing: what it adds to the better ones; region: their union
    covered_probability: float = 0.0  # region: probability of its OBSERVED pointings' union
    pointing_ids: tuple[str, ...] = ()  # region: its pointings' ids, best first

    @property
    def field_id(self) -> int:
        return target_field_id(self.target_id)

    @property
    def cadence(self) -> bool:
        """More than one visit asked: its reasons count the visits (its planning is the same)."""
        return self.n_visits > 1

    def next_start_bounds(self) -> tuple[float, float]:
        """Earliest and latest start of the next visit from the interval rule alone.

        (window start, inf) before the first visit; the target's own window and the room the
        later visits need are the follow-up planner's part (``plan_target``).
        """
        if self.visits_done == 0:
            return self.window_start, math.inf
        latest = self.last_visit_start + self.max_interval_s if self.max_interval_s else math.inf
        return max(self.window_start, self.last_visit_start + self.min_interval_s), latest

    def visits_note(self) -> str:
        """``visits_done/n_visits``, the figure a cadence target's reasons carry."""
        return f"{self.visits_done}/{self.n_visits} visits done"

    def moved(self, state: TargetStatus, reason: str, now: float, *, sites: tuple[str, ...] = (),
              block_ids: tuple[str, ...] = (), start: float = float("nan")) -> Target:
        """This target in ``state`` from ``now`` on (where it is planned, if anywhere)."""
        return replace(self, state=state, reason=reason, sites=sites, block_ids=block_ids,
                       start=start, updated=now)


def target_field_id(target_id: str) -> int:
    """The field id of a target's blocks: negative, stable across restarts (CRC-32 of the id)."""
    return -1 - zlib.crc32(target_id.encode())
