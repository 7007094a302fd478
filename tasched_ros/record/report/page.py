"""The report's ``index.html``: tables and figures in one page that needs nothing but its folder.

No script, font, stylesheet or image is fetched from anywhere: the style is inline and the
images are files beside the page. Every number cell carries its exact value in ``data-value``
(``repr`` of the float or int), so that a program -- the tests -- reads the page back without
parsing the rounded text.
"""

from __future__ import annotations

import html
import math
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

from ...core.model import Outcome
from ...core.survey.metrics import good_observations
from .daily import DayRow, outcome_counts
from .figures import FigureFile, utc_day
from .rundata import RunData

STYLE = """
body { font-family: sans-serif; margin: 2em auto; max-width: 1450px; color: #222; }
h1 { font-size: 1.6em; } h2 { margin-top: 1.8em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.92em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; }
th { background: #eef2f7; } td.text { text-align: left; }
figure { margin: 1.2em 0; } figcaption { color: #555; font-size: 0.9em; }
img { max-width: 100%; height: auto; border: 1px solid #ddd; }
p.note { color: #555; font-size: 0.9em; }
"""


@dataclass(frozen=True)
class Cell:
    """One table cell: what it shows and, for numbers, the exact value behind it."""

    text: str
    value: float | int | None = None

    def html(self, header: bool = False) -> str:
        tag = "th" if header else "td"
        if self.value is None:
            return f'<{tag} class="text">{html.escape(self.text)}</{tag}>'
        return f'<{tag} data-value="{self.value!r}">{html.escape(self.text)}</{tag}>'


def num(value: float, digits: int = 2, scale: float = 1.0, suffix: str = "") -> Cell:
    value = float(value)
    text = f"{value * scale:.{digits}f}{suffix}" if math.isfinite(value) else "n/a"
    return Cell(text, value)


def count(value: int) -> Cell:
    return Cell(str(int(value)), int(value))


def text(value: str) -> Cell:
    return Cell(value)


def table(table_id: str, header: Sequence[str], rows: Sequence[Sequence[Cell]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "\n".join("<tr>" + "".join(c.html() for c in r) + "</tr>" for r in rows)
    return f'<table id="{table_id}">\n<tr>{head}</tr>\n{body}\n</table>'


METRIC_HEADER = (
    "day",
    "UNO",
    "UCOT (min)",
    "UC (min)",
    "UC intervals",
    "TAR",
    "airmass median",
    "airmass std",
    "m5 median (mag)",
    "m5 std (mag)",
    "good observations",
    "poor quality",
    "violations",
    *(o.name.lower() for o in Outcome),
)


def metric_rows(rows: Sequence[DayRow]) -> list[list[Cell]]:
    out = []
    for r in rows:
        m = r.metrics
        out.append(
            [
                count(r.day),
                num(m.uno),
                num(m.ucot_min),
                num(m.uc_min),
                count(m.n_uc_intervals),
                num(m.tar, scale=100.0, suffix="%"),
                num(m.airmass_median),
                num(m.airmass_std),
                num(m.m5_median),
                num(m.m5_std),
                count(m.n_observations),
                count(m.n_poor),
                count(m.n_violations),
                *(count(r.outcomes[o.name]) for o in Outcome),
            ]
        )
    return out


SITE_HEADER = (
    "site",
    "telescopes",
    "longitude (deg)",
    "latitude (deg)",
    "good observations",
    "TAR over the run",
)


def site_rows(run: RunData, rows: Sequence[DayRow]) -> list[list[Cell]]:
    """Per site, from the last day's (cumulative) metrics: what each site contributed."""
    tar = rows[-1].metrics.tar_by_site if rows else {}
    good = good_observations(run.table)
    return [
        [
            text(s.name),
            count(s.n_telescopes),
            num(s.lon_deg, 1),
            num(s.lat_deg, 1),
            count(int((good.site == s.name).sum())),
            num(tar.get(s.name, float("nan")), scale=100.0, suffix="%"),
        ]
        for s in run.sites
    ]


def telescope_rows(run: RunData) -> list[list[Cell]]:
    t = run.table
    out = []
    for s in run.sites:
        for tel in s.telescopes:
            mine = (t.site == s.name) & (t.telescope == tel.name)
            counts = outcome_counts(t.outcome[mine])
            done = mine & (t.outcome == Outcome.COMPLETED)
            hours = float((t.end[done] - t.start[done]).sum()) / 3600.0
            out.append(
                [
                    text(s.name),
                    text(tel.name),
                    *(count(counts[o.name]) for o in Outcome),
                    num(hours),
                ]
            )
    return out


REASON_HEADER = ("outcome", "reason", "reports")


def reason_rows(run: RunData) -> list[list[Cell]]:
    """Every report that was not a plain success, grouped by outcome and reason, most first."""
    t = run.table
    poor = (t.outcome == Outcome.COMPLETED) & ~t.quality_ok
    keep = (t.outcome != Outcome.COMPLETED) | poor
    kinds = Counter(
        ("COMPLETED, poor quality" if p else Outcome(int(o)).name, r or "(no reason given)")
        for o, r, p in zip(t.outcome[keep], run.reason[keep], poor[keep], strict=True)
    )
    return [
        [text(kind), text(reason), count(n)]
        for (kind, reason), n in sorted(kinds.items(), key=lambda kv: (-kv[1], kv[0]))
    ]


def plan_rows(run: RunData) -> list[list[Cell]]:
    out = []
    for p in run.plans:
        s = p.stats
        out.append(
            [
                text(p.plan_id),
                text(utc_day(p.horizon.start)),
                text(s.solver),
                text(s.status.name),
                count(s.n_candidates),
                count(s.n_variables),
                count(s.n_constraints),
                count(s.n_assigned),
                num(s.objective, 3),
                num(s.gap, 2, scale=100.0, suffix="%"),
                num(s.visibility_s),
                num(s.build_s),
                num(s.solve_s),
                text(s.detail),
            ]
        )
    return out


PLAN_HEADER = (
    "plan",
    "horizon start",
    "solver",
    "status",
    "candidates",
    "variables",
    "constraints",
    "blocks assigned",
    "objective",
    "gap",
    "visibility (s)",
    "build (s)",
    "solve (s)",
    "detail",
)
TELESCOPE_HEADER = (
    "site",
    "telescope",
    *(o.name.lower() for o in Outcome),
    "hours exposed (completed)",
)


def figure_html(f: FigureFile) -> str:
    return (
        f'<figure><img src="{html.escape(f.name)}" width="{f.width_px}" '
        f'height="{f.height_px}" alt="{html.escape(f.title)}">'
        f"<figcaption>{html.escape(f.caption)}</figcaption></figure>"
    )


def render(run: RunData, rows: Sequence[DayRow], figures: dict[str, list[FigureFile]]) -> str:
    n_tel = sum(s.n_telescopes for s in run.sites)
    first = run.days[0].horizon
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>tasched report: {html.escape(run.folder.name)}</title>",
        f"<style>{STYLE}</style></head><body>",
        f"<h1>Run {html.escape(run.folder.name)}</h1>",
        f"<p>{len(run.sites)} sites, {n_tel} telescopes, {len(run.fields)} fields, "
        f"{len(run.days)} horizon(s) of {first.duration_s / 3600:g} h from "
        f"{utc_day(first.start)}; observations read from the {run.source}; "
        f"report made {utc_day(time.time())}.</p>",
        *(f'<p class="note" id="note-{k}">{html.escape(n)}</p>' for k, n in enumerate(run.notes)),
        "<h2>Metrics per day</h2>",
        '<p class="note">Cumulative up to the end of each day, as in the paper\'s Table 2: '
        "UNO and UCOT over every survey field (never observed counts 0), UC over the "
        "end-to-start intervals between visits of a field, TAR against the telescope time in "
        "which some field was observable. Outcome counts are that day's alone.</p>",
        table("metrics", METRIC_HEADER, metric_rows(rows)),
        *map(figure_html, figures["metrics"]),
        "<h2>The night, telescope by telescope</h2>",
        *map(figure_html, figures["timeline"]),
        table("telescopes", TELESCOPE_HEADER, telescope_rows(run)),
        "<p>Why tasks did not simply complete, over the whole run:</p>",
        table("reasons", REASON_HEADER, reason_rows(run)),
        "<h2>The sky</h2>",
        *map(figure_html, figures["sky"]),
        "<h2>Airmass and depth</h2>",
        *map(figure_html, figures["histograms"]),
        "<h2>The sites</h2>",
        *map(figure_html, figures["sites"]),
        table("sites", SITE_HEADER, site_rows(run, rows)),
        "<h2>The global plans</h2>",
        table("plans", PLAN_HEADER, plan_rows(run)),
        *map(figure_html, figures["plans"]),
        "</body></html>",
    ]
    return "\n".join(parts) + "\n"
