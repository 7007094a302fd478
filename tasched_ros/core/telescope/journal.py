"""A telescope driver's journal on disk: its exposure in hand and its results of the horizon.

A driver process killed mid-exposure (SIGKILL, a crash, a power cut) leaves an exposure that
was cut, which must count ABORTED and count once, and may leave results its site never got
(the site process died with it, or was down while the driver went on exposing). The journal
is an append-only file of JSON lines, one per event, each made durable (``fdatasync``) before
the driver goes on: an exposure starts, a result goes out, an exposure is taken back, and
about once a wall second the driver is alive (:meth:`VisitJournal.alive`). Appending one line
costs the same however many results the horizon holds (a rewrite of the whole state at each
event grew with them, and was a sixth of a fast night's site CPU). The file is rewritten
compactly (write, fsync, rename) when a past horizon's results are dropped, when it has grown
well past its state, and when it is opened with a torn last line. The driver started again
(:meth:`VisitJournal.open`) knows:

* an exposure in hand without a result was **cut**: :meth:`VisitJournal.cut` turns it into
  its ABORTED record, ending at the last instant the journal saw the driver alive (never
  after the exposure's planned end), kept as that task's result;
* the tasks with a result are **done**: the driver does not run them again from its queue;
* the results of the running horizon (:meth:`VisitJournal.results`) are what it sends again
  when a site-scheduler run it has not served sends it a queue (a new queue epoch): the
  site's store and the ledger keep each task's result once, so a repeat counts nothing.

The lines, in the order they happened (docs/operations.md)::

    {"begin": <record as it would complete>, "alive_at": <sim s>}   an exposure starts
    {"done": <record>}                                                a result went out
    {"undone": "<task id>"}                                           it never ran after all
    {"alive_at": <sim s>}                                             the driver is alive

A last line without its newline is a write the kill cut: it is left out (the event it
described had not happened for anyone but the dying process). Any other line that does not
read is refused, naming the file: a driver must not silently forget results.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import IO

from ..errors import InputError
from ..model import ObservationRecord, Outcome

#: Lines appended beyond the state's own size before the file is rewritten compactly.
SLACK_LINES = 1000


@dataclass
class VisitJournal:
    """The journal of one driver; ``path`` None keeps it in memory only (nothing survives)."""

    path: Path | None = None
    in_hand: ObservationRecord | None = None  # as it would complete; cut when found at start
    done: dict[str, ObservationRecord] = field(default_factory=dict)
    alive_at: float = -math.inf
    _out: IO[str] | None = field(default=None, repr=False, compare=False)
    _lines: int = field(default=0, repr=False, compare=False)  # lines in the file now

    @classmethod
    def open(cls, path: str | Path | None) -> VisitJournal:
        """The journal at ``path`` as the last run left it (a new one if there is none)."""
        if not path:
            return cls()
        journal = cls(Path(path))
        if not journal.path.exists():
            return journal
        try:
            text = journal.path.read_text()
        except OSError as exc:
            raise InputError(f"cannot read the driver journal: {exc.strerror}",
                             source=str(path), value=str(path)) from exc
        lines = text.split("\n")
        torn = lines.pop()  # "" after the last newline; else a write the kill cut
        for number, line in enumerate(lines, 1):
            if line:
                journal._replay(line, number)
        journal._lines = len(lines)
        if torn:
            journal._compact()  # the next line must not be appended to the torn one
        return journal

    def begin(self, record: ObservationRecord, now: float) -> None:
        """An exposure starts; ``record`` is its result were it to complete as planned."""
        self.in_hand, self.alive_at = record, now
        self._append({"begin": _plain(record), "alive_at": now})

    def reshaped(self, record: ObservationRecord) -> None:
        """The exposure in hand now ends as ``record`` does (a spare that yielded to new work).

        So a kill after the new end cuts it there, not at the end it had when it began.
        """
        if (self.in_hand is not None and self.in_hand.task_id == record.task_id
                and self.in_hand != record):
            self.begin(record, self.alive_at)

    def finished(self, record: ObservationRecord) -> None:
        """A result went out: the task is done (and no longer in hand)."""
        self._done(record)
        self._append({"done": _plain(record)})

    def undone(self, done: set[str]) -> None:
        """Forget the exposure in hand if its task is not among the ``done`` tasks.

        It never ran then (a late queue or an abort at an earlier instant undid it): there is
        nothing left to cut.
        """
        if self.in_hand is not None and self.in_hand.task_id not in done:
            task_id, self.in_hand = self.in_hand.task_id, None
            self._append({"undone": task_id})

    def alive(self, now: float) -> None:
        """The driver is still running at ``now`` (sim time): the bound of a later cut."""
        self.alive_at = now
        self._append({"alive_at": now})

    def cut(self) -> ObservationRecord | None:
        """The exposure a kill cut, as its ABORTED result (recorded done), or None."""
        record = self.in_hand
        if record is None:
            return None
        at = min(max(self.alive_at, record.start), record.end)
        cut = replace(record, outcome=Outcome.ABORTED, end=at,
                      reason=f"exposure cut: the driver process stopped (last alive at "
                             f"{self.alive_at:.0f})")
        self.finished(cut)
        return cut

    def results(self, since: float) -> list[ObservationRecord]:
        """The results that ended at or after ``since``, in time order."""
        return sorted((r for r in self.done.values() if r.end >= since),
                      key=lambda r: (r.end, r.task_id))

    def forget_before(self, t: float) -> None:
        """Drop the results that ended before ``t`` (a past horizon's: the file stays small)."""
        old = [k for k, r in self.done.items() if r.end < t]
        for k in old:
            del self.done[k]
        if old:
            self._compact()

    def close(self) -> None:
        """Close the file (every event in it is already durable)."""
        if self._out is not None:
            self._out.close()
            self._out = None

    # -- the file -------------------------------------------------------------------------

    def _done(self, record: ObservationRecord) -> None:
        self.done[record.task_id] = record
        if self.in_hand is not None and self.in_hand.task_id == record.task_id:
            self.in_hand = None

    def _replay(self, line: str, number: int) -> None:
        """Apply one line of the file to the state (see the module's list of lines)."""
        try:
            event = json.loads(line)
            if "begin" in event:
                self.in_hand = _record(event["begin"])
            elif "done" in event:
                self._done(_record(event["done"]))
            elif "undone" in event:
                if self.in_hand is not None and self.in_hand.task_id == event["undone"]:
                    self.in_hand = None
            elif "alive_at" not in event:
                raise ValueError(f"no event in {line[:80]!r}")
            if "alive_at" in event:
                self.alive_at = float(event["alive_at"])
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise InputError(f"cannot read the driver journal, line {number}: {exc!r}",
                             source=str(self.path), value=str(self.path)) from exc

    def _state_lines(self) -> list[dict]:
        lines: list[dict] = [{"done": _plain(r)} for r in self.done.values()]
        if self.in_hand is not None:
            lines.append({"begin": _plain(self.in_hand), "alive_at": self.alive_at})
        elif self.alive_at > -math.inf:
            lines.append({"alive_at": self.alive_at})
        return lines

    def _compact(self) -> None:
        """Rewrite the file as the state's own lines (atomically) and append from there."""
        if self.path is None:
            return
        self.close()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        lines = self._state_lines()
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "w") as out:
            out.writelines(json.dumps(line) + "\n" for line in lines)
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, self.path)
        self._lines = len(lines)

    def _append(self, event: dict) -> None:
        if self.path is None:
            return
        if self._lines > SLACK_LINES + 2 * len(self.done):
            self._compact()  # the state, then this event
        if self._out is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._out = open(self.path, "a")
        self._out.write(json.dumps(event) + "\n")
        self._out.flush()
        os.fdatasync(self._out.fileno())
        self._lines += 1


_FIELDS = tuple(f.name for f in fields(ObservationRecord))


def _plain(record: ObservationRecord) -> dict:
    return {name: getattr(record, name) for name in _FIELDS} | {"outcome": int(record.outcome)}


def _record(doc: dict) -> ObservationRecord:
    return ObservationRecord(**{**doc, "outcome": Outcome(doc["outcome"])})
