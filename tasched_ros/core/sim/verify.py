"""Checks of a finished night: the graph's ledger against the offline simulator, and timing.

The node graph and :class:`~tasched_ros.core.simulator.Simulator` run the same core functions,
so for the same configuration and seed (no faults) every executed record must agree: same task
ids, telescopes, start/end and outcome. The graph test and the night benchmark both use this.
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
    """Per task id: where, what, how it ended, whether judged good, then its start and end.

    Good counts: the metrics count only good COMPLETED observations, and so does the history
    the next plan reads.
    """
    return {
        str(table.task_id[i]): (
            str(table.site[i]), str(table.telescope[i]), int(table.field_id[i]),
            int(table.outcome[i]), bool(table.quality_ok[i]), float(table.start[i]),
            float(table.end[i]))
        for i in range(len(table))
    }


def _same(a: tuple, b: tuple) -> bool:
    return a[:5] == b[:5] and np.allclose(a[5:], b[5:], rtol=0.0, atol=TIME_TOLERANCE_S)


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
