"""One configuration of an experiment, run offline into its own run folder.

The folder is what ``tasched-simulate`` leaves (``config.json``, ``ledger.sqlite``,
``summary.json``/``summary.md``, ``plan_statistics.json``), so ``tasched-report`` and every
other reader of run folders work on it unchanged. Horizons need not be consecutive: the
``year`` experiment samples one day a week (``day_step`` 7), each horizon still one 24 h plan.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.config import RunConfig, load_run_config
from ..core.errors import InputError
from ..core.inputs.plan_io import stats_dict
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
                extra: Sequence[str] = (), on_horizon: Progress | None = None) -> RunResult:
    """Simulate ``spec`` into ``folder`` (which must not hold a ledger yet).

    Which planner runs is the config's (``milp.solver=greedy`` in ``extra`` for the greedy one).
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
    with Ledger(folder / "ledger.sqlite") as ledger:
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


def finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None
