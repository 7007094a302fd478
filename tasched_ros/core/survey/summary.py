"""The run summary that tasched-simulate and tasched-night both leave: summary.json, summary.md.

One entry per horizon, built by :func:`horizon_summary` from the ledger after the horizon's
feedback (the offline simulator and the global scheduler node call it alike), so the two run
folders can be compared entry by entry. JSON has no NaN: undefined metrics (UC below two
intervals, TAR of a site with no time) are written as ``null`` and read back as NaN.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from ..inputs.plan_io import stats_dict
from ..model import GlobalPlan, Horizon, Outcome
from .feedback import WeightUpdate
from .ledger import Ledger
from .metrics import SurveyMetrics

SUMMARY_JSON = "summary.json"
SUMMARY_MD = "summary.md"

LEGEND = {
    "Airmass ... Violations": "the paper's metrics (section 5.2; docs/metrics.md) of every "
                              "horizon so far, from good observations only",
    "UC": "std (min) of the intervals from an observation's start back to the end of the same "
          "field's previous one, pooled over fields; n/a below two intervals",
    "UC intervals": "how many intervals UC rests on",
    "UC field means": "std (min) over fields of each field's mean interval",
    "Observations": "good observations (COMPLETED with quality_ok)",
    "Poor": "COMPLETED observations without quality_ok, left out of every metric",
    "missed": "this horizon's planned blocks without a COMPLETED observation / planned blocks",
    "completed/failed/aborted/skipped": "this horizon's observation reports by outcome",
    "plan": "how the horizon's global plan was solved, and its optimality gap",
}


def horizon_summary(ledger: Ledger, day: int, horizon: Horizon, plan: GlobalPlan,
                    metrics: SurveyMetrics, feedback: WeightUpdate) -> dict[str, Any]:
    """One horizon's entry (``day`` counts from 0), once its results and feedback are in.

    ``plan`` is the horizon's last plan: a replan covers only the rest of ``horizon``.
    """
    h = horizon
    rows = ledger.observations(since=h.start, until=h.end)
    outcomes = Counter(int(o) for o in rows.outcome)
    return {
        "day": day + 1,
        "plan_id": plan.plan_id,
        "horizon_start": h.start,
        "metrics": asdict(metrics),
        "plan_statistics": stats_dict(plan.stats),
        "results": {"observations": len(rows),
                    **{o.name.lower(): outcomes.get(int(o), 0) for o in Outcome}},
        "blocks": {"planned": len(plan.blocks),
                   "missed": len(ledger.missed_blocks(plan.plan_id))},
        "feedback": {"good": feedback.n_good, "poor": feedback.n_poor,
                     "missed": feedback.n_missed, "applied": feedback.applied},
    }


def metrics_of(entry: dict[str, Any]) -> SurveyMetrics:
    """The :class:`SurveyMetrics` of an entry read back from JSON (``null`` -> NaN)."""
    data = entry["metrics"]
    nan = float("nan")
    values = {f.name: nan if data[f.name] is None else data[f.name]
              for f in fields(SurveyMetrics)}
    values["tar_by_site"] = {s: nan if v is None else v for s, v in data["tar_by_site"].items()}
    return SurveyMetrics(**values)


def table_rows(entries: Sequence[dict[str, Any]]) -> list[dict[str, str]]:
    """One row per horizon: the paper's columns, then what the horizon did."""
    out = []
    for entry in entries:
        counts, stats = entry["results"], entry["plan_statistics"]
        out.append({"day": str(entry["day"]), **metrics_of(entry).as_row(),
                    "missed": f"{entry['blocks']['missed']}/{entry['blocks']['planned']}",
                    "completed/failed/aborted/skipped": "/".join(
                        str(counts[k]) for k in ("completed", "failed", "aborted", "skipped")),
                    "plan": f"{stats['status']} gap {stats['gap']:.1e}"})
    return out


def markdown_table(rows: Sequence[dict[str, str]]) -> str:
    """A markdown table with aligned columns: the paper's tables read the same way."""
    if not rows:
        return ""
    keys = list(rows[0])
    widths = [max(len(k), *(len(r[k]) for r in rows)) for k in keys]

    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True)) + " |"

    rule = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(keys), rule, *(line([r[k] for k in keys]) for r in rows)]) + "\n"


def legend_text() -> str:
    return "\n".join(f"* {name}: {text}" for name, text in LEGEND.items()) + "\n"


def no_nan(value: Any) -> Any:
    """``value`` with every non-finite float (in nested dicts and lists) as None, for JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: no_nan(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [no_nan(v) for v in value]
    return value


def write_summary(folder: Path, entries: Sequence[dict[str, Any]]) -> list[dict[str, str]]:
    """Write ``summary.json`` and ``summary.md`` into ``folder``; returns the table rows."""
    folder.mkdir(parents=True, exist_ok=True)
    doc = json.dumps({"days": no_nan(list(entries))}, indent=1, allow_nan=False)
    (folder / SUMMARY_JSON).write_text(doc)
    rows = table_rows(entries)
    (folder / SUMMARY_MD).write_text(
        f"# Run {folder.name}\n\n{markdown_table(rows)}\n{legend_text()}")
    return rows


def read_summary(folder: Path) -> list[dict[str, Any]]:
    """The entries of ``folder/summary.json`` (none if the file is missing)."""
    path = folder / SUMMARY_JSON
    return json.loads(path.read_text())["days"] if path.exists() else []
