"""The offline survey simulator: D consecutive horizons, planned, dispatched, executed, fed back.

No ROS: the global level (:class:`SurveyLoop`), the site level (:func:`take_over`, its dispatch
of each plan, and :func:`run_site`) and the ledger talk through plain calls. The node graph drives
the same :class:`SurveyLoop`, so for the same seed and no faults both produce the same
observations.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..config import RunConfig
from ..loop.replan import ReplanWatch
from ..loop.survey_loop import PlannedHorizon, SurveyLoop
from ..model import FieldCatalog, Horizon, ObservationRecord, ObservationTask, Site, Visibility
from ..planning.horizon_planner import HorizonPlan, HorizonPlanner
from ..site.dispatch import SiteQueues
from ..site.revise import take_over
from ..site.site_run import SiteRunner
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
        # one for the whole run, as the global scheduler's: it hears the sites from day to day
        self.watch = ReplanWatch(self.sites)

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

        runners = [
            SiteRunner.start(self.dispatch(site, planned, horizon.start,
                                           [t.name for t in site.telescopes]),
                             conditions_lookup(trace, i, horizon,
                                               cfg.weather.seeing_median_arcsec),
                             faults=faults,
                             dome_open=None if trace is None else trace.dome_open[i],
                             limits=cfg.sky_limits(site), quality=cfg.quality)
            for i, site in enumerate(self.sites)]
        stored = [0] * len(runners)
        if cfg.replan.enabled:
            planned = self.replan_on_events(day, planned, runners, stored)
        for runner in runners:
            runner.advance(math.inf)
        t_run = time.perf_counter()

        self.store(runners, stored)
        closed = self.loop.close(day, planned)
        timings = {"plan": t_plan - clock, "execute": t_run - t_plan,
                   "ledger+metrics": time.perf_counter() - t_run}
        return HorizonOutcome(day, planned.planned, {r.run.state.site.name: r.run.state
                                                     for r in runners},
                              [rec for r in runners for rec in r.run.records],
                              [m for r in runners for m in r.run.missed], closed.metrics,
                              closed.feedback, closed.summary, timings)

    def dispatch(self, site: Site, planned: PlannedHorizon, now: float,
                 available: Sequence[str], held: SiteQueues | None = None) -> SiteQueues:
        """``site``'s queues of ``planned`` from ``now``, taking over from ``held``: the node's."""
        return take_over(held, site, planned.plan.for_site(site.name), planned.plan.horizon,
                         available=available, at=now,
                         reserve_blocks=planned.reserves[site.name], config=self.config.dispatch)

    def replan_on_events(self, day: int, planned: PlannedHorizon, runners: list[SiteRunner],
                         stored: list[int]) -> PlannedHorizon:
        """The horizon's automatic re-plans (``replan.enabled``), as the global scheduler's.

        A :class:`ReplanWatch` hears what each site would report (its telescopes in service
        at every fault, repair and dome change of the world model, in time order); at each
        instant it finds a re-plan due, every site is run up to it, its results go to the
        ledger (the history the re-plan reads) and the rest of the horizon is planned by
        :meth:`SurveyLoop.replan`, warm-started from the running plan. The re-plan takes over at
        its start (the next block boundary), as at the site-scheduler node: the sites run the
        plan they hold to there, then dispatch the new one (a later re-plan before that instant
        takes over instead). Returns the day's last plan.
        """
        cfg = self.config.replan
        horizon = planned.plan.horizon
        watch = self.watch
        watch.planned({}, horizon.start)
        watch.forecast(horizon, planned.forecast_open)
        reports = sorted((t, i, up) for i, r in enumerate(runners) for t, up in r.reported())
        n, t0 = 0, horizon.start
        switch: PlannedHorizon | None = None  # the re-plan to take over at its start

        def take_over(until: float) -> None:
            nonlocal switch
            if switch is None or switch.plan.horizon.start > until:
                return
            start = switch.plan.horizon.start
            for runner in runners:
                runner.stop_at(start)
                state = runner.run.state
                runner.take_plan(self.dispatch(state.site, switch, start,
                                               sorted(state.available), state), start)
            switch = None

        for t, i, up in [*reports, (horizon.end, -1, ())]:
            while (at := watch.next_due(t0, t, cfg)) is not None:
                trigger = watch.due(at, cfg)
                assert trigger is not None  # next_due asked it
                request = self.loop.replan_request(day, at, n + 1, trigger.reason,
                                                   trigger.in_service)
                if request is None:  # the last block runs: nothing to re-plan, as the node
                    watch.planned(trigger.in_service, at)
                    break
                n += 1
                take_over(at)
                for runner in runners:
                    runner.stop_at(at)
                self.store(runners, stored)
                planned = switch = self.loop.replan(day, request, planned,
                                                    time.monotonic() + cfg.deadline_s)
                watch.planned(trigger.in_service, at)
                t0 = at
            if i < 0:
                break
            watch.report(self.sites[i].name, up, t)
            t0 = t
        take_over(math.inf)
        return planned

    def store(self, runners: Sequence[SiteRunner], stored: list[int]) -> None:
        """The records each site produced since the last call, into the ledger."""
        fresh = [rec for k, r in enumerate(runners) for rec in r.run.records[stored[k]:]]
        for k, r in enumerate(runners):
            stored[k] = len(r.run.records)
        self.ledger.record_many(fresh)
