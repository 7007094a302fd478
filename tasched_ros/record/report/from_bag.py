"""A run read back from its bag (``RUN_DIR/bag``) instead of its ledger.

The bag's ``/observation_results`` and plans (``/<site>/site_plan`` blocks, ``/plan_statistics``)
are replayed into an in-memory :class:`Ledger`, so that repeated or upgraded results follow the
ledger's own rule (the most final report of a task wins) and the rest of the report reads it
exactly as it reads a run's ledger. What only the bag knows replaces the recomputed world: the
dome as ``/<site>/conditions`` reported it, and the intervals in which a telescope's
``/<site>/<telescope>/status`` said FAULT or OFFLINE.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ...core.errors import InputError
from ...core.model import Fault, GlobalPlan, Horizon, PlanStatistics, SchedulingBlock
from ...core.survey.ledger import Ledger
from ...ros import names
from ...ros.convert import block_from_msg, record_from_msg, stats_from_msg
from ...ros.timeconv import from_time_msg
from ..bag_reader import BagError, read_messages
from .rundata import Day, RunData, assemble, load_config

#: TelescopeStatus states in which a telescope is out of service (FAULT, OFFLINE).
DOWN_STATES = (3, 4)


@dataclass
class BagContents:
    """What the report takes from a bag, message by message."""

    horizons: dict[str, Horizon] = field(default_factory=dict)
    blocks: dict[str, dict[str, SchedulingBlock]] = field(default_factory=dict)
    stats: dict[str, PlanStatistics] = field(default_factory=dict)
    dome: dict[str, list[tuple[float, bool]]] = field(default_factory=lambda: defaultdict(list))
    states: dict[tuple[str, str], list[tuple[float, int]]] = field(
        default_factory=lambda: defaultdict(list)
    )

    def plan(self, plan_id: str) -> GlobalPlan:
        blocks = sorted(self.blocks.get(plan_id, {}).values(), key=lambda b: (b.start, b.site))
        return GlobalPlan(
            plan_id, self.horizons[plan_id], blocks, self.stats.get(plan_id, PlanStatistics())
        )


def read_bag(folder: Path, ledger: Ledger) -> tuple[BagContents, dict[str, str]]:
    """Fold the bag's messages into ``ledger`` (results) and a :class:`BagContents`."""
    got, reasons = BagContents(), {}
    for m in read_messages(folder / "bag"):
        msg, topic = m.msg, m.topic
        if topic == names.OBSERVATION_RESULTS_TOPIC:
            record = record_from_msg(msg)
            if ledger.record(record):
                reasons[record.task_id] = record.reason
        elif topic == names.PLAN_STATISTICS_TOPIC:
            got.stats[msg.plan_id] = stats_from_msg(msg)
        elif m.msgtype == "tasched_interfaces/msg/SitePlan":
            start = from_time_msg(msg.horizon_start)
            got.horizons[msg.plan_id] = Horizon(
                start, from_time_msg(msg.horizon_end) - start, msg.slot_s, msg.block_s
            )
            plan_blocks = got.blocks.setdefault(msg.plan_id, {})
            plan_blocks.update((b.block_id, block_from_msg(b)) for b in msg.blocks)
        elif m.msgtype == "tasched_interfaces/msg/SiteConditions":
            got.dome[msg.site].append((from_time_msg(msg.header.stamp), bool(msg.dome_open)))
        elif m.msgtype == "tasched_interfaces/msg/TelescopeStatus":
            got.states[msg.site, msg.telescope].append(
                (from_time_msg(msg.header.stamp), int(msg.state))
            )
    return got, reasons


def dome_on_slots(samples: list[tuple[float, bool]], horizon: Horizon) -> np.ndarray:
    """The last report at or before each slot's middle (open before the first report)."""
    times = np.array([t for t, _ in samples])
    open_ = np.array([o for _, o in samples], dtype=bool)
    order = np.argsort(times, kind="stable")
    k = np.searchsorted(times[order], horizon.slot_mids(), side="right") - 1
    return np.where(k >= 0, open_[order][np.maximum(k, 0)], True)


def down_spans(
    site: str, telescope: str, samples: list[tuple[float, int]], end: float
) -> list[Fault]:
    """FAULT/OFFLINE intervals: from the first such status to the next status saying otherwise."""
    out, since = [], None
    for t, state in sorted(samples):
        if state in DOWN_STATES and since is None:
            since = t
        elif state not in DOWN_STATES and since is not None:
            out.append(Fault(site, telescope, since, t))
            since = None
    if since is not None:
        out.append(Fault(site, telescope, since, end))
    return out


def with_bag_world(day: Day, got: BagContents) -> Day:
    h, sites = day.horizon, day.visibility.site_names
    dome = day.dome_open
    if any(got.dome.get(s) for s in sites):
        dome = np.stack(
            [
                dome_on_slots(got.dome[s], h) if got.dome.get(s) else np.ones(h.n_slots, bool)
                for s in sites
            ]
        )
    faults = [
        f
        for (site, tel), samples in sorted(got.states.items())
        for f in down_spans(site, tel, samples, h.end)
        if f.end > h.start and f.start < h.end
    ]
    return replace(day, dome_open=dome, faults=faults if got.states else day.faults)


def from_bag(folder: Path) -> RunData:
    """The run as its bag recorded it (config.json still says what the run was)."""
    config = load_config(folder)
    with Ledger(":memory:") as ledger:
        try:
            got, reasons = read_bag(folder, ledger)
        except BagError as err:
            raise InputError(str(err), source=str(folder / "bag")) from err
        plan_ids = sorted(got.horizons, key=lambda p: (got.horizons[p].start, p))
        for plan_id in plan_ids:
            ledger.record_plan(got.plan(plan_id))
        run = assemble(folder, "bag", config, ledger, plan_ids, reasons, with_faults=False)
    run.days = [with_bag_world(d, got) for d in run.days]
    run.notes += compare_with_ledger(folder, run)
    return run


def compare_with_ledger(folder: Path, run: RunData) -> list[str]:
    """A bag recorded beside a ledger should hold what the ledger holds; say so, or what not."""
    path = folder / "ledger.sqlite"
    if not path.exists():
        return []
    with Ledger(path, read_only=True) as ledger:
        stored = ledger.observations()
    in_bag, in_ledger = set(run.table.task_id.tolist()), set(stored.task_id.tolist())
    if in_bag == in_ledger:
        return [f"The bag and the run's ledger hold the same {len(in_bag)} results."]
    return [
        f"The bag holds {len(in_bag)} results, the run's ledger {len(in_ledger)}: "
        f"{len(in_ledger - in_bag)} only in the ledger, {len(in_bag - in_ledger)} only in "
        "the bag (a recorder that joined late or stopped early?); this report shows the "
        "bag's (tasched-report --source ledger for the ledger's)."
    ]
