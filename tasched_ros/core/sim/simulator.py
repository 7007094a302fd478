"""The offline survey simulator: D consecutive horizons, planned, dispatched, executed, fed back.

No ROS: the global level (:class:`SurveyLoop`), the site level (:func:`dispatch_site`,
:func:`run_site`) and the ledger talk through plain calls. The node graph drives the same
:class:`SurveyLoop`, so for the same seed and no faults both produce the same observations.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..config import RunConfig
from ..loop.survey_loop import SurveyLoop
from ..model import FieldCatalog, Horizon, ObservationRecord, ObservationTask, Site, Visibility
from ..planning.horizon_planner import HorizonPlan, HorizonPlanner
from ..site.dispatch import SiteQueues, dispatch_site
from ..site.site_run import run_site
from ..survey.audit import AuditSky
from ..survey.feedback import WeightUpdate
from ..survey.ledger import Ledger
from ..survey.metrics import SurveyMetrics
from ..telescope.execution import Conditions
from ..world.faults import simulate_faults
from ..world.weather import WeatherTrace


@dataclass(eq=False)
class HorizonOutcome:
    """What one simulated horizon produced, and the survey's metrics after it."""

    day: int
    planned: HorizonPlan
    queues: dict[str, SiteQueues]
    records: list[ObservationRecord]
    missed: list[ObservationTask]
    metrics: SurveyMetrics
    feedback: WeightUpdate
    summary: dict[str, Any]  # the day's entry of summary.json
    timings_s: dict[str, float] = field(default_factory=dict)


def conditions_lookup(trace: WeatherTrace | None, site_index: int, horizon: Horizon,
                      median_seeing: float) -> Callable[[float], Conditions]:
    """Conditions at a time from the site's weather trace (clear and median seeing without)."""
    if trace is None:
        clear = Conditions(True, 0.0, median_seeing)
        return lambda t: clear

    def at(t: float) -> Conditions:
        i = int(np.clip((t - horizon.start) // horizon.slot_s, 0, horizon.n_slots - 1))
        return Conditions(bool(trace.dome_open[site_index, i]),
                          float(trace.cloud_fraction[site_index, i]),
                          float(trace.seeing_arcsec[site_index, i]))
    return at


class Simulator:
    """Runs horizons one after another against one ledger."""

    def __init__(self, config: RunConfig, ledger: Ledger, *, sites: tuple[Site, ...] | None = None,
                 fields: FieldCatalog | None = None):
        self.config = config
        self.ledger = ledger
        self.loop = SurveyLoop(config, ledger, sites=sites, fields=fields)
        self.sites = self.loop.sites
        self.fields = self.loop.fields

    @property
    def planner(self) -> HorizonPlanner:
        return self.loop.planner

    @property
    def audit(self) -> AuditSky:
        return self.loop.audit

    @property
    def visibilities(self) -> list[Visibility]:
        return self.loop.visibilities

    def run(self, days: int | None = None) -> Iterator[HorizonOutcome]:
        for day in range(self.config.simulation.days if days is None else days):
            yield self.run_horizon(day)

    def run_horizon(self, day: int) -> HorizonOutcome:
        cfg = self.config
        clock = time.perf_counter()
        planned = self.loop.plan(day)
        horizon, trace = planned.plan.horizon, planned.weather
        faults = simulate_faults(self.sites, horizon, cfg.faults, cfg.simulation.seed + day)
        t_plan = time.perf_counter()

        queues, records, missed = {}, [], []
        for i, site in enumerate(self.sites):
            state = dispatch_site(
                site, planned.plan.for_site(site.name), horizon,
                available=[t.name for t in site.telescopes], now=horizon.start,
                reserve_blocks=planned.reserves[site.name], config=cfg.dispatch)
            run = run_site(state,
                           conditions_lookup(trace, i, horizon, cfg.weather.seeing_median_arcsec),
                           faults=faults, dome_open=None if trace is None else trace.dome_open[i],
                           limits=cfg.sky_limits(site), quality=cfg.quality)
            queues[site.name] = run.state
            records += run.records
            missed += run.missed
        t_run = time.perf_counter()

        self.ledger.record_many(records)
        closed = self.loop.close(day, planned)
        timings = {"plan": t_plan - clock, "execute": t_run - t_plan,
                   "ledger+metrics": time.perf_counter() - t_run}
        return HorizonOutcome(day, planned.planned, queues, records, missed, closed.metrics,
                              closed.feedback, closed.summary, timings)
