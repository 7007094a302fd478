"""Everything a report shows, gathered from a run folder with no graph running.

The observations and plans come from the run's ledger (``ledger.sqlite``), or from its bag when
the folder has one (``bag/``, see :mod:`.from_bag`); sites, fields and horizons from the
``config.json`` the run was started with. What the metrics need beyond that -- each day's
visibility, which is TAR's denominator -- is recomputed from the config exactly as the planner
computed it, forecast included; in a simulation the actual dome (the simulated weather) and the
simulated telescope faults are recomputed the same way, from the same seeds.
"""

from __future__ import annotations

import json
import sqlite3
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...core.config import RunConfig, from_mapping
from ...core.errors import InputError
from ...core.model import (
    Fault,
    FieldCatalog,
    GlobalPlan,
    Horizon,
    Mode,
    PlanStatistics,
    SchedulingBlock,
    Site,
    Visibility,
)
from ...core.sky.visibility import compute_visibility
from ...core.survey.ledger import Ledger, ObservationTable
from ...core.world.faults import faults_modelled, simulate_faults
from ...core.world.weather import forecast_open, simulate_weather


@dataclass(eq=False)
class Day:
    """One planning horizon of the run and what the world did in it."""

    index: int
    horizon: Horizon
    visibility: Visibility
    dome_open: np.ndarray | None = None  # bool[site, slot]; None when the weather was clear
    faults: list[Fault] = field(default_factory=list)


@dataclass(frozen=True)
class PlanEntry:
    """One plan the global scheduler made: a horizon's first plan or a replan."""

    plan_id: str
    horizon: Horizon
    stats: PlanStatistics


@dataclass(eq=False)
class RunData:
    folder: Path
    source: str  # what the observations were read from: "ledger" or "bag"
    config: RunConfig
    sites: tuple[Site, ...]
    fields: FieldCatalog
    days: list[Day]
    plans: list[PlanEntry]
    table: ObservationTable  # every observation of the run, by start time
    reason: np.ndarray  # str per row of ``table``
    follow_up: np.ndarray  # bool per row: a task of a follow-up (ToO) block
    missed: list[SchedulingBlock]  # planned blocks that no observation completed
    notes: list[str] = field(default_factory=list)  # what the reader should know first

    @property
    def n_telescopes(self) -> dict[str, int]:
        return {s.name: s.n_telescopes for s in self.sites}

    def day_of(self, start: np.ndarray) -> np.ndarray:
        """Index into ``days`` of the horizon each instant falls in (-1 outside every day)."""
        starts = np.array([d.horizon.start for d in self.days])
        ends = np.array([d.horizon.end for d in self.days])
        k = np.searchsorted(starts, start, side="right") - 1
        return np.where((k >= 0) & (start < ends[np.maximum(k, 0)]), k, -1)


def load_config(folder: Path) -> RunConfig:
    path = folder / "config.json"
    try:
        data = json.loads(path.read_text())
    except OSError as err:
        raise InputError(f"no run configuration here: {err.strerror}", source=str(path)) from err
    except json.JSONDecodeError as err:
        raise InputError(f"not valid JSON: {err}", source=str(path)) from err
    return from_mapping(data, str(path))


def day_index(config: RunConfig, start: float) -> int:
    first = config.horizon_at(0)
    return int(np.floor((start - first.start) / first.duration_s + 1e-9))


def make_day(
    config: RunConfig, sites: tuple[Site, ...], fields: FieldCatalog, index: int, with_faults: bool
) -> Day:
    """Day ``index`` as the planner saw it (visibility with the forecast) and as it happened."""
    horizon = config.horizon_at(index)
    names = [s.name for s in sites]
    seed = config.simulation.seed + index
    forecast = dome = None
    if config.simulation.weather:
        trace = simulate_weather(names, horizon, config.weather, seed)
        forecast, dome = forecast_open(trace, config.weather, seed), trace.dome_open
    faults = (
        simulate_faults(sites, horizon, config.faults, seed)
        if with_faults
        else []
    )
    vis = compute_visibility(sites, fields, horizon, config.visibility, forecast_open=forecast)
    return Day(index, horizon, vis, dome, faults)


def make_days(
    config: RunConfig,
    sites: tuple[Site, ...],
    fields: FieldCatalog,
    plan_starts: list[float],
    with_faults: bool,
) -> list[Day]:
    indices = sorted({day_index(config, s) for s in plan_starts})
    if not indices:
        raise InputError(
            "no plan recorded: the run never planned a horizon", source="plans", value=0
        )
    return [make_day(config, sites, fields, k, with_faults) for k in indices]


def _ledger_extras(path: Path) -> tuple[list[str], dict[str, str]]:
    """Plan ids by horizon start and every observation's reason, which the Ledger API omits."""
    db = sqlite3.connect(f"file:{path.resolve()}?mode=ro", uri=True)
    try:
        plan_ids = [
            r[0]
            for r in db.execute(
                "SELECT plan_id FROM plans ORDER BY horizon_start, recorded_at, plan_id"
            )
        ]
        reasons = dict(db.execute("SELECT task_id, reason FROM observations"))
    finally:
        db.close()
    return plan_ids, reasons


def follow_up_rows(table: ObservationTable, plans: list[GlobalPlan]) -> np.ndarray:
    blocks = {b.block_id for p in plans for b in p.blocks if b.mode == Mode.FOLLOW_UP}
    return np.isin(table.block_id.astype(str), np.array(sorted(blocks), dtype=str))


def in_force(
    plans: list[GlobalPlan], blocks: list[list[SchedulingBlock]]
) -> list[SchedulingBlock]:
    """Of each plan's ``blocks``, those starting before a replan of its horizon took over."""
    out = []
    for k, (plan, mine) in enumerate(zip(plans, blocks, strict=True)):
        following = plans[k + 1].horizon.start if k + 1 < len(plans) else np.inf
        until = following if following < plan.horizon.end else np.inf
        out += [b for b in mine if b.start < until]
    return out


def assemble(
    folder: Path,
    source: str,
    config: RunConfig,
    ledger: Ledger,
    plan_ids: list[str],
    reasons: dict[str, str],
    with_faults: bool,
) -> RunData:
    """The report's view of a run, from a ledger (the run's own, or one rebuilt from a bag)."""
    plans = [ledger.plan(p) for p in plan_ids]
    missed = in_force(plans, [ledger.missed_blocks(p) for p in plan_ids])
    table = ledger.observations()
    sites, fields = config.sites(), config.fields()
    days = make_days(config, sites, fields, [p.horizon.start for p in plans], with_faults)
    reason = np.array([reasons.get(t, "") for t in table.task_id.tolist()], dtype=object)
    return RunData(
        folder,
        source,
        config,
        sites,
        fields,
        days,
        [PlanEntry(p.plan_id, p.horizon, p.stats) for p in plans],
        table,
        reason,
        follow_up_rows(table, plans),
        missed,
    )


def from_ledger(folder: Path) -> RunData:
    """The run as its ledger recorded it."""
    config = load_config(folder)
    path = folder / "ledger.sqlite"
    if not path.exists():
        raise InputError("no ledger.sqlite in the run folder", source=str(folder), value=str(path))
    with Ledger(path, read_only=True) as ledger:
        plan_ids, reasons = _ledger_extras(path)
        return assemble(
            folder, "ledger", config, ledger, plan_ids, reasons,
            faults_modelled(config.faults, config.sites()),
        )
