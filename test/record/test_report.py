"""tasched-report: the report of a small simulated run, read back like a person and a program.

The run is ``tasched-simulate --days 2`` on two sites and 100 fields with weather and faults, which
writes the report at its end. The page's numbers are checked against the simulator's own
``summary.json`` (computed during the run, on the planner's own visibility) and against sums
done here straight on the ledger with sqlite3; every figure must be a PNG of the size the page
gives it. The same run written as a bag must give the same numbers.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import shutil
import sqlite3
import struct
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from tasched_ros.cli import simulate
from tasched_ros.core.model import ObservationRecord, Outcome
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.core.survey.targets import target_field_id
from tasched_ros.record.report.cli import main as report_main
from tasched_ros.record.report.cli import write_report
from tasched_ros.record.report.rundata import load_config

# seed 3 with a fault per telescope every 12 h: some exposures are aborted by a fault
ARGS = ["--days", "2", "--seed", "3", "--weather", "--mtbf-h", "12",
        "--set", "inputs.site_set=n2", "--set", "inputs.fields=100"]  # fmt: skip
EXPECTED_FIGURES = {
    "metrics_by_day.png",
    "timeline_day1.png",
    "timeline_day2.png",
    "sky_time.png",
    "sky_visits.png",
    "airmass_hist.png",
    "m5_hist.png",
    "sites.png",
    "plan_timings.png",
}
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


class Page(HTMLParser):
    """Tables (by id) as rows of (text, data-value) cells, images, and every URL in the page."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: dict[str, list[list[tuple[str, str | None]]]] = {}
        self.images: list[dict[str, str]] = []
        self.urls: list[str] = []
        self.tags: set[str] = set()
        self._table: str | None = None
        self._cell: list | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.add(tag)
        self.urls += [v for k, v in attrs if k in ("src", "href") and v]
        if tag == "table":
            self._table = a["id"]
            self.tables[self._table] = []
        elif tag == "tr" and self._table:
            self.tables[self._table].append([])
        elif tag in ("td", "th") and self._table:
            self._cell = ["", a.get("data-value")]
        elif tag == "img":
            self.images.append(a)

    def handle_data(self, data):
        if self._cell is not None:
            self._cell[0] += data

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[self._table][-1].append(tuple(self._cell))
            self._cell = None
        elif tag == "table":
            self._table = None

    def records(self, table_id: str) -> list[dict[str, tuple[str, str | None]]]:
        head, *rows = self.tables[table_id]
        return [dict(zip([h for h, _ in head], r, strict=True)) for r in rows]


def value(cell: tuple[str, str | None]) -> float:
    assert cell[1] is not None, f"cell {cell[0]!r} has no data-value"
    return float(cell[1])


@pytest.fixture(scope="module")
def simulated(tmp_path_factory) -> tuple[Path, str]:
    folder = tmp_path_factory.mktemp("report") / "run"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert simulate.main([*ARGS, "--out", str(folder)]) == 0
    return folder, out.getvalue()


@pytest.fixture(scope="module")
def run(simulated) -> Path:
    return simulated[0]


@pytest.fixture(scope="module")
def page(run) -> Page:
    parsed = Page()
    parsed.feed((run / "report" / "index.html").read_text())
    return parsed


def png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == PNG_SIGNATURE, f"{path.name} is not a PNG"
    assert head[12:16] == b"IHDR"
    return struct.unpack(">II", head[16:24])


def test_simulate_prints_the_report_path(simulated):
    folder, out = simulated
    assert out.splitlines()[-1] == f"report: {folder / 'report' / 'index.html'}"
    assert (folder / "report" / "index.html").is_file()


def test_every_figure_is_a_png_of_the_size_the_page_gives_it(run, page):
    folder = run / "report"
    assert {img["src"] for img in page.images} == EXPECTED_FIGURES
    assert {p.name for p in folder.glob("*.png")} == EXPECTED_FIGURES
    for img in page.images:
        path = folder / img["src"]
        width, height = png_size(path)
        assert (width, height) == (int(img["width"]), int(img["height"])), img["src"]
        assert width >= 600 and height >= 350, f"{img['src']} is too small to read"
        pixels = imread(path)
        assert pixels.shape[:2] == (height, width)
        assert pixels[..., :3].std() > 0.05, f"{img['src']} is blank"
        assert img["alt"], f"{img['src']} has no alt text"


def test_the_page_needs_nothing_outside_its_folder(run, page):
    assert not page.tags & {"script", "link", "iframe", "object"}
    for url in page.urls:
        assert "://" not in url and not url.startswith(("/", "//", "data:")), url
        assert (run / "report" / url).is_file(), url


def test_metrics_equal_the_simulators_own(run, page):
    """summary.json was computed during the run on the planner's own visibility."""
    days = json.loads((run / "summary.json").read_text())["days"]
    rows = page.records("metrics")
    assert [int(value(r["day"])) for r in rows] == [d["day"] for d in days] == [1, 2]
    keys = {
        "UNO": "uno",
        "UCOT (min)": "ucot_min",
        "UC (min)": "uc_min",
        "TAR": "tar",
        "airmass median": "airmass_median",
        "airmass std": "airmass_std",
        "m5 median (mag)": "m5_median",
        "m5 std (mag)": "m5_std",
        "UC intervals": "n_uc_intervals",
        "good observations": "n_observations",
        "poor quality": "n_poor",
        "violations": "n_violations",
    }
    for row, day in zip(rows, days, strict=True):
        for column, key in keys.items():
            want = day["metrics"][key]
            got = value(row[column])
            if want is None:
                assert math.isnan(got), (column, day["day"])
            else:
                assert got == pytest.approx(want, rel=1e-12, abs=1e-12), (column, day["day"])
        for outcome in Outcome:
            name = outcome.name.lower()
            assert value(row[name]) == day["results"][name], (name, day["day"])


def test_site_table_equals_the_simulators_tar_and_the_ledgers_counts(run, page):
    tar = json.loads((run / "summary.json").read_text())["days"][-1]["metrics"]["tar_by_site"]
    rows = _ledger_rows(run)
    sites = page.records("sites")
    assert {r["site"][0] for r in sites} == set(tar)
    for row in sites:
        site = row["site"][0]
        assert value(row["TAR over the run"]) == pytest.approx(tar[site], rel=1e-12)
        good = sum(r[1] == site and r[5] == Outcome.COMPLETED and r[6] for r in rows)
        assert value(row["good observations"]) == good


def test_reasons_table_equals_a_group_by_on_the_ledger(run, page):
    db = sqlite3.connect(run / "ledger.sqlite")
    try:
        groups = db.execute(
            "SELECT outcome, quality_ok, reason, count(*) FROM observations "
            "WHERE outcome != 0 OR NOT quality_ok GROUP BY 1, 2, 3"
        ).fetchall()
    finally:
        db.close()
    want: dict[tuple[str, str], int] = {}
    for o, _, r, n in groups:  # quality splits COMPLETED only (an ABORTED one may have none)
        key = ("COMPLETED, poor quality" if o == 0 else Outcome(o).name), r or "(no reason given)"
        want[key] = want.get(key, 0) + n
    got = {(r["outcome"][0], r["reason"][0]): value(r["reports"]) for r in page.records("reasons")}
    assert got == want
    assert any(kind == "ABORTED" for kind, _ in got), "the faulty run aborted nothing"


def _ledger_rows(run: Path) -> list[tuple]:
    db = sqlite3.connect(run / "ledger.sqlite")
    try:
        return db.execute(
            'SELECT field_id, site, telescope, start, "end", outcome, quality_ok, '
            "airmass, m5 FROM observations"
        ).fetchall()
    finally:
        db.close()


def test_numbers_equal_sums_done_on_the_ledger(run, page):
    rows = _ledger_rows(run)
    assert rows, "the run observed nothing"
    last_end = max(r[4] for r in rows)
    good = [r for r in rows if r[5] == Outcome.COMPLETED and r[6]]
    ids = load_config(run).fields().ids.tolist()
    counts = np.zeros(len(ids))
    seconds = np.zeros(len(ids))
    for r in good:
        counts[ids.index(r[0])] += 1
        seconds[ids.index(r[0])] += r[4] - r[3]
    final = page.records("metrics")[-1]
    assert last_end > 0
    assert value(final["good observations"]) == len(good)
    assert value(final["UNO"]) == pytest.approx(np.std(counts), rel=1e-12)
    assert value(final["UCOT (min)"]) == pytest.approx(np.std(seconds) / 60.0, rel=1e-12)
    assert value(final["airmass median"]) == pytest.approx(np.median([r[7] for r in good]))
    assert value(final["m5 std (mag)"]) == pytest.approx(np.std([r[8] for r in good]))
    for row in page.records("telescopes"):
        site, tel = row["site"][0], row["telescope"][0]
        mine = [r for r in rows if r[1] == site and r[2] == tel]
        for outcome in Outcome:
            want = sum(r[5] == outcome for r in mine)
            assert value(row[outcome.name.lower()]) == want, (site, tel, outcome.name)
        hours = sum(r[4] - r[3] for r in mine if r[5] == Outcome.COMPLETED) / 3600.0
        assert value(row["hours exposed (completed)"]) == pytest.approx(hours, rel=1e-12)


def test_plan_table_equals_the_ledgers_plans(run, page):
    db = sqlite3.connect(run / "ledger.sqlite")
    try:
        plans = db.execute(
            "SELECT plan_id, n_assigned, gap, solve_s FROM plans ORDER BY horizon_start"
        ).fetchall()
    finally:
        db.close()
    rows = page.records("plans")
    assert [r["plan"][0] for r in rows] == [p[0] for p in plans]
    for row, (_, assigned, gap, solve_s) in zip(rows, plans, strict=True):
        assert value(row["blocks assigned"]) == assigned
        assert value(row["gap"]) == pytest.approx(gap, rel=1e-12, abs=1e-15)
        assert value(row["solve (s)"]) == pytest.approx(solve_s, rel=1e-12)


def test_bad_run_folders_are_refused_by_name(run, tmp_path, capsys):
    assert report_main([str(tmp_path / "nowhere")]) == 2
    assert "nowhere" in capsys.readouterr().err
    assert report_main([str(tmp_path)]) == 2
    assert "config.json" in capsys.readouterr().err
    (tmp_path / "config.json").write_text((run / "config.json").read_text())
    assert report_main([str(tmp_path), "--source", "ledger"]) == 2
    assert "ledger.sqlite" in capsys.readouterr().err
    assert report_main([str(tmp_path), "--source", "bag"]) == 2
    assert "bag" in capsys.readouterr().err
    (tmp_path / "config.json").write_text("{not json")
    assert report_main([str(tmp_path)]) == 2
    assert "not valid JSON" in capsys.readouterr().err


def test_report_can_go_elsewhere(run, tmp_path):
    index = write_report(run, tmp_path / "elsewhere", source="ledger")
    assert index == tmp_path / "elsewhere" / "index.html"
    assert {p.name for p in index.parent.glob("*.png")} == EXPECTED_FIGURES


def test_a_targets_observation_is_no_survey_coverage(run, page, tmp_path):
    """A night with targets of opportunity: their results (field id < 0) reach the report's
    outcome counts, never its survey metrics (as the survey loop's summary has it).
    """
    copy = tmp_path / "run"
    shutil.copytree(run, copy, ignore=shutil.ignore_patterns("report", "bag"))
    with Ledger(copy / "ledger.sqlite") as ledger:
        first = ledger.observations()
        start = float(first.start[0])
        ledger.record(ObservationRecord(
            "too/gw1/p1/subaru/1/v1/t1", "too/gw1/p1/subaru/1/v1", target_field_id("gw1/p1"),
            str(first.site[0]), str(first.telescope[0]), start, start + 300.0,
            Outcome.COMPLETED))
    mine = Page()
    mine.feed(write_report(copy, None, source="ledger").read_text())
    before, after = page.records("metrics"), mine.records("metrics")
    for old, new in zip(before, after, strict=True):
        for column in ("UNO", "UCOT (min)", "UC (min)", "TAR", "good observations"):
            assert value(new[column]) == value(old[column]), column
    assert sum(value(r["completed"]) for r in after) == 1 + sum(value(r["completed"])
                                                                for r in before)

