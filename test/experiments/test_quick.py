"""tasched-experiment --quick end to end: the table holds the paper's numbers and ours, and
ours are the metrics recomputed from each run's ledger."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tasched_ros.core.survey.audit import AuditSky
from tasched_ros.core.survey.metrics import survey_metrics
from tasched_ros.experiments import catalog, timing
from tasched_ros.experiments.cli import main
from tasched_ros.experiments.tables import paper_tables
from tasched_ros.record.report.rundata import from_ledger


@pytest.fixture(scope="module")
def table2(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("exp") / "table2"
    assert main(["table2", "--quick", "--quiet", "--no-figures", "--out", str(out)]) == 0
    return out


def recomputed(folder: Path, n_days: int):
    """Survey metrics after the first ``n_days`` horizons, from the ledger and config alone."""
    run = from_ledger(folder)
    days = run.days[:n_days]
    table = run.table.select(run.table.start < days[-1].horizon.end)
    return survey_metrics(table, run.fields.ids, [d.visibility for d in days], run.n_telescopes,
                          sky=AuditSky(run.sites, run.fields, run.config.visibility))


def test_quick_table2_writes_every_artifact(table2: Path) -> None:
    for name in ("README.md", "table.md", "results.json", "environment.json"):
        assert (table2 / name).is_file(), name
    env = json.loads((table2 / "environment.json").read_text())
    assert env["cpu_count"] >= 1 and env["packages"]["numpy"] == np.__version__
    results = json.loads((table2 / "results.json").read_text())
    keys = [r["key"] for r in results["runs"]]
    assert keys == [spec.key for spec in catalog.table2(quick=True).runs] == ["1x50", "2x50"]
    for key in keys:
        config = json.loads((table2 / "runs" / key / "config.json").read_text())
        assert config["inputs"]["site_set"] == f"n{key.split('x')[0]}"
        assert config["inputs"]["fields"] == key.split("x")[1]


def test_quick_table2_cells_are_ours_beside_the_papers(table2: Path) -> None:
    results = json.loads((table2 / "results.json").read_text())
    text = (table2 / "table.md").read_text()
    paper = paper_tables()["table2"]["rows"]
    for run in results["runs"]:
        assert run["paper"] == paper[run["key"]]
        for day, ours in enumerate(run["ours"]):
            cell = f"{ours['uno']:.2f} / {paper[run['key']]['UNO'][day]:.2f}"
            tar = f"{100 * ours['tar']:.2f}% / {paper[run['key']]['TAR'][day]:.2f}%"
            row = next(line for line in text.splitlines()
                       if line.startswith(f"| {run['key']} ") and f"| {day + 1}   |" in line)
            assert cell in row and tar in row, row


def test_quick_table2_metrics_equal_the_ledger_recomputed(table2: Path) -> None:
    results = json.loads((table2 / "results.json").read_text())
    for run in results["runs"]:
        for day, ours in enumerate(run["ours"]):
            again = recomputed(table2 / "runs" / run["key"], day + 1)
            assert again.n_observations == ours["n_observations"] > 0
            assert again.n_violations == ours["n_violations"] == 0
            assert again.n_uc_intervals == ours["n_uc_intervals"]
            for name in ("uno", "ucot_min", "tar", "airmass_median", "m5_median"):
                assert getattr(again, name) == pytest.approx(ours[name], rel=1e-12), name
            uc = ours["uc_min"]
            assert (np.isnan(again.uc_min) if uc is None
                    else again.uc_min == pytest.approx(uc, rel=1e-12))


def test_quick_year_samples_one_horizon_a_week(tmp_path: Path) -> None:
    out = tmp_path / "year"
    assert main(["year", "--quick", "--quiet", "--no-figures", "--out", str(out)]) == 0
    run = from_ledger(out / "runs" / "5x100")
    starts = [d.horizon.start for d in run.days]
    assert np.diff(starts).tolist() == [7 * 86400.0] * (catalog.QUICK_DAYS - 1)
    results = json.loads((out / "results.json").read_text())
    assert results["runs"][0]["paper"] is None  # figure 7 prints no numbers
    assert "day of run" in (out / "table.md").read_text()


def test_ros_mode_refuses_what_has_no_graph_run_by_name(capsys: pytest.CaptureFixture[str],
                                                        tmp_path: Path) -> None:
    for args, named in ((["year", "--quick", "--ros"], "'year'"),
                        (["all", "--quick", "--ros"], "'timing'"),
                        (["table2", "--quick", "--ros", "--speed", "nan"], "--speed")):
        assert main([*args, "--out", str(tmp_path / "x")]) == 2
        assert named in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_bad_override_is_refused_before_any_run(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["table3", "--quick", "--out", str(tmp_path / "x"),
                 "--set", "visibility.min_altitude_deg=100"]) == 2
    assert "min_altitude_deg" in capsys.readouterr().err


def test_quick_timing_splits_preprocessing_from_scheduling(tmp_path: Path) -> None:
    out = tmp_path / "timing"
    assert main(["timing", "--quick", "--quiet", "--out", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())
    sizes = [(t["sites"], t["fields"]) for t in results["timings"]]
    assert sizes == list(timing.QUICK_SIZES)
    for t in results["timings"]:
        assert t["visibility_s"] > 0 and t["build_s"] > 0 and t["solve_s"] >= 0
        assert t["wall_s"] >= t["visibility_s"] + t["build_s"] + t["solve_s"]
    text = (out / "table.md").read_text()
    for statement in paper_tables()["timing"]["statements"]:
        assert statement in text
