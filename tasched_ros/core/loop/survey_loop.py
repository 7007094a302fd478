"""One horizon of the survey: history -> forecast -> plan, then feedback -> metrics -> summary.

The offline :class:`~..sim.simulator.Simulator` dispatches and executes in between in-process;
the ``global_scheduler`` node publishes the plan and ingests the sites' results as they arrive.
Both call the same two methods, so both plan from the same history and forecast and close with
the same feedback, metrics and summary entry.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import RunConfig
from ..model import FieldCatalog, GlobalPlan, Horizon, SchedulingBlock, Site, Visibility
from ..planning.horizon_planner import HorizonPlan
from ..sky.visibility import compute_visibility
from ..survey.audit import AuditSky
from ..survey.feedback import WeightUpdate, update_weights
from ..survey.ledger import Ledger
from ..survey.metrics import SurveyMetrics, survey_metrics
from ..survey.summary import horizon_summary
from ..world.weather import WeatherTrace, forecast_open, simulate_weather
from .replan import (
    ReplanRequest,
    first_plan_id,
    in_force_until,
    replan_capacity,
    replan_horizon,
    replan_id,
    replan_number,
)


def plan_id_for(horizon: Horizon) -> str:
    return time.strftime("plan-%Y%m%dT%H%MZ", time.gmtime(horizon.start))


def day_weather(config: RunConfig, sites: Sequence[Site], day: int,
                horizon: Horizon) -> tuple[WeatherTrace | None, np.ndarray | None]:
    """The day's simulated weather and its forecast on ``horizon``'s slots (None: clear).

    What the plans are made with; the sim clock's re-plan holds read the same forecast.
    """
    if not config.simulation.weather:
        return None, None
    seed = config.simulation.seed + day
    weather = simulate_weather([s.name for s in sites], config.horizon_at(day), config.weather,
                               seed)
    return weather, forecast_open(weather, config.weather, seed)[:, -horizon.n_slots:]


@dataclass(eq=False)
class PlannedHorizon:
    """One plan of a day, ready to dispatch.

    ``weather`` is the day's simulated weather (``None``: clear, or simulation without weather);
    ``forecast_open`` its forecast on the planned horizon's slots, which shaped the plan.
    """

    day: int
    planned: HorizonPlan
    reserves: dict[str, list[SchedulingBlock]]
    weather: WeatherTrace | None
    forecast_open: np.ndarray | None

    @property
    def plan(self) -> GlobalPlan:
        return self.planned.plan


@dataclass(eq=False)
class HorizonClose:
    """What closing a horizon produced: the feedback, the survey's metrics, its summary entry."""

    feedback: WeightUpdate
    metrics: SurveyMetrics
    summary: dict[str, Any]


class SurveyLoop:
    """The global level's per-horizon work against one ledger.

    One thread plans and closes (the node's ledger worker), as SQLite wants; ``reconfigure``
    may come from another (a parameter change): each call reads the config and planner once.
    """

    def __init__(self, config: RunConfig, ledger: Ledger, *, sites: tuple[Site, ...] | None = None,
                 fields: FieldCatalog | None = None):
        self.ledger = ledger
        self.sites = sites if sites is not None else config.sites()
        self.fields = fields if fields is not None else config.fields()
        self.audit = AuditSky(self.sites, self.fields, config.visibility)
        self.visibilities: list[Visibility] = []  # one per closed day: what the metrics see
        self._first_visibility: dict[int, Visibility] = {}
        self.reconfigure(config)

    def reconfigure(self, config: RunConfig) -> None:
        """Plan (and close) with ``config`` from the next call on: a run-time parameter change."""
        self.config = config
        self.planner = config.planner(self.sites, self.fields)

    def plan(self, day: int, *, horizon: Horizon | None = None, plan_id: str | None = None,
             capacity: np.ndarray | None = None, reason: str = "",
             start: Sequence[SchedulingBlock] | None = None,
             deadline: float | None = None,
             history_until: float | None = None) -> PlannedHorizon:
        """Plan ``horizon`` (default: the whole day) from the history so far, record it.

        A replan passes the rest of the day as ``horizon``, the telescopes still in service as
        ``capacity[site, block]``, its ``reason`` (prefixed to the plan's detail), the plan it
        replaces as ``start`` (the warm start), its wall ``deadline`` (monotonic) and the
        instant it was decided as ``history_until``: it plans from the observations ended by
        then, not from those that came in while it waited for its turn (the node graph's sim
        clock may have moved on by the time it runs; the offline run has none of them yet).
        The day's first plan is the one its metrics count visibility against.
        """
        cfg, planner = self.config, self.planner
        horizon = horizon or cfg.horizon_at(day)
        weather, forecast = self.weather(day, horizon)
        until = horizon.start if history_until is None else min(history_until, horizon.start)
        history = self.ledger.history(self.fields.ids, until=until)
        planned = planner.plan(horizon, history, plan_id=plan_id or plan_id_for(horizon),
                               forecast_open=forecast, capacity=capacity, start=start,
                               deadline=deadline)
        planned.plan.history_until = until
        if reason:
            planned.plan.stats.detail = f"{reason}; {planned.plan.stats.detail}"
        self.ledger.record_plan(planned.plan)
        if day not in self._first_visibility:
            self._first_visibility[day] = self.metric_visibility(day, planned)
        return PlannedHorizon(day, planned, self.reserves(planned), weather, forecast)

    def metric_visibility(self, day: int, planned: HorizonPlan | None = None) -> Visibility:
        """What ``day``'s metrics count observable time against: the survey's limits, all day.

        ``planned``'s own visibility when it was computed for exactly that (not for a re-plan's
        rest of the day, nor with the planner's quality floor).
        """
        whole = self.config.horizon_at(day)
        if (planned is not None and planned.plan.horizon == whole
                and self.planner.visibility_config == self.config.visibility):
            return planned.visibility
        return compute_visibility(self.sites, self.fields, whole, self.config.visibility,
                                  forecast_open=self.weather(day, whole)[1])

    def replan_request(self, day: int, t: float, n: int, reason: str,
                       in_service: Mapping[str, int]) -> ReplanRequest | None:
        """The day's ``n``-th re-plan, decided at sim time ``t`` (``None``: no block left).

        The rest of the horizon from the next block boundary, on the telescopes ``in_service``
        (a site missing: all of them); the node's Replan service and automatic re-plans and
        the offline run's re-plans all come through here.
        """
        horizon = self.config.horizon_at(day)
        sub = replan_horizon(horizon, t)
        if sub is None:
            return None
        return ReplanRequest(sub, replan_id(plan_id_for(horizon), n),
                             replan_capacity(self.sites, in_service, sub), reason, t)

    def replan(self, day: int, request: ReplanRequest, current: PlannedHorizon | None,
               deadline: float) -> PlannedHorizon:
        """Plan ``request``, warm-started from ``current`` (``replan.warm_start``) by ``deadline``.

        ``deadline`` is monotonic wall time (``replan.deadline_s`` after the decision).
        """
        warm = current is not None and self.config.replan.warm_start
        return self.plan(day, horizon=request.horizon, plan_id=request.plan_id,
                         capacity=request.capacity, reason=f"replan: {request.reason}",
                         start=current.plan.blocks if warm else None, deadline=deadline,
                         history_until=request.decided_at)

    def reload(self, day: int, plan_id: str) -> PlannedHorizon:
        """``day``'s plan ``plan_id`` as the ledger kept it, ready to send again (a restart).

        Not planned again: a re-plan depended on what the sites reported then. The day's
        metrics still count visibility against its whole horizon, as its first plan saw it.
        """
        plan = self.ledger.plan(plan_id)
        weather, forecast = self.weather(day, plan.horizon)
        until = plan.horizon.start if plan.history_until is None else plan.history_until
        history = self.ledger.history(self.fields.ids, until=until)
        planned = self.planner.replay(plan, history, forecast)
        if day not in self._first_visibility:
            self._first_visibility[day] = self.metric_visibility(day, planned)
        return PlannedHorizon(day, planned, self.reserves(planned), weather, forecast)

    def latest_replan(self, day: int) -> str | None:
        """The id of ``day``'s last re-plan in the ledger (``None``: it has none)."""
        first = self.plan_id(day)
        replans = [p for p in self.ledger.plan_ids() if replan_number(p) and p.startswith(first)]
        return max(replans, key=replan_number, default=None)

    def reserves(self, planned: HorizonPlan) -> dict[str, list[SchedulingBlock]]:
        """Each site's spares for ``planned`` (``dispatch.n_reserve`` per telescope)."""
        cfg = self.config.dispatch
        return {s.name: planned.reserve_blocks(s, self.fields, n_per_telescope=cfg.n_reserve,
                                               min_task_slots=cfg.min_task_slots)
                for s in self.sites}

    def plan_id(self, day: int) -> str:
        """The id of ``day``'s first plan (its feedback is filed under it)."""
        return plan_id_for(self.config.horizon_at(day))

    def weather(self, day: int,
                horizon: Horizon) -> tuple[WeatherTrace | None, np.ndarray | None]:
        """The day's simulated weather and its forecast on ``horizon``'s slots (None: clear)."""
        return day_weather(self.config, self.sites, day, horizon)

    def resume(self, days: int) -> int:
        """The first of ``days`` the ledger has not closed: where a restarted run goes on.

        The days before it were closed by an earlier run on this ledger (their feedback is in);
        their visibility, which the metrics count the telescope time against, is computed again
        as their first plan saw it. A day that was planned but not closed is planned again from
        its start -- the same plan, as planning reads only the history before the horizon.
        """
        day = 0
        while day < days and self.ledger.day_closed(self.plan_id(day)):
            day += 1
        for d in range(len(self.visibilities), day):
            self.visibilities.append(self.metric_visibility(d))
        return day

    def close(self, day: int, planned: PlannedHorizon) -> HorizonClose:
        """Close the day once its results are in the ledger.

        ``planned`` (the day's last plan) goes into the feedback weights with the day's earlier
        plans, each up to the re-plan that took over, then come the survey's metrics over
        every day so far and the day's summary entry.
        """
        cfg = self.config
        last = planned.plan.plan_id
        earlier = sorted((p for p in self.ledger.plan_ids() if first_plan_id(p) == first_plan_id(
            last) and replan_number(p) < replan_number(last)), key=replan_number)
        until = in_force_until({p: self.ledger.plan(p).horizon.start for p in [*earlier, last]})
        feedback = update_weights(self.ledger, last, config=cfg.feedback,
                                  replaced={p: until[p] for p in earlier})
        self.visibilities.append(self._first_visibility.pop(day, planned.planned.visibility))
        horizon = cfg.horizon_at(day)
        table = self.ledger.observations(until=horizon.end)
        survey = table.select(table.field_id >= 0)  # a target's (negative id) is no coverage
        metrics = survey_metrics(survey, self.fields.ids,
                                 self.visibilities, {s.name: s.n_telescopes for s in self.sites},
                                 sky=self.audit)
        summary = horizon_summary(self.ledger, day, horizon, planned.plan, metrics, feedback)
        return HorizonClose(feedback, metrics, summary)
