"""Every scheduler on exactly the same inputs, scored by the same metric functions.

The inputs are one run config (sites, fields, horizons, constraints, quality model). Schedulers:

* ``ours``: the project's global MILP, site dispatch and execution (:func:`run_offline`);
* ``ours-no-airmass``: the same with ``milp.w_airmass=0``, the block score before it had an
  image-quality term;
* ``greedy``: the same pipeline with ``milp.solver=greedy``: the greedy planner in place of the
  flow and the MILP every horizon;
* ``astroplan-priority`` / ``astroplan-sequential``: astroplan's ``PriorityScheduler`` and
  ``SequentialScheduler`` per site and telescope, merged (:mod:`.astroplan_baseline`).

All four are scored by :func:`survey_metrics` against the same per-horizon visibility (TAR's
denominator) and audited by the same :func:`find_violations` (every constraint at every instant
of every observation, from the sky, not from the planning mask). astroplan is slow (minutes for one
site x 200 fields and one night on this machine), so the inputs are kept small.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.config import RunConfig
from ..core.model import Visibility
from ..core.sky.visibility import compute_visibility
from ..core.survey.audit import AuditSky, find_violations
from ..core.survey.ledger import Ledger, ObservationTable
from ..core.survey.metrics import SurveyMetrics, good_observations, survey_metrics
from ..core.survey.summary import markdown_table
from .astroplan_baseline import dark_runs, schedule_site
from .runner import RunSpec, run_offline
from .tables import num, pct

# The pipeline's schedulers are the shipped config with these overrides.
PIPELINES = {"ours": (), "ours-no-airmass": ("milp.w_airmass=0",),
             "greedy": ("milp.solver=greedy",)}
SCHEDULERS = (*PIPELINES, "astroplan-priority", "astroplan-sequential")
# Dates of the 2026-03 lunation (the moon's illuminated fraction from our ephemeris: 1 % on
# 2026-03-20, 100 % on 2026-04-02); horizons start at 12:00 UTC as in config/scheduler.yaml.
DATES = {"new": "2026-03-19T12:00:00Z", "full": "2026-04-01T12:00:00Z"}
FAST = (*PIPELINES, "astroplan-priority")
# astroplan's SequentialScheduler evaluates every constraint of every remaining block at every
# step (several CPU minutes for one site x 50 fields here), so it runs on 50 fields only.
INPUTS = ((1, 200, "new", FAST), (2, 200, "new", FAST), (1, 200, "full", FAST),
          (2, 200, "full", FAST), (1, 50, "new", SCHEDULERS))
QUICK_INPUTS = ((1, 50, "new", FAST),)


@dataclass(frozen=True)
class Score:
    """One scheduler's metrics on one input, and what it cost."""

    scheduler: str
    inputs: str
    metrics: SurveyMetrics
    violations: list[str]  # the audit's description of each offender
    wall_s: float
    fields_observed: int  # distinct fields with a good observation


def input_spec(sites: int, fields: int, moon: str, days: int = 1) -> RunSpec:
    return RunSpec(f"{sites}x{fields}-{moon}", f"{sites} x {fields}, {moon} moon",
                   (f"inputs.site_set=n{sites}", f"inputs.fields={fields}",
                    f"horizon.start={DATES[moon]}"), days)


def visibilities(config: RunConfig, days: int) -> list[Visibility]:
    sites, fields = config.sites(), config.fields()
    return [compute_visibility(sites, fields, config.horizon_at(d), config.visibility)
            for d in range(days)]


def score_table(name: str, spec: RunSpec, config: RunConfig, table: ObservationTable,
                vis: Sequence[Visibility], wall_s: float) -> Score:
    sites, fields = config.sites(), config.fields()
    sky = AuditSky(sites, fields, config.visibility)
    metrics = survey_metrics(table, fields.ids, vis, {s.name: s.n_telescopes for s in sites},
                             sky=sky)
    observed = np.unique(good_observations(table).field_id).size
    return Score(name, spec.key, metrics, find_violations(table, vis, sky).describe(table),
                 wall_s, int(observed))


def run_pipeline(name: str, spec: RunSpec, folder: Path, base: Path | None,
                 extra: Sequence[str]) -> Score:
    result = run_offline(spec, folder / spec.key / name, base=base,
                         extra=(*extra, *PIPELINES[name]))
    with Ledger(result.folder / "ledger.sqlite", read_only=True) as ledger:
        table = ledger.observations()
    return score_table(name, spec, result.config, table,
                       visibilities(result.config, spec.days), result.wall_s)


def run_astroplan(name: str, spec: RunSpec, base: Path | None, extra: Sequence[str]) -> Score:
    kind = name.removeprefix("astroplan-")
    config = spec.config(base, extra)
    sites, fields = config.sites(), config.fields()
    started = time.perf_counter()
    vis = visibilities(config, spec.days)
    records = []
    for v in vis:
        for s, site in enumerate(sites):
            for night in dark_runs(v.telescope_time[s], v.horizon):
                records += schedule_site(kind, site, fields, night, config).records
    return score_table(name, spec, config, ObservationTable.from_records(records), vis,
                       time.perf_counter() - started)


def run_baselines(folder: Path, *, quick: bool, base: Path | None, extra: Sequence[str],
                  schedulers: Sequence[str] | None = None,
                  on_run: Callable[[str], None] | None = None) -> list[Score]:
    scores = []
    for sites, fields, moon, names in QUICK_INPUTS if quick else INPUTS:
        spec = input_spec(sites, fields, moon)
        for name in schedulers or names:
            if name.startswith("astroplan-"):
                scores.append(run_astroplan(name, spec, base, extra))
            else:
                scores.append(run_pipeline(name, spec, folder, base, extra))
            if on_run is not None:
                on_run(f"{spec.key} {name}")
    return scores


def score_rows(scores: Sequence[Score]) -> list[dict[str, str]]:
    return [{"inputs": s.inputs, "scheduler": s.scheduler, "TAR": pct(100.0 * m.tar),
             "UNO": num(m.uno), "UC (min)": num(m.uc_min), "UC intervals": str(m.n_uc_intervals),
             "median airmass": num(m.airmass_median), "median m5": num(m.m5_median),
             "observations": str(m.n_observations),
             "fields observed": str(s.fields_observed),
             "violations": str(m.n_violations),
             "wall (s)": f"{s.wall_s:.1f}"}
            for s in scores for m in [s.metrics]]


def paragraph(scores: Sequence[Score]) -> str:
    """A paragraph per input naming the best scheduler on each metric, reasons left to fill."""
    out = []
    for key in dict.fromkeys(s.inputs for s in scores):
        mine = [s for s in scores if s.inputs == key]

        def best(metric: Callable[[SurveyMetrics], float], low: bool,
                 mine: list[Score] = mine) -> str:
            values = [(metric(s.metrics), s.scheduler) for s in mine
                      if np.isfinite(metric(s.metrics))]
            if not values:
                return "n/a"
            value, who = (min if low else max)(values)
            return f"{who} ({value:.2f})"

        out.append(
            f"On {key}: the highest TAR is {best(lambda m: 100 * m.tar, False)} %, the lowest "
            f"UNO {best(lambda m: m.uno, True)}, the lowest UC "
            f"{best(lambda m: m.uc_min, True)} min, the lowest median airmass "
            f"{best(lambda m: m.airmass_median, True)} and the deepest median m5 "
            f"{best(lambda m: m.m5_median, False)}. [Why: TODO -- read 'fields observed' and "
            f"'observations' beside TAR: a scheduler can buy TAR by staying on few fields.]")
    return "\n\n".join(out) + "\n"


def baselines_markdown(scores: Sequence[Score]) -> str:
    return markdown_table(score_rows(scores)) + "\n" + paragraph(scores)
