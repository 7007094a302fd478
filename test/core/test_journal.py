"""The driver's journal: a cut exposure becomes ABORTED once, done tasks and results survive."""

from __future__ import annotations

import math

import pytest

from tasched_ros.core.errors import InputError
from tasched_ros.core.model import ObservationRecord, Outcome
from tasched_ros.core.telescope.journal import VisitJournal


def record(k: int, start: float, end: float, outcome: Outcome = Outcome.COMPLETED,
           m5: float = 23.1):
    return ObservationRecord(f"k{k}", f"b{k}", k, "paranal", "t1", start, end, outcome,
                             airmass=1.2, seeing_arcsec=0.8, sky_mag_arcsec2=21.0, m5=m5)


def test_an_exposure_in_hand_at_a_kill_is_cut_once_at_the_last_instant_alive(tmp_path):
    path = tmp_path / "j.json"
    j = VisitJournal.open(path)
    j.finished(record(1, 0.0, 600.0))
    j.begin(record(2, 620.0, 1200.0), 620.0)
    j.alive(800.0)
    # SIGKILL here: the next run reads the file
    again = VisitJournal.open(path)
    assert again.in_hand == record(2, 620.0, 1200.0) and again.alive_at == 800.0
    cut = again.cut()
    assert (cut.outcome, cut.start, cut.end) == (Outcome.ABORTED, 620.0, 800.0)
    assert "cut" in cut.reason and cut.airmass == 1.2
    assert set(again.done) == {"k1", "k2"} and again.results(0.0) == [record(1, 0.0, 600.0), cut]
    third = VisitJournal.open(path)  # killed again before anything new: nothing cut twice
    assert third.cut() is None and third.results(0.0) == again.results(0.0)
    third.forget_before(700.0)
    assert list(VisitJournal.open(path).done) == ["k2"]


def test_a_result_or_an_undone_visit_leaves_nothing_to_cut(tmp_path):
    path = tmp_path / "j.json"
    j = VisitJournal.open(path)
    j.begin(record(1, 0.0, 600.0), 0.0)
    j.finished(record(1, 0.0, 600.0))
    assert VisitJournal.open(path).cut() is None
    j.begin(record(2, 600.0, 900.0), 600.0)
    j.undone(done={"k1"})  # a late queue took k2 back: it never ran
    assert VisitJournal.open(path).cut() is None
    j.finished(record(3, 900.0, 960.0, Outcome.SKIPPED, m5=math.nan))  # NaN kept as NaN
    assert math.isnan(VisitJournal.open(path).done["k3"].m5)
    assert VisitJournal.open(None).cut() is None  # no file: a driver without a journal


def test_an_unreadable_journal_is_refused_naming_it(tmp_path):
    path = tmp_path / "j.json"
    path.write_text("{not json")
    with pytest.raises(InputError, match="j.json"):
        VisitJournal.open(path)
