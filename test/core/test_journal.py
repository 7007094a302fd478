"""The driver's journal: a cut exposure becomes ABORTED once, done tasks and results survive."""

from __future__ import annotations

import math

import pytest

from tasched_ros.core.errors import InputError
from tasched_ros.core.model import ObservationRecord, Outcome
from tasched_ros.core.telescope import journal as journal_module
from tasched_ros.core.telescope.journal import VisitJournal


def record(k: int, start: float, end: float, outcome: Outcome = Outcome.COMPLETED,
           m5: float = 23.1):
    return ObservationRecord(f"k{k}", f"b{k}", k, "paranal", "t1", start, end, outcome,
                             airmass=1.2, seeing_arcsec=0.8, sky_mag_arcsec2=21.0, m5=m5)


def test_an_exposure_in_hand_at_a_kill_is_cut_once_at_the_last_instant_alive(tmp_path):
    path = tmp_path / "j.jsonl"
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
    path = tmp_path / "j.jsonl"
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
    path = tmp_path / "j.jsonl"
    for text in ("{not json\n", '{"done": {"task_id": "k1"}}\n', '{"what": 1}\n', "[1]\n"):
        path.write_text(text)
        with pytest.raises(InputError, match="j.jsonl.*line 1"):
            VisitJournal.open(path)


def test_a_line_the_kill_cut_is_left_out_and_the_file_reads_again(tmp_path):
    """A kill during a write leaves a last line without its newline: that event never
    happened (the driver journals a result before it sends it); the lines before it stand."""
    path = tmp_path / "j.jsonl"
    j = VisitJournal.open(path)
    j.finished(record(1, 0.0, 600.0))
    j.begin(record(2, 620.0, 1200.0), 620.0)
    j.close()
    whole = path.read_text()
    j = VisitJournal.open(path)
    j.finished(record(2, 620.0, 1200.0))
    j.close()
    torn = path.read_text()[len(whole):]
    assert torn.endswith("\n") and '"done"' in torn  # one appended line
    path.write_text(whole + torn[: len(torn) // 2])  # the kill cut that write
    again = VisitJournal.open(path)
    assert set(again.done) == {"k1"} and again.in_hand == record(2, 620.0, 1200.0)
    assert again.cut().outcome == Outcome.ABORTED
    assert path.read_text().endswith("\n")  # rewritten whole on opening
    assert set(VisitJournal.open(path).done) == {"k1", "k2"}


def test_an_event_appends_one_line_and_the_file_stays_bounded(tmp_path, monkeypatch):
    """Each event is one appended line (its cost does not grow with the results held); past
    a slack the file is rewritten as the state's own lines, which read back the same."""
    monkeypatch.setattr(journal_module, "SLACK_LINES", 10)
    path = tmp_path / "j.jsonl"
    j = VisitJournal.open(path)

    def lines() -> int:
        return len(path.read_text().splitlines()) if path.exists() else 0

    for k in range(8):
        rec = record(k, 100.0 * k, 100.0 * k + 90.0)
        for event, args in ((j.begin, (rec, rec.start)), (j.alive, (rec.start + 50.0,)),
                            (j.finished, (rec,))):
            before = lines()
            event(*args)
            # one line more, or rewritten as the state (done, in hand or alive) and the event
            assert lines() in (before + 1, len(j.done) + 2, len(j.done) + 1)
        assert lines() <= 10 + 2 * len(j.done) + 1
    j.close()
    again = VisitJournal.open(path)
    assert again.done == j.done and again.alive_at == 750.0 and again.in_hand is None


def test_an_exposure_in_hand_that_was_shortened_is_cut_at_its_new_end(tmp_path):
    """A spare that yielded to a new queue ends earlier than when it began (issue 11)."""
    path = tmp_path / "j.jsonl"
    j = VisitJournal.open(path)
    j.begin(record(9, 0.0, 2400.0), 0.0)
    j.alive(1000.0)
    j.reshaped(record(9, 0.0, 880.0))
    j.reshaped(record(9, 0.0, 880.0))  # the same end again: no new line
    j.reshaped(record(4, 0.0, 100.0))  # not the one in hand: nothing
    assert len(path.read_text().splitlines()) == 3
    again = VisitJournal.open(path)  # killed after the new end, before the result went out
    assert again.in_hand == record(9, 0.0, 880.0) and again.alive_at == 1000.0
    cut = again.cut()
    assert (cut.outcome, cut.start, cut.end) == (Outcome.ABORTED, 0.0, 880.0)
