"""A telescope driver's journal on disk: its exposure in hand and its results of the horizon.

A driver process killed mid-exposure (SIGKILL, a crash, a power cut) leaves an exposure that
was cut, which must count ABORTED and count once, and may leave results its site never got
(the site process died with it, or was down while the driver went on exposing). The journal
is a small JSON file the driver rewrites atomically (write, fsync, rename) when an exposure
starts, when a result goes out and about once a wall second (:meth:`VisitJournal.alive`), so
the driver started again (:meth:`VisitJournal.open`) knows:

* an exposure in hand without a result was **cut**: :meth:`VisitJournal.cut` turns it into
  its ABORTED record, ending at the last instant the journal saw the driver alive (never
  after the exposure's planned end), kept as that task's result;
* the tasks with a result are **done**: the driver does not run them again from its queue;
* the results of the running horizon (:meth:`VisitJournal.results`) are what it sends again
  when a site-scheduler run it has not served sends it a queue (a new queue epoch): the
  site's store and the ledger keep each task's result once, so a repeat counts nothing.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from ..errors import InputError
from ..model import ObservationRecord, Outcome


@dataclass
class VisitJournal:
    """The journal of one driver; ``path`` None keeps it in memory only (nothing survives)."""

    path: Path | None = None
    in_hand: ObservationRecord | None = None  # as it would complete; cut when found at start
    done: dict[str, ObservationRecord] = field(default_factory=dict)
    alive_at: float = -math.inf

    @classmethod
    def open(cls, path: str | Path | None) -> VisitJournal:
        """The journal at ``path`` as the last run left it (a new one if there is none).

        An unreadable file is refused naming it: a driver must not silently forget results.
        """
        if not path:
            return cls()
        path = Path(path)
        if not path.exists():
            return cls(path)
        try:
            doc = json.loads(path.read_text())
            in_hand = doc.get("in_hand")
            return cls(path, None if in_hand is None else _record(in_hand),
                       {r["task_id"]: _record(r) for r in doc.get("done", [])},
                       float(doc.get("alive_at", -math.inf)))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise InputError(f"cannot read the driver journal: {exc!r}", source=str(path),
                             value=str(path)) from exc

    def begin(self, record: ObservationRecord, now: float) -> None:
        """An exposure starts; ``record`` is its result were it to complete as planned."""
        self.in_hand, self.alive_at = record, now
        self._save()

    def finished(self, record: ObservationRecord) -> None:
        """A result went out: the task is done (and no longer in hand)."""
        self.done[record.task_id] = record
        if self.in_hand is not None and self.in_hand.task_id == record.task_id:
            self.in_hand = None
        self._save()

    def undone(self, done: set[str]) -> None:
        """Forget the exposure in hand if its task is not among the ``done`` tasks.

        It never ran then (a late queue or an abort at an earlier instant undid it): there is
        nothing left to cut.
        """
        if self.in_hand is not None and self.in_hand.task_id not in done:
            self.in_hand = None
            self._save()

    def alive(self, now: float) -> None:
        """The driver is still running at ``now`` (sim time): the bound of a later cut."""
        self.alive_at = now
        self._save()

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
            self._save()

    def _save(self) -> None:
        if self.path is None:
            return
        doc = {"in_hand": None if self.in_hand is None else _plain(self.in_hand),
               "done": [_plain(r) for r in self.done.values()], "alive_at": self.alive_at}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "w") as out:
            json.dump(doc, out)
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, self.path)


def _plain(record: ObservationRecord) -> dict:
    return {**asdict(record), "outcome": int(record.outcome)}


def _record(doc: dict) -> ObservationRecord:
    return ObservationRecord(**{**doc, "outcome": Outcome(doc["outcome"])})
