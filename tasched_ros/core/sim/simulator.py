"""The offline survey simulator: D consecutive horizons, planned, dispatched, executed, fed back.

No ROS: the global level (:class:`HorizonPlanner`), the site level (:func:`dispatch_site`,
:func:`run_site`) and the ledger talk through plain calls. The node graph runs the same
functions, so for the same seed and no faults both produce the same observations.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from ..config import RunConfig
from ..model import FieldCatalog, Horizon, ObservationRecord, ObservationTask, Site, Visibility
from ..planning.horizon_planner import HorizonPlan, HorizonPlanner
from ..site.dispatch import SiteQueues, dispatch_site
from ..site.site_run import run_site
from ..survey.audit import AuditSky
from ..survey.feedback import WeightUpdate, update_weights
from ..survey.ledger import Ledger
from ..survey.metrics import SurveyMetrics, survey_metrics
from ..telescope.execution import Conditions
from ..world.weather import (
    WeatherTrace,
    forecast_open,
    simulate_faults,
    simulate_weather,
)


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
    timings_s: dict[str, float] = field(default_factory=dict)


def plan_id_for(horizon: Horizon) -> str:
    return time.strftime("plan-%Y%m%dT%H%MZ", time.gmtime(horizon.start))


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
        self.sites = sites if sites is not None else config.sites()
        self.fields = fields if fields is not None else config.fields()
        self.planner = HorizonPlanner(self.sites, self.fields, config.visibility, config.milp,
                                      config.quality.filter, config.quality.exposure_s)
        self.visibilities: list[Visibility] = []
        self.audit = AuditSky(self.sites, self.fields, config.visibility)

    def run(self, days: int | None = None) -> Iterator[HorizonOutcome]:
        for day in range(self.config.simulation.days if days is None else days):
            yield self.run_horizon(day)

    def run_horizon(self, day: int) -> HorizonOutcome:
        cfg = self.config
        seed = cfg.simulation.seed + day
        horizon = cfg.horizon_at(day)
        names = [s.name for s in self.sites]
        clock = time.perf_counter()
        trace = (simulate_weather(names, horizon, cfg.weather, seed)
                 if cfg.simulation.weather else None)
        faults = simulate_faults({s.name: [t.name for t in s.telescopes] for s in self.sites},
                                 horizon, cfg.weather, seed)
        history = self.ledger.history(self.fields.ids, until=horizon.start)
        planned = self.planner.plan(
            horizon, history, plan_id=plan_id_for(horizon),
            forecast_open=None if trace is None else forecast_open(trace, cfg.weather, seed))
        self.ledger.record_plan(planned.plan)
        t_plan = time.perf_counter()

        queues, records, missed = {}, [], []
        for i, site in enumerate(self.sites):
            state = dispatch_site(
                site, planned.plan.for_site(site.name), horizon,
                available=[t.name for t in site.telescopes], now=horizon.start,
                reserve_blocks=planned.reserve_blocks(
                    site, self.fields, n_per_telescope=cfg.dispatch.n_reserve,
                    min_task_slots=cfg.dispatch.min_task_slots),
                config=cfg.dispatch)
            run = run_site(state,
                           conditions_lookup(trace, i, horizon, cfg.weather.seeing_median_arcsec),
                           faults=faults, dome_open=None if trace is None else trace.dome_open[i],
                           limits=cfg.visibility, quality=cfg.quality)
            queues[site.name] = run.state
            records += run.records
            missed += run.missed
        t_run = time.perf_counter()

        self.ledger.record_many(records)
        feedback = update_weights(self.ledger, planned.plan.plan_id, config=cfg.feedback)
        self.visibilities.append(planned.visibility)
        metrics = survey_metrics(self.ledger.observations(until=horizon.end), self.fields.ids,
                                 self.visibilities, {s.name: s.n_telescopes for s in self.sites},
                                 sky=self.audit)
        timings = {"plan": t_plan - clock, "execute": t_run - t_plan,
                   "ledger+metrics": time.perf_counter() - t_run}
        return HorizonOutcome(day, planned, queues, records, missed, metrics, feedback, timings)
