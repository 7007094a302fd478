"""The offline command-line tools: real runs on small inputs, and clear refusals."""

import json
from pathlib import Path

from tasched_ros.cli import plan, simulate
from tasched_ros.core.inputs.paths import config_dir
from tasched_ros.core.survey.ledger import Ledger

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
    rows = json.loads((tmp_path / "metrics.json").read_text())
    assert [r["day"] for r in rows] == ["1", "2"] and rows[1]["Violations"] == "0"
    with Ledger(tmp_path / "ledger.sqlite", read_only=True) as ledger:
        assert len(ledger.observations()) == int(rows[1]["Observations"])
    # a second run into the same folder would mix two surveys in one ledger: refused
    assert simulate.main([*SMALL, "--out", str(tmp_path)]) == 2
    assert "holds the ledger of an earlier run" in capsys.readouterr().err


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
