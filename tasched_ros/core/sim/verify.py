"""Checks of a finished night: the graph's ledger against the offline simulator, and timing.

The node graph and :class:`~tasched_ros.core.simulator.Simulator` run the same core functions,
so for the same configuration and seed every executed record must agree: same task ids,
telescopes, start/end, outcome and quality. The graph tests and the night benchmarks use this.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..config import RunConfig
from ..model import Visibility
from ..survey.ledger import Ledger, ObservationTable
from .simulator import Simulator

#: Times are computed, not measured, on both sides: anything past float noise is a difference.
TIME_TOLERANCE_S = 1e-3
#: The quality columns come from the same functions on the same inputs: float noise only.
QUALITY_RTOL = 1e-9


@dataclass(frozen=True)
class OfflineNight:
    """What the offline simulator produced for a configuration."""

    table: ObservationTable
    planned_task_ids: frozenset[str]  # the regular (not reserve) tasks of every queue
    planned_block_ids: frozenset[str]  # their blocks (a restarted site may move a visit)
    visibilities: tuple[Visibility, ...]


@dataclass(frozen=True)
class Comparison:
    """Record-by-record agreement of two observation tables, keyed by task id."""

    n_graph: int
    n_offline: int
    only_graph: tuple[str, ...]
    only_offline: tuple[str, ...]
    differing: tuple[str, ...]

    @property
    def identical(self) -> bool:
        return not (self.only_graph or self.only_offline or self.differing)

    @property
    def n_differing(self) -> int:
        return len(self.only_graph) + len(self.only_offline) + len(self.differing)


def simulate_offline(config: RunConfig) -> OfflineNight:
    """Run the offline simulator for ``config`` (all its days) against an in-memory ledger."""
    with Ledger(":memory:") as ledger:
        sim = Simulator(config, ledger)
        planned = [t for outcome in sim.run() for queues in outcome.queues.values()
                   for q in queues.queues.values() for t in q if not t.reserve]
        return OfflineNight(ledger.observations(), frozenset(t.task_id for t in planned),
                            frozenset(t.block_id for t in planned), tuple(sim.visibilities))


def _rows(table: ObservationTable) -> dict[str, tuple]:
    """Per task id: where, what, outcome, verdict; start and end; the quality judged.

    The verdict counts: the metrics count only good COMPLETED observations, and so does the
    history the next plan reads. The quality (airmass, seeing, sky, m5) comes from the same
    sky model on both sides, so it agrees to float noise too: one taken under another sky (a
    report the driver had not heard) is a different record even where it passes the cuts.
    """
    return {
        str(table.task_id[i]): (
            (str(table.site[i]), str(table.telescope[i]), int(table.field_id[i]),
             int(table.outcome[i]), bool(table.quality_ok[i])),
            (float(table.start[i]), float(table.end[i])),
            (float(table.airmass[i]), float(table.seeing_arcsec[i]),
             float(table.sky_mag_arcsec2[i]), float(table.m5[i])))
        for i in range(len(table))
    }


def _same(a: tuple, b: tuple) -> bool:
    return (a[0] == b[0] and np.allclose(a[1], b[1], rtol=0.0, atol=TIME_TOLERANCE_S)
            and np.allclose(a[2], b[2], rtol=QUALITY_RTOL, atol=0.0, equal_nan=True))


def compare(graph: ObservationTable, offline: ObservationTable) -> Comparison:
    """Which task ids are missing on either side, and which differ in any compared column."""
    g, o = _rows(graph), _rows(offline)
    return Comparison(
        len(g), len(o),
        tuple(sorted(set(g) - set(o))),
        tuple(sorted(set(o) - set(g))),
        tuple(sorted(k for k in set(g) & set(o) if not _same(g[k], o[k]))),
    )


def early_starts(ledger: Ledger, plan_ids: Iterable[str]) -> int:
    """Observations of planned blocks that started before their block's window opened."""
    opens = {b.block_id: b.start for pid in plan_ids for b in ledger.planned_blocks(pid)}
    table = ledger.observations()
    return sum(
        1 for block, start in zip(table.block_id, table.start)
        if start < opens.get(str(block), -np.inf) - TIME_TOLERANCE_S
    )
