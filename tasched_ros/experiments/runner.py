"""One configuration of an experiment, run offline into its own run folder.

The folder is what ``tasched-simulate`` leaves (``config.json``, ``ledger.sqlite``,
``summary.json``/``summary.md``, ``plan_statistics.json``), so ``tasched-report`` and every
other reader of run folders work on it unchanged. Horizons need not be consecutive: the
``year`` experiment samples one day a week (``day_step`` 7), each horizon still one 24 h plan.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.config import RunConfig, load_run_config
from ..core.errors import InputError
from ..core.inputs.plan_io import stats_dict
from ..core.model import SolveStatus
from ..core.planning import global_plan, greedy
from ..core.planning.milp import MilpModel
from ..core.planning.solvers import SolveResult
from ..core.sim.simulator import Simulator
from ..core.survey.ledger import Ledger
from ..core.survey.metrics import SurveyMetrics
from ..core.survey.summary import write_summary


@dataclass(frozen=True)
class RunSpec:
    """One configuration: ``--set`` overrides on the base config, and which horizons to run."""

    key: str
    label: str
    overrides: tuple[str, ...]
    days: int
    day_step: int = 1

    def config(self, base: Path | None, extra: Sequence[str] = ()) -> RunConfig:
        return load_run_config(base, [*self.overrides, *extra,
                                      f"simulation.days={self.days * self.day_step}"])


@dataclass
class RunResult:
    """Cumulative metrics after each horizon of one run, and where the time went."""

    spec: RunSpec
    folder: Path
    config: RunConfig
    metrics: list[SurveyMetrics] = field(default_factory=list)
    timings_s: list[dict[str, float]] = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def final(self) -> SurveyMetrics:
        return self.metrics[-1]


Progress = Callable[[], None]


def run_offline(spec: RunSpec, folder: Path, *, base: Path | None = None,
                extra: Sequence[str] = (), on_horizon: Progress | None = None,
                planner: str = "milp") -> RunResult:
    """Simulate ``spec`` into ``folder`` (which must not hold a ledger yet).

    ``planner`` is ``milp`` (the project's global scheduler) or ``greedy`` (its greedy
    fallback plan for every horizon: :func:`greedy_planning`).
    """
    config = spec.config(base, extra)
    folder.mkdir(parents=True, exist_ok=True)
    if (folder / "ledger.sqlite").exists():
        raise InputError("holds the ledger of an earlier run; choose another --out",
                         source=str(folder), value=str(folder / "ledger.sqlite"))
    (folder / "config.json").write_text(json.dumps(config.to_dict(), indent=1))
    result = RunResult(spec, folder, config)
    entries, stats = [], []
    started = time.perf_counter()
    with Ledger(folder / "ledger.sqlite") as ledger, planning(planner):
        sim = Simulator(config, ledger)
        for n in range(spec.days):
            outcome = sim.run_horizon(n * spec.day_step)
            plan = outcome.planned.plan
            entries.append(outcome.summary)
            stats.append(stats_dict(plan.stats))
            write_summary(folder, entries)
            (folder / "plan_statistics.json").write_text(json.dumps(stats, indent=1))
            result.metrics.append(outcome.metrics)
            result.timings_s.append({"visibility": plan.stats.visibility_s,
                                     "build": plan.stats.build_s, "solve": plan.stats.solve_s,
                                     **outcome.timings_s})
            if on_horizon is not None:
                on_horizon()
    result.wall_s = time.perf_counter() - started
    return result


def greedy_solve(model: MilpModel, config: object) -> SolveResult:
    """The greedy fallback plan (:func:`greedy.plan`) as the horizon's answer, no MILP."""
    y = greedy.plan(model)
    objective = model.objective(y)
    return SolveResult(y, objective, objective, SolveStatus.GREEDY_FALLBACK, "greedy",
                       "greedy baseline: best coefficient first, no MILP")


@contextmanager
def planning(planner: str) -> Iterator[None]:
    """``milp``: nothing changes; ``greedy``: the global level's solve is the greedy plan.

    The core has no solver hook, so the baseline swaps the one name ``plan_horizon`` calls,
    restored on exit. Visibility, scoring, dispatch, execution and metrics are untouched.
    """
    if planner == "milp":
        yield
        return
    if planner != "greedy":
        raise InputError("unknown planner; known: milp, greedy", source="planner", value=planner)
    original = global_plan.solve
    global_plan.solve = greedy_solve
    try:
        yield
    finally:
        global_plan.solve = original


def finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None
