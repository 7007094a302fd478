"""Baselines on the same inputs: the greedy planner (milp.solver=greedy) really replaces the
MILP, astroplan's schedules are merged into observations our metrics and our exact audit can
score."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tasched_ros.core.config import load_run_config
from tasched_ros.core.errors import InputError
from tasched_ros.core.sky.visibility import compute_visibility
from tasched_ros.core.survey.audit import AuditSky, find_violations
from tasched_ros.core.survey.ledger import ObservationTable
from tasched_ros.experiments import baselines
from tasched_ros.experiments.astroplan_baseline import dark_runs, schedule_site


def test_greedy_and_ours_score_the_same_inputs(tmp_path: Path) -> None:
    scores = baselines.run_baselines(tmp_path, quick=True, base=None, extra=(),
                                     schedulers=("ours", "greedy"))
    assert [s.scheduler for s in scores] == ["ours", "greedy"]
    key = scores[0].inputs
    stats = {name: json.loads((tmp_path / key / name / "plan_statistics.json").read_text())
             for name in ("ours", "greedy")}
    assert {s["solver"] for s in stats["greedy"]} == {"greedy"}
    assert "greedy" not in {s["solver"] for s in stats["ours"]}
    configs = {name: json.loads((tmp_path / key / name / "config.json").read_text())
               for name in ("ours", "greedy")}
    assert configs["greedy"]["milp"].pop("solver") == "greedy"
    configs["ours"]["milp"].pop("solver")
    assert configs["ours"] == configs["greedy"]  # exactly the same inputs, another solver
    for s in scores:
        assert s.metrics.n_observations > 0 and s.metrics.n_violations == 0
        assert s.violations == []
    # the MILP's plan is optimal for its objective, so greedy's is never better
    assert stats["ours"][0]["objective"] >= stats["greedy"][0]["objective"] - 1e-9


def test_astroplan_priority_schedule_is_feasible_and_scored() -> None:
    config = load_run_config(None, ["inputs.site_set=n1", "inputs.fields=50"])
    sites, fields = config.sites(), config.fields().subset(np.arange(12))
    horizon = config.horizon_at(0)
    vis = compute_visibility(sites, fields, horizon, config.visibility)
    nights = dark_runs(vis.telescope_time[0], horizon)
    assert len(nights) == 2 and nights[0][1] < nights[1][0]  # subaru: two part-nights
    span = max(nights, key=lambda n: n[1] - n[0])
    night = schedule_site("priority", sites[0], fields, span, config)
    table = ObservationTable.from_records(night.records)
    assert len(table) + night.n_unscheduled == len(fields)  # each field at most once a site
    assert len(set(table.field_id.tolist())) == len(table) > 0
    assert np.all(table.start >= span[0]) and np.all(table.end <= span[1] + 1e-6)
    cycle = config.quality.exposure_s + sites[0].telescopes[0].readout_s
    assert np.allclose(table.end - table.start, cycle)
    for telescope in set(table.telescope.tolist()):
        mine = np.sort(table.start[table.telescope == telescope])
        assert np.all(np.diff(mine) >= cycle - 1e-6)  # no overlap on one telescope
    assert np.all(np.isfinite(table.m5)) and np.all(table.airmass >= 1.0)
    audit = find_violations(table, [vis], AuditSky(sites, fields, config.visibility))
    assert audit.count == 0, audit.describe(table)


def test_astroplan_refuses_constraints_it_is_not_given() -> None:
    config = load_run_config(None, ["inputs.site_set=n1", "inputs.fields=50",
                                    "visibility.moon_up=up"])
    with pytest.raises(InputError, match="moon-phase window"):
        schedule_site("priority", config.sites()[0], config.fields(), (0.0, 1.0), config)
