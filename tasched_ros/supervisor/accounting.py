"""What a night lost: sites and planned blocks that never produced a result.

A site process that hears nothing (no plan, no clock) loses its whole night without any error:
its telescopes simply never report. The ledger tells it afterwards -- every planned block of a
working site gets a result (completed, skipped, failed or aborted) or is reported missed by its
site; a site none of whose planned blocks has any result was silent. The supervisor prints this
table and exits non-zero when a site was silent, so a lost night is never mistaken for a good one.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path

from ..core.loop.replan import in_force_until
from ..core.survey.ledger import Ledger


@dataclass(frozen=True)
class SiteAccount:
    """One site over the night: planned blocks, and how many of them have any result."""

    site: str
    planned_blocks: int
    with_result: int

    @property
    def without_result(self) -> int:
        return self.planned_blocks - self.with_result

    @property
    def silent(self) -> bool:
        """Planned work and not one result: the site lost its night."""
        return self.planned_blocks > 0 and self.with_result == 0


def account(ledger_path: Path) -> list[SiteAccount]:
    """Per site (sorted), its planned blocks of every stored plan and those with a result.

    A plan's blocks count up to the start of the next re-plan of its horizon: from there on
    the re-plan's blocks were the site's work (docs/operations.md, "Automatic re-plans").
    """
    with Ledger(ledger_path, read_only=True) as ledger:
        plans = [ledger.plan(plan_id) for plan_id in ledger.plan_ids()]
        reported = set(ledger.observations().block_id.tolist())
    until = in_force_until({plan.plan_id: plan.horizon.start for plan in plans})
    blocks = [b for plan in plans for b in plan.blocks if b.start < until[plan.plan_id]]
    planned = Counter(b.site for b in blocks)
    answered = Counter(b.site for b in blocks if b.block_id in reported)
    return [SiteAccount(site, planned[site], answered[site]) for site in sorted(planned)]


def describe(accounts: list[SiteAccount]) -> list[str]:
    """One line per site that lost something, worst first; empty when nothing was lost."""
    lines = []
    for a in sorted(accounts, key=lambda a: (not a.silent, -a.without_result, a.site)):
        if a.silent:
            lines.append(f"site {a.site} was SILENT: none of its {a.planned_blocks} planned "
                         "blocks has a result (it heard no plan or no clock: see its log)")
        elif a.without_result:
            lines.append(f"site {a.site}: {a.without_result} of {a.planned_blocks} planned "
                         "blocks without a result (missed after a fault or dome closure, or lost)")
    return lines


def as_json(accounts: list[SiteAccount]) -> list[dict[str, object]]:
    return [{**asdict(a), "without_result": a.without_result, "silent": a.silent}
            for a in accounts]
