"""The paper's published values beside ours: markdown tables and a JSON of both.

``paper_tables.yaml`` holds the paper's Tables 2-6 as printed (UCOT and UC in minutes, TAR in
percent, airmass and m5 as [median, std]); every cell here reads ``ours / paper``, ours being
the cumulative metrics after the run's last horizon (Table 2: after each day).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from ..core.inputs import yaml_text
from ..core.survey.metrics import SurveyMetrics
from ..core.survey.summary import markdown_table, no_nan
from .runner import RunResult

PAPER_TABLES = Path(__file__).with_name("paper_tables.yaml")


@cache
def paper_tables() -> dict[str, Any]:
    return yaml_text.safe_load(PAPER_TABLES.read_text())


def num(value: float | None, digits: int = 2) -> str:
    return "n/a" if value is None or not np.isfinite(value) else f"{value:.{digits}f}"


def pct(value: float | None) -> str:
    return "n/a" if value is None or not np.isfinite(value) else f"{value:.2f}%"


def ours(m: SurveyMetrics) -> dict[str, float]:
    """Our metrics in the paper's units (TAR in percent)."""
    return {"UNO": m.uno, "UCOT": m.ucot_min, "UC": m.uc_min, "TAR": 100.0 * m.tar,
            "Airmass": m.airmass_median, "Airmass std": m.airmass_std,
            "m5": m.m5_median, "m5 std": m.m5_std}


def pair(mine: float, paper: float | None, *, percent: bool = False) -> str:
    fmt = pct if percent else num
    return f"{fmt(mine)} / {fmt(paper)}"


def spread(median: float, std: float) -> str:
    return f"{num(median)}, {num(std)}"


def table2_rows(results: Sequence[RunResult]) -> list[dict[str, str]]:
    """One row per size and day: ours / the paper's Table 2."""
    published = paper_tables()["table2"]["rows"]
    rows = []
    for result in results:
        paper = published.get(result.spec.key, {})
        for day, m in enumerate(result.metrics):
            at = {k: (v[day] if day < len(v) else None) for k, v in paper.items()}
            mine = ours(m)
            rows.append({
                "sites x fields": result.spec.key, "day": str(day + 1),
                "UNO": pair(mine["UNO"], at.get("UNO")),
                "UCOT (min)": pair(mine["UCOT"], at.get("UCOT")),
                "UC (min)": pair(mine["UC"], at.get("UC")),
                "UC intervals": str(m.n_uc_intervals),
                "TAR": pair(mine["TAR"], at.get("TAR"), percent=True),
                "airmass": spread(m.airmass_median, m.airmass_std),
                "m5": spread(m.m5_median, m.m5_std),
                "observations": str(m.n_observations), "violations": str(m.n_violations)})
    return rows


def scenario_rows(results: Sequence[RunResult], paper_key: str) -> list[dict[str, str]]:
    """Tables 3-6: one row per metric, one column per scenario (ours / paper)."""
    columns = paper_tables().get(paper_key, {}).get("columns", {})
    lines = ("Airmass", "Limiting Magnitude", "UNO", "UCOT (min)", "UC (min)",
             "UC intervals", "TAR", "observations", "violations")
    table = {line: {"metric": line} for line in lines}
    for result in results:
        m, key = result.final, result.spec.key
        p = columns.get(key, {})
        x, m5 = p.get("Airmass", [None, None]), p.get("m5", [None, None])
        table["Airmass"][key] = f"{spread(m.airmass_median, m.airmass_std)} / " + (
            spread(*x) if x[0] is not None else "n/a")
        table["Limiting Magnitude"][key] = f"{spread(m.m5_median, m.m5_std)} / " + (
            spread(*m5) if m5[0] is not None else "n/a")
        mine = ours(m)
        table["UNO"][key] = pair(mine["UNO"], p.get("UNO"))
        table["UCOT (min)"][key] = pair(mine["UCOT"], p.get("UCOT"))
        table["UC (min)"][key] = pair(mine["UC"], p.get("UC"))
        table["UC intervals"][key] = str(m.n_uc_intervals)
        table["TAR"][key] = pair(mine["TAR"], p.get("TAR"), percent=True)
        table["observations"][key] = str(m.n_observations)
        table["violations"][key] = str(m.n_violations)
    return [table[line] for line in lines]


def series_rows(results: Sequence[RunResult]) -> list[dict[str, str]]:
    """Per horizon, ours only (the year: the paper prints no numbers)."""
    rows = []
    for result in results:
        for n, m in enumerate(result.metrics):
            rows.append({"run": result.spec.key, "horizon": str(n + 1),
                         "day of run": str(n * result.spec.day_step + 1),
                         "UNO": num(m.uno), "UCOT (min)": num(m.ucot_min),
                         "UC (min)": num(m.uc_min), "UC intervals": str(m.n_uc_intervals),
                         "TAR": pct(100.0 * m.tar),
                         "airmass": spread(m.airmass_median, m.airmass_std),
                         "m5": spread(m.m5_median, m.m5_std),
                         "observations": str(m.n_observations),
                         "violations": str(m.n_violations)})
    return rows


def comparison_markdown(name: str, paper_key: str, results: Sequence[RunResult]) -> str:
    if name == "table2":
        return markdown_table(table2_rows(results))
    if "columns" in paper_tables().get(paper_key, {}):
        return markdown_table(scenario_rows(results, paper_key))
    return markdown_table(series_rows(results))


def results_json(results: Sequence[RunResult], paper_key: str) -> list[dict[str, Any]]:
    """Every run: its spec, our metrics after each horizon (NaN -> None), the paper's cell."""
    published = paper_tables().get(paper_key, {})
    cells = published.get("rows", published.get("columns", {}))
    return [{"key": r.spec.key, "label": r.spec.label, "overrides": list(r.spec.overrides),
             "horizons": r.spec.days, "day_step": r.spec.day_step, "folder": str(r.folder),
             "wall_s": r.wall_s, "timings_s": r.timings_s,
             "ours": [no_nan(asdict(m)) for m in r.metrics],
             "paper": cells.get(r.spec.key)} for r in results]

