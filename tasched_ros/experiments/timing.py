"""Figure 8: preprocessing (visibility) vs global scheduling (MILP build + solve) time.

One 24 h plan per size with an empty history, as the paper times one long-term scheduling
process. Preprocessing = ephemeris and visibility (``PlanStatistics.visibility_s``);
scheduling = model build + solve (``build_s + solve_s``). A warm-up plan first loads astropy,
the IERS table and the solver so the first size does not pay for them. The peak RSS column is
the process's high-water mark so far (``ru_maxrss``), i.e. an upper bound for that size.
Sizes up to 20 x 1000 are planned :data:`REPEATS` times and the fastest is kept: on a shared
machine the other processes only ever add time.
"""

from __future__ import annotations

import resource
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..core.config import RunConfig, load_run_config
from ..core.model import FieldHistory
from .tables import num, paper_tables

PAPER_SIZES = tuple((10, f) for f in (50, 100, 200, 500, 1000)) + tuple(
    (s, 1000) for s in (1, 2, 5, 10, 20))
LARGER_SIZES = ((20, 5000), (20, 10000))
QUICK_SIZES = ((1, 50), (2, 50))
REPEATS = 3


@dataclass(frozen=True)
class Timing:
    sites: int
    fields: int
    visibility_s: float
    build_s: float
    solve_s: float
    wall_s: float
    n_candidates: int
    status: str
    peak_rss_mib: float

    @property
    def scheduling_s(self) -> float:
        return self.build_s + self.solve_s


def sizes(quick: bool) -> tuple[tuple[int, int], ...]:
    return QUICK_SIZES if quick else PAPER_SIZES + LARGER_SIZES


def time_plan(config: RunConfig) -> Timing:
    sites, fields = config.sites(), config.fields()
    planner = config.planner(sites, fields)
    started = time.perf_counter()
    planned = planner.plan(config.horizon_at(0), FieldHistory.empty(fields.ids), plan_id="timing")
    wall = time.perf_counter() - started
    s = planned.plan.stats
    return Timing(len(sites), len(fields), s.visibility_s, s.build_s, s.solve_s, wall,
                  s.n_candidates, s.status.name,
                  resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)


def run_timing(quick: bool, base: Path | None, extra: Sequence[str],
               on_size: Callable[[], None] | None = None) -> list[Timing]:
    def config(s: int, f: int) -> RunConfig:
        return load_run_config(base, [*extra, f"inputs.site_set=n{s}", f"inputs.fields={f}"])

    time_plan(config(1, 50))  # warm-up: imports, IERS table, solver start-up
    out = []
    for s, f in sizes(quick):
        runs = [time_plan(config(s, f)) for _ in range(REPEATS if s * f <= 20_000 else 1)]
        out.append(min(runs, key=lambda t: t.visibility_s + t.scheduling_s))
        if on_size is not None:
            on_size()
    return out


def timing_rows(timings: Sequence[Timing]) -> list[dict[str, str]]:
    bounds = paper_tables()["timing"]["bounds_s"]
    share = paper_tables()["timing"]["preprocessing_share"]
    rows = []
    for t in timings:
        key = f"{t.sites}x{t.fields}"
        total = t.visibility_s + t.scheduling_s
        paper = []
        if key in bounds:
            paper.append(f"decision < {bounds[key]:.0f} s")
        if key in share:
            paper.append(f"preprocessing ~{100 * share[key]:.0f} %")
        rows.append({"sites x fields": key, "preprocessing (s)": num(t.visibility_s, 3),
                     "scheduling (s)": num(t.scheduling_s, 3), "total (s)": num(total, 3),
                     "preprocessing share": f"{100 * t.visibility_s / total:.0f} %"
                     if total > 0 else "n/a",
                     "candidates": str(t.n_candidates), "status": t.status,
                     "peak RSS so far (MiB)": f"{t.peak_rss_mib:.0f}",
                     "paper (section 5.3)": "; ".join(paper) or "figure 8 only (no values)"})
    return rows
