"""The global level's one job per horizon: visibility, then the MILP, timed and reported.

Shared by the offline simulator and the ``global_scheduler`` node so that both plan
identically from the same configuration, history and forecast.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..model import (
    FieldCatalog,
    FieldHistory,
    GlobalPlan,
    Horizon,
    Mode,
    SchedulingBlock,
    Site,
    Visibility,
)
from ..sky.ephemeris import Ephemeris, compute_ephemeris
from ..sky.photometry import QualityCut
from ..sky.visibility import VisibilityConfig, compute_visibility
from .global_plan import plan_horizon
from .milp import MilpConfig
from .reserves import reserve_candidates
from .scoring import priority_term, uniformity_term


@dataclass(eq=False)
class HorizonPlan:
    plan: GlobalPlan
    visibility: Visibility
    ephemeris: Ephemeris
    field_scores: np.ndarray
    survey_filter: str
    exposure_s: float

    def site_index(self, site: str) -> int:
        return self.visibility.site_names.index(site)

    def reserve_blocks(self, site: Site, fields: FieldCatalog, *, n_per_telescope: int,
                       min_task_slots: int) -> list[SchedulingBlock]:
        """The spares shipped with a site's plan (see :func:`reserve_candidates`).

        No spare repeats a field planned at any site of this horizon: a reserve is extra
        coverage, never a second visit of a field another site already has.
        """
        horizon = self.plan.horizon
        return survey_visits(reserve_candidates(
            site, self.plan.blocks, horizon, horizon.start, self.visibility,
            self.site_index(site.name), fields, self.field_scores, n_per_telescope,
            min_task_slots), self.survey_filter, self.exposure_s)


def survey_visits(blocks: Sequence[SchedulingBlock], survey_filter: str,
                  exposure_s: float) -> list[SchedulingBlock]:
    """``blocks`` with the survey's filter and exposure on its survey blocks.

    Planned and reserve blocks alike: a spare is a survey visit too (reserves once kept the
    block's default filter, r, while the survey observed in z, and were judged in r).
    """
    return [replace(b, filter=survey_filter, exposure_s=exposure_s)
            if b.mode == Mode.SURVEY else b for b in blocks]


@dataclass(frozen=True)
class HorizonPlanner:
    sites: tuple[Site, ...]
    fields: FieldCatalog
    visibility_config: VisibilityConfig
    milp_config: MilpConfig
    survey_filter: str = "z"
    exposure_s: float = 30.0
    quality_cut: QualityCut | None = None

    def plan(self, horizon: Horizon, history: FieldHistory, *, plan_id: str,
             forecast_open: np.ndarray | None = None,
             capacity: np.ndarray | None = None,
             start: Sequence[SchedulingBlock] | None = None,
             deadline: float | None = None) -> HorizonPlan:
        """Plan ``horizon``; ``capacity[site, block]`` defaults to every telescope in service.

        ``start``, ``deadline``: a re-plan's warm start and wall deadline (:func:`plan_horizon`).
        """
        t0 = time.perf_counter()
        ephemeris, vis = self.sky(horizon, forecast_open)
        visibility_s = time.perf_counter() - t0
        plan = plan_horizon(self.sites, self.fields, vis, history, self.milp_config,
                            capacity=capacity, plan_id=plan_id, start=start, deadline=deadline)
        plan.stats.visibility_s = visibility_s
        plan.blocks = survey_visits(plan.blocks, self.survey_filter, self.exposure_s)
        return HorizonPlan(plan, vis, ephemeris, self.field_scores(history, horizon),
                           self.survey_filter, self.exposure_s)

    def replay(self, plan: GlobalPlan, history: FieldHistory,
               forecast_open: np.ndarray | None = None) -> HorizonPlan:
        """A plan made earlier (read back from the ledger) with the sky it was planned on.

        A restarted global scheduler sends it again as it was, with the same reserves, instead
        of planning anew: a re-plan cannot be repeated (it depended on the reports of then).
        """
        ephemeris, vis = self.sky(plan.horizon, forecast_open)
        return HorizonPlan(plan, vis, ephemeris, self.field_scores(history, plan.horizon),
                           self.survey_filter, self.exposure_s)

    def sky(self, horizon: Horizon,
            forecast_open: np.ndarray | None) -> tuple[Ephemeris, Visibility]:
        ephemeris = compute_ephemeris(self.sites, horizon)
        return ephemeris, compute_visibility(self.sites, self.fields, horizon,
                                             self.visibility_config, forecast_open=forecast_open,
                                             ephemeris=ephemeris, quality=self.quality_cut)

    def field_scores(self, history: FieldHistory, horizon: Horizon) -> np.ndarray:
        """Per-field worth at the horizon start: ranks reserve tasks at the sites."""
        c = self.milp_config
        uniform = uniformity_term(history, np.array([horizon.start]), c.rho,
                                  c.uniformity_scale)[:, 0]
        return (c.w_priority * priority_term(self.fields.priority, history.weight)
                + c.w_uniformity * uniform)
