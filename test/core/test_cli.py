"""The offline command-line tools: real runs on small inputs, and clear refusals."""

import json
import sqlite3
import statistics
from contextlib import closing
from pathlib import Path

import pytest

from tasched_ros.cli import plan, simulate
from tasched_ros.core.inputs.paths import config_dir
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.core.survey.metrics import good_observations
from tasched_ros.core.survey.summary import markdown_table, read_summary, table_rows

SMALL = ["--set", "inputs.site_set=n2", "--set", "inputs.fields=50"]


def test_plan_writes_json_csv_and_stats(tmp_path, capsys):
    assert plan.main([*SMALL, "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "plan.json").read_text())
    assert doc["statistics"]["status"] == "OPTIMAL" and doc["blocks"]
    rows = (tmp_path / "plan.csv").read_text().splitlines()
    assert rows[0].startswith("block_id,site,") and len(rows) == len(doc["blocks"]) + 1
    assert {b["site"] for b in doc["blocks"]} <= {"subaru", "tug"}
    assert "OPTIMAL" in capsys.readouterr().out


def test_simulate_prints_a_row_per_day_and_keeps_the_ledger(tmp_path, capsys):
    assert simulate.main([*SMALL, "--days", "2", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| day |" in out and "| 2   |" in out and "TAR" in out
    days = json.loads((tmp_path / "summary.json").read_text())["days"]
    assert [d["day"] for d in days] == [1, 2] and days[1]["metrics"]["n_violations"] == 0
    with Ledger(tmp_path / "ledger.sqlite", read_only=True) as ledger:
        good = good_observations(ledger.observations())
    assert len(good) == days[1]["metrics"]["n_observations"]
    # a second run into the same folder would mix two surveys in one ledger: refused
    assert simulate.main([*SMALL, "--out", str(tmp_path)]) == 2
    assert "holds the ledger of an earlier run" in capsys.readouterr().err


def sqlite_uc(path):
    """UC and its count from the ledger file with plain SQL and statistics, no project code."""
    with closing(sqlite3.connect(path)) as db:
        rows = db.execute('SELECT field_id, start, "end" FROM observations WHERE outcome = 0 '
                          'AND quality_ok ORDER BY field_id, start, "end"').fetchall()
    gaps = [(b[1] - a[2]) / 60.0 for a, b in zip(rows, rows[1:]) if a[0] == b[0]]
    return statistics.pstdev(gaps), len(gaps)


def sqlite_missed(path, plan_id):
    with closing(sqlite3.connect(path)) as db:
        return db.execute("SELECT count(*) FROM blocks b WHERE plan_id = ? AND NOT EXISTS ("
                          "SELECT 1 FROM observations o WHERE o.block_id = b.block_id "
                          "AND o.outcome = 0)", (plan_id,)).fetchone()[0]


def test_simulate_leaves_the_nights_summary_with_uc_and_missed_as_the_ledger_has_them(
        tmp_path, capsys):
    # weather closes the domes: many dropped tasks, few planned blocks left without a result
    assert simulate.main([*SMALL, "--days", "2", "--weather", "--no-report", "--out",
                          str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    days = json.loads((tmp_path / "summary.json").read_text(),
                      parse_constant=lambda c: pytest.fail(f"{c} in summary.json"))
    ledger = tmp_path / "ledger.sqlite"
    uc_min, n_intervals = sqlite_uc(ledger)
    last = days["days"][-1]["metrics"]
    assert last["uc_min"] == pytest.approx(uc_min) and last["n_uc_intervals"] == n_intervals
    assert last["n_poor"] > 0  # weather gives poor images, which count in no metric
    rows = table_rows(read_summary(tmp_path))
    for day, row in zip(days["days"], rows, strict=True):
        missed = sqlite_missed(ledger, day["plan_id"])
        assert day["blocks"]["missed"] == missed
        assert row["missed"] == f"{missed}/{day['blocks']['planned']}"
        assert f"| {row['missed']} " in printed
    md = (tmp_path / "summary.md").read_text()
    assert markdown_table(rows) in md and "* missed: this horizon's planned blocks" in md
    assert f"{uc_min:.2f}" in md and f"| {n_intervals} " in md


def test_simulate_help_says_what_the_columns_mean(capsys):
    with pytest.raises(SystemExit) as stop:
        simulate.main(["--help"])
    assert stop.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "missed: this horizon's planned blocks without a COMPLETED observation" in out
    assert "n/a below two intervals" in out


def test_bad_input_is_one_clear_line(tmp_path, capsys):
    assert simulate.main(["--set", "visibility.min_altitude_deg=120", "--out",
                          str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "min_altitude_deg: 120.0 is outside" in err
    assert "\n" not in err


def test_a_source_checkout_finds_the_shipped_config_without_ament(monkeypatch):
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    assert (config_dir() / "scheduler.yaml").is_file()
    assert config_dir() == Path(simulate.__file__).resolve().parents[2] / "config"


def test_simulate_exports_each_horizons_model_into_its_run_folder(tmp_path, capsys):
    out = tmp_path / "run"
    assert simulate.main(["--set", "inputs.site_set=n2", "--set", "inputs.fields=50",
                          "--set", "horizon.hours=6", "--set", "milp.export=lp",
                          "--out", str(out), "--no-report"]) == 0
    (model,) = sorted((out / "models").glob("*.lp"))
    with Ledger(out / "ledger.sqlite", read_only=True) as ledger:
        assert [model.stem] == ledger.plan_ids()
    text = model.read_text()
    assert "Maximize" in text and " y_" in text  # PuLP's LP writer, readable names
