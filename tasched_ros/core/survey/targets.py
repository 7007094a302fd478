"""Targets of opportunity: what was submitted and where each one stands.

A target is a point of the sky to observe within a window (follow-up mode, paper 2.2). Its
state moves PENDING -> SCHEDULED -> OBSERVED, or ends EXPIRED (the window closed without a
good observation) or CANCELLED (withdrawn); a SCHEDULED target whose plan is replaced goes
back through planning. The ledger keeps every target with its state (``targets`` table), so a
restarted global scheduler knows them all.
"""

from __future__ import annotations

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
    planned (one block per site), ``start`` the planned start (NaN when not scheduled).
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

    @property
    def field_id(self) -> int:
        return target_field_id(self.target_id)

    def moved(self, state: TargetStatus, reason: str, now: float, *, sites: tuple[str, ...] = (),
              block_ids: tuple[str, ...] = (), start: float = float("nan")) -> Target:
        """This target in ``state`` from ``now`` on (where it is planned, if anywhere)."""
        return replace(self, state=state, reason=reason, sites=sites, block_ids=block_ids,
                       start=start, updated=now)


def target_field_id(target_id: str) -> int:
    """The field id of a target's blocks: negative, stable across restarts (CRC-32 of the id)."""
    return -1 - zlib.crc32(target_id.encode())
