"""The paper's metrics after each day of a run, and what each day's telescopes did.

The metrics are cumulative over the days so far (the survey as it stood at the end of day k),
computed by the core's :func:`survey_metrics` on the observations up to that day's end and the
visibilities of the days so far -- the numbers ``tasched-simulate`` prints after each horizon.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from ...core.model import Outcome
from ...core.survey.audit import AuditSky
from ...core.survey.metrics import SurveyMetrics, survey_metrics
from .rundata import RunData


@dataclass(frozen=True)
class DayRow:
    day: int  # 1-based, as tables print it
    metrics: SurveyMetrics  # cumulative up to the end of this day
    outcomes: dict[str, int]  # this day's results by outcome name


def outcome_counts(outcomes) -> dict[str, int]:
    counts = Counter(int(o) for o in outcomes)
    return {o.name: counts.get(int(o), 0) for o in Outcome}


def day_rows(run: RunData) -> list[DayRow]:
    rows = []
    table = run.table
    sky = AuditSky(run.sites, run.fields, run.config.visibility)
    for k, day in enumerate(run.days):
        # the survey's metrics: a target's observations (field id < 0) are no survey coverage
        done_by = table.select((table.start < day.horizon.end) & (table.field_id >= 0))
        metrics = survey_metrics(
            done_by,
            run.fields.ids,
            [d.visibility for d in run.days[: k + 1]],
            run.n_telescopes,
            sky=sky,
        )
        today = (table.start >= day.horizon.start) & (table.start < day.horizon.end)
        rows.append(DayRow(day.index + 1, metrics, outcome_counts(table.outcome[today])))
    return rows
