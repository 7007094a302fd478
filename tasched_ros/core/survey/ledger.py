"""The observation ledger: every executed observation, every plan and the feedback weights.

One embedded SQLite file in WAL mode: one writer at a time (the global scheduler process),
any number of readers in other processes, which see every committed write and never block the
writer. The file survives restarts; reopening it continues the survey.

Re-reporting a task (``task_id`` is the key) follows one rule: a report replaces the stored one
only if it is *more final* -- SKIPPED < FAILED = ABORTED < COMPLETED. A retried task that
completes upgrades its FAILED row; a late duplicate or a weaker report is ignored (record
returns False). Re-recording a ``plan_id`` replaces that plan (the planner re-published it).
Targets of opportunity are kept with their latest state (``targets``, schema 2; a schema-1
file gains the table when it is opened for writing), and the follow-up blocks the running plan
carries with each site's SitePlan revision (``follow_up_blocks``, ``follow_up_plan``, schema 3:
what a restarted global scheduler sends again, :meth:`Ledger.record_follow_ups`). The
``targets`` table's columns are :class:`~tasched_ros.core.survey.targets.Target`'s fields: a
file written before a field existed gains its column (holding the field's default) when opened
for writing, and reads as that default when opened read-only -- so a new Target field needs
no schema step of its own.
"""

from __future__ import annotations

import math
import sqlite3
import time
import typing
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import MISSING, dataclass, fields
from enum import IntEnum
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..model import (
    FieldHistory,
    GlobalPlan,
    Horizon,
    Mode,
    ObservationRecord,
    ObservationTask,
    Outcome,
    PlanStatistics,
    SchedulingBlock,
    SolveStatus,
)
from .targets import Target

APPLICATION_ID = 0x74617363  # "tasc": marks the file as ours
SCHEMA_VERSION = 3
FINALITY = {Outcome.SKIPPED: 0, Outcome.FAILED: 1, Outcome.ABORTED: 1, Outcome.COMPLETED: 2}

RECORD_COLUMNS = tuple(f.name for f in fields(ObservationRecord))
BLOCK_COLUMNS = tuple(f.name for f in fields(SchedulingBlock))
STAT_COLUMNS = tuple(f.name for f in fields(PlanStatistics))
PLAN_COLUMNS = ("plan_id", "horizon_start", "duration_s", "slot_s", "block_s", *STAT_COLUMNS,
                "recorded_at", "history_until")
TARGET_COLUMNS = tuple(f.name for f in fields(Target))
TARGET_TYPES = typing.get_type_hints(Target)


def lookup(names: np.ndarray, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of each key in ``names`` (first occurrence) and whether it is there at all."""
    names, keys = np.asarray(names), np.asarray(keys)
    if names.size == 0:
        return np.zeros(keys.shape, np.intp), np.zeros(keys.shape, bool)
    order = np.argsort(names, kind="stable")
    at = np.clip(np.searchsorted(names[order], keys), 0, names.size - 1)
    return order[at], names[order][at] == keys


def _sql_type(default: object) -> str:
    if isinstance(default, str):
        return "TEXT"
    return "INTEGER" if isinstance(default, int) else "REAL"


_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS observations (
    task_id TEXT PRIMARY KEY, block_id TEXT NOT NULL, field_id INTEGER NOT NULL,
    site TEXT NOT NULL, telescope TEXT NOT NULL, start REAL NOT NULL, "end" REAL NOT NULL,
    outcome INTEGER NOT NULL, airmass REAL, seeing_arcsec REAL, sky_mag_arcsec2 REAL, m5 REAL,
    quality_ok INTEGER NOT NULL, reason TEXT NOT NULL, finality INTEGER NOT NULL,
    recorded_at REAL NOT NULL);
CREATE INDEX IF NOT EXISTS observations_field ON observations (field_id, "end");
CREATE INDEX IF NOT EXISTS observations_start ON observations (start);
CREATE INDEX IF NOT EXISTS observations_block ON observations (block_id);
CREATE TABLE IF NOT EXISTS plans (
    plan_id TEXT PRIMARY KEY, horizon_start REAL NOT NULL, duration_s REAL NOT NULL,
    slot_s REAL NOT NULL, block_s REAL NOT NULL,
    {", ".join(f"{f.name} {_sql_type(f.default)}" for f in fields(PlanStatistics))},
    recorded_at REAL NOT NULL, history_until REAL);
CREATE TABLE IF NOT EXISTS blocks (
    plan_id TEXT NOT NULL REFERENCES plans (plan_id) ON DELETE CASCADE,
    {", ".join(f'"{c}"' for c in BLOCK_COLUMNS)}, PRIMARY KEY (plan_id, block_id));
CREATE INDEX IF NOT EXISTS blocks_field ON blocks (field_id);
CREATE TABLE IF NOT EXISTS weights (
    field_id INTEGER PRIMARY KEY, weight REAL NOT NULL, updated_at REAL NOT NULL);
CREATE TABLE IF NOT EXISTS feedback_applied (plan_id TEXT PRIMARY KEY, applied_at REAL NOT NULL);
CREATE TABLE IF NOT EXISTS targets (
    {", ".join(f'"{c}"' for c in TARGET_COLUMNS)}, recorded_at REAL NOT NULL,
    PRIMARY KEY (target_id));
CREATE TABLE IF NOT EXISTS follow_up_plan (
    site TEXT PRIMARY KEY, plan_id TEXT NOT NULL, revision INTEGER NOT NULL,
    horizon_start REAL NOT NULL, duration_s REAL NOT NULL, slot_s REAL NOT NULL,
    block_s REAL NOT NULL);
CREATE TABLE IF NOT EXISTS follow_up_blocks (
    target_id TEXT NOT NULL, done INTEGER NOT NULL,
    {", ".join(f'"{c}"' for c in BLOCK_COLUMNS)}, PRIMARY KEY (target_id, block_id));
"""

_UPSERT = f"""
INSERT INTO observations ({", ".join(f'"{c}"' for c in RECORD_COLUMNS)}, finality, recorded_at)
VALUES ({", ".join("?" * (len(RECORD_COLUMNS) + 2))})
ON CONFLICT (task_id) DO UPDATE SET
    {", ".join(f'"{c}" = excluded."{c}"' for c in RECORD_COLUMNS[1:])},
    finality = excluded.finality, recorded_at = excluded.recorded_at
WHERE excluded.finality > observations.finality
"""

_TARGET_UPSERT = f"""
INSERT INTO targets ({", ".join(f'"{c}"' for c in (*TARGET_COLUMNS, "recorded_at"))})
VALUES ({", ".join("?" * (len(TARGET_COLUMNS) + 1))})
ON CONFLICT (target_id) DO UPDATE SET
    {", ".join(f'"{c}" = excluded."{c}"' for c in (*TARGET_COLUMNS[1:], "recorded_at"))}
"""


def target_to_sql(value: object) -> object:
    """A Target field's value as stored: tuples comma-joined, enums and flags as integers."""
    if isinstance(value, tuple):
        return ",".join(map(str, value))
    if isinstance(value, IntEnum | bool):
        return int(value)
    return value


def target_from_sql(name: str, value: object) -> object:
    """The stored value of Target field ``name`` as the field's type (NULL float: NaN)."""
    kind = TARGET_TYPES[name]
    if typing.get_origin(kind) is tuple:
        item = typing.get_args(kind)[0]
        return tuple(item(v) for v in value.split(",")) if value else ()
    if value is None and kind is float:
        return math.nan  # SQLite stores a NaN as NULL
    if kind is bool or (isinstance(kind, type) and issubclass(kind, IntEnum)):
        return kind(value)
    return value


def _block_row(block: SchedulingBlock) -> list[object]:
    """``block``'s values in BLOCK_COLUMNS order, as the ``blocks`` tables store them."""
    values = [getattr(block, c) for c in BLOCK_COLUMNS]
    values[BLOCK_COLUMNS.index("visible_slots")] = ",".join(map(str, block.visible_slots))
    values[BLOCK_COLUMNS.index("mode")] = int(block.mode)
    return values


def _block_from_row(row: Sequence[object]) -> SchedulingBlock:
    """The block a row of BLOCK_COLUMNS values (:func:`_block_row`) stores."""
    values = list(row)
    slots_at, mode_at = BLOCK_COLUMNS.index("visible_slots"), BLOCK_COLUMNS.index("mode")
    text = values[slots_at]
    values[slots_at] = tuple(int(s) for s in text.split(",")) if text else ()
    values[mode_at] = Mode(values[mode_at])
    return SchedulingBlock(*values)


def _sql_literal(value: object) -> str:
    """``value`` (a stored Target value) as an SQL constant, for a column's DEFAULT."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "NULL"
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    if isinstance(value, int | float) and math.isfinite(value):
        return repr(value)
    raise TypeError(f"no SQL constant for a Target default {value!r}")


def _columns(db: sqlite3.Connection, table: str) -> set[str]:
    return {row[1] for row in db.execute(f"PRAGMA table_info({table})")}


def _add_target_columns(db: sqlite3.Connection, source: str) -> None:
    """Give the ``targets`` table a column, holding its default, for every Target field it lacks.

    A ledger written before a field existed keeps working, and its targets read back with the
    default (what the field meant before it was there).
    """
    have = _columns(db, "targets")
    for f in fields(Target):
        if f.name in have:
            continue
        if f.default is MISSING:
            raise InputError(f"the targets table lacks column {f.name!r}, which has no default",
                             source=source, value=f.name)
        db.execute(f'ALTER TABLE targets ADD COLUMN "{f.name}" '
                   f"DEFAULT {_sql_literal(target_to_sql(f.default))}")


@dataclass(eq=False)
class ObservationTable:
    """Observations as numpy columns, the shape the metrics vectorize over."""

    task_id: np.ndarray
    block_id: np.ndarray
    field_id: np.ndarray
    site: np.ndarray
    telescope: np.ndarray
    start: np.ndarray
    end: np.ndarray
    outcome: np.ndarray
    airmass: np.ndarray
    seeing_arcsec: np.ndarray
    sky_mag_arcsec2: np.ndarray
    m5: np.ndarray
    quality_ok: np.ndarray

    def __len__(self) -> int:
        return int(self.start.shape[0])

    @classmethod
    def from_rows(cls, rows: Sequence[Sequence[object]]) -> ObservationTable:
        """Rows in the column order of this class (ObservationRecord's fields minus reason)."""
        names = [f.name for f in fields(cls)]
        columns = list(zip(*rows, strict=True)) if rows else [()] * len(names)
        kinds = {"field_id": np.int64, "outcome": np.int8, "quality_ok": bool}
        out = {}
        for name, column in zip(names, columns, strict=True):
            if name in ("task_id", "block_id", "site", "telescope"):
                out[name] = np.array(column, dtype=object)
            else:
                out[name] = np.array(column, dtype=kinds.get(name, np.float64))
        return cls(**out)

    @classmethod
    def from_records(cls, records: Iterable[ObservationRecord]) -> ObservationTable:
        names = [f.name for f in fields(cls)]
        return cls.from_rows([tuple(getattr(r, n) for n in names) for r in records])

    @classmethod
    def from_tasks(cls, tasks: Iterable[ObservationTask]) -> ObservationTable:
        """A plan or queue as if executed as scheduled: the paper's metrics are of plans."""
        nan = float("nan")
        return cls.from_rows([(t.task_id, t.block_id, t.field_id, t.site, t.telescope, t.start,
                               t.end, Outcome.COMPLETED, nan, nan, nan, nan, True)
                              for t in tasks if not t.reserve])

    def select(self, mask: np.ndarray) -> ObservationTable:
        return ObservationTable(**{f.name: getattr(self, f.name)[mask] for f in fields(self)})

    def completed(self) -> ObservationTable:
        return self.select(self.outcome == Outcome.COMPLETED)


def _check_record(rec: ObservationRecord, source: str) -> tuple[object, ...]:
    """Refuse a record the metrics could not use, naming it, before anything is written."""
    if not rec.task_id:
        raise InputError("empty task_id", source=source, value=rec)
    if not (np.isfinite(rec.start) and np.isfinite(rec.end)) or rec.end < rec.start:
        raise InputError(f"task {rec.task_id!r}: start/end must be finite with end >= start, "
                         f"got {rec.start!r}..{rec.end!r}", source=source, value=rec.task_id)
    try:
        outcome = Outcome(rec.outcome)
    except ValueError:
        raise InputError(f"task {rec.task_id!r}: unknown outcome {rec.outcome!r}",
                         source=source, value=rec.outcome) from None
    values = tuple(getattr(rec, c) for c in RECORD_COLUMNS)
    return (*values[:7], int(outcome), *values[8:12], bool(rec.quality_ok), rec.reason,
            FINALITY[outcome], time.time())


class Ledger:
    """The SQLite-backed survey record. ``Ledger(":memory:")`` for tests and simulations."""

    def __init__(self, path: str | Path, *, read_only: bool = False, timeout_s: float = 10.0):
        self.path = str(path)
        self.read_only = read_only
        self._depth = 0  # nesting of atomic() blocks
        uri = f"file:{Path(self.path).resolve()}?mode=ro" if read_only else self.path
        try:
            self._db = sqlite3.connect(uri, uri=read_only, timeout=timeout_s)
        except sqlite3.DatabaseError as exc:
            raise InputError(f"not a usable tasched ledger: {exc}", source=self.path) from exc
        try:
            self._open()
            # the plans' columns, once: read-only, a ledger may be older than one (NULL then)
            have = _columns(self._db, "plans")
            self._plan_select = ", ".join(c if c in have else "NULL" for c in PLAN_COLUMNS)
        except (sqlite3.DatabaseError, InputError) as exc:
            self._db.close()
            if isinstance(exc, InputError):
                raise
            raise InputError(f"not a usable tasched ledger: {exc}", source=self.path) from exc

    @contextmanager
    def atomic(self) -> Iterator[None]:
        """Every write inside the block commits together, or none does (an error rolls back).

        Blocks nest: an inner one joins the outer transaction. sqlite3's own ``with db:``
        commits at every exit, so a caller that writes twice -- a target's state and its
        blocks (:class:`~tasched_ros.core.loop.targets.TargetBook`) -- would leave the first
        write alone if the process died between the two.
        """
        if self._depth:
            self._depth += 1
            try:
                yield
            finally:
                self._depth -= 1
            return
        self._depth = 1
        try:
            with self._db:
                yield
        finally:
            self._depth = 0

    def _open(self) -> None:
        db = self._db
        app_id = db.execute("PRAGMA application_id").fetchone()[0]
        version = db.execute("PRAGMA user_version").fetchone()[0]
        n_tables = db.execute("SELECT count(*) FROM sqlite_master").fetchone()[0]
        if n_tables and app_id != APPLICATION_ID:
            raise InputError("an SQLite file of another application, not a tasched ledger",
                             source=self.path, value=app_id)
        if version > SCHEMA_VERSION:
            raise InputError(f"ledger schema {version} is newer than this code's "
                             f"{SCHEMA_VERSION}", source=self.path, value=version)
        db.execute("PRAGMA foreign_keys = ON")
        if self.read_only:
            if not n_tables:
                raise InputError("empty file: no ledger was ever written here", source=self.path)
            return
        if self.path != ":memory:":
            db.execute("PRAGMA journal_mode = WAL")
            db.execute("PRAGMA synchronous = NORMAL")
        if not n_tables or version < SCHEMA_VERSION:  # new, or older: add what is missing
            with db:
                db.executescript(_SCHEMA)
                db.execute(f"PRAGMA application_id = {APPLICATION_ID}")
                db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
        with db:
            _add_target_columns(db, self.path)
            if "history_until" not in _columns(db, "plans"):  # a ledger older than the column
                db.execute("ALTER TABLE plans ADD COLUMN history_until REAL")

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> Ledger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- observations ---------------------------------------------------------------------

    def record(self, rec: ObservationRecord) -> bool:
        """Store one report; True if it added a row or upgraded a less final one."""
        return self.record_many([rec]) == 1

    def record_many(self, recs: Iterable[ObservationRecord]) -> int:
        """Store reports atomically (all or none); returns how many rows changed."""
        rows = [_check_record(r, f"{self.path}: record {i}") for i, r in enumerate(recs)]
        with self.atomic():
            before = self._db.total_changes
            self._db.executemany(_UPSERT, rows)
            return self._db.total_changes - before

    def records(self, *, since: float = -math.inf) -> list[ObservationRecord]:
        """The stored reports starting at or after ``since``, reasons included, by start.

        What a site re-sends to the global scheduler after a silence.
        """
        columns = ", ".join(f'"{c}"' for c in RECORD_COLUMNS)
        rows = self._db.execute(f"SELECT {columns} FROM observations WHERE start >= ? "
                                "ORDER BY start, task_id", (since,)).fetchall()
        def number(v: float | None) -> float:
            return math.nan if v is None else v  # SQLite stores a NaN as NULL
        return [ObservationRecord(*r[:7], Outcome(r[7]), *map(number, r[8:12]), bool(r[12]),
                                  r[13]) for r in rows]

    def observations(self, *, since: float | None = None, until: float | None = None,
                     sites: Sequence[str] | None = None) -> ObservationTable:
        """Observations starting in [since, until), optionally of some sites, by start time."""
        names = ", ".join(f'"{f.name}"' for f in fields(ObservationTable))
        where, args = ["1"], []
        if since is not None:
            where.append("start >= ?")
            args.append(since)
        if until is not None:
            where.append("start < ?")
            args.append(until)
        if sites is not None:
            where.append(f"site IN ({', '.join('?' * len(sites))})")
            args.extend(sites)
        rows = self._db.execute(f"SELECT {names} FROM observations WHERE {' AND '.join(where)} "
                                "ORDER BY start, task_id", args).fetchall()
        return ObservationTable.from_rows(rows)

    def history(self, field_ids: np.ndarray, *, until: float | None = None) -> FieldHistory:
        """f, T, t_l of eq. (3) from good observations ended by ``until``, plus the weights."""
        ids = np.asarray(field_ids, dtype=np.int64)
        hist = FieldHistory.empty(ids)
        cond, args = "", ()
        if until is not None:
            cond, args = 'AND "end" <= ?', (until,)
        rows = self._db.execute(
            'SELECT field_id, count(*), sum("end" - start), max("end") FROM observations '
            f"WHERE outcome = {int(Outcome.COMPLETED)} AND quality_ok {cond} GROUP BY field_id",
            args).fetchall()
        if rows:
            fid, count, total, last = (np.array(c) for c in zip(*rows, strict=True))
            at, hit = lookup(ids, fid.astype(np.int64))
            hist.count[at[hit]] = count[hit]
            hist.total_s[at[hit]] = total[hit]
            hist.last_end[at[hit]] = last[hit]
        wid, weight = self.weights()
        at, hit = lookup(ids, wid)
        hist.weight[at[hit]] = weight[hit]
        return hist

    # -- plans ----------------------------------------------------------------------------

    def record_plan(self, plan: GlobalPlan) -> None:
        """Store (or replace) a plan with all its blocks and statistics, atomically."""
        h, st = plan.horizon, plan.stats
        stats = [getattr(st, c) for c in STAT_COLUMNS]
        stats[STAT_COLUMNS.index("status")] = int(st.status)
        blocks = [(plan.plan_id, *_block_row(b)) for b in plan.blocks]
        with self.atomic():
            self._db.execute("DELETE FROM plans WHERE plan_id = ?", (plan.plan_id,))
            self._db.execute(
                f"INSERT INTO plans ({', '.join(PLAN_COLUMNS)}) "
                f"VALUES ({', '.join('?' * len(PLAN_COLUMNS))})",
                (plan.plan_id, h.start, h.duration_s, h.slot_s, h.block_s, *stats, time.time(),
                 plan.history_until))
            self._db.executemany(
                f"INSERT INTO blocks VALUES ({', '.join('?' * (len(BLOCK_COLUMNS) + 1))})",
                blocks)

    def plan(self, plan_id: str) -> GlobalPlan:
        """The stored plan, as it was recorded."""
        row = self._db.execute(f"SELECT {self._plan_select} FROM plans WHERE plan_id = ?",
                               (plan_id,)).fetchone()
        if row is None:
            raise InputError(f"no plan {plan_id!r} in the ledger", source=self.path,
                             value=plan_id)
        horizon = Horizon(*row[1:5])
        stats = dict(zip(STAT_COLUMNS, row[5:-2], strict=True))
        stats["status"] = SolveStatus(stats["status"])
        return GlobalPlan(plan_id, horizon, self._blocks(plan_id, ""), PlanStatistics(**stats),
                          history_until=row[-1])

    def plan_ids(self) -> list[str]:
        """Every stored plan's id, by horizon start."""
        rows = self._db.execute("SELECT plan_id FROM plans ORDER BY horizon_start, plan_id")
        return [r[0] for r in rows.fetchall()]

    def planned_blocks(self, plan_id: str) -> list[SchedulingBlock]:
        return self.plan(plan_id).blocks

    def missed_blocks(self, plan_id: str) -> list[SchedulingBlock]:
        """Planned blocks of which no observation COMPLETED (whatever its quality)."""
        self.plan(plan_id)  # unknown plan -> InputError
        return self._blocks(plan_id, f"""AND NOT EXISTS (SELECT 1 FROM observations o
            WHERE o.block_id = b.block_id AND o.outcome = {int(Outcome.COMPLETED)})""")

    def block_results(self, plan_id: str) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                    np.ndarray]:
        """Per planned block: (field_id, start, any good observation, any COMPLETED one)."""
        self.plan(plan_id)
        rows = self._db.execute(f"""
            SELECT b.field_id, b.start,
                   coalesce(max(o.outcome = {int(Outcome.COMPLETED)} AND o.quality_ok), 0),
                   coalesce(max(o.outcome = {int(Outcome.COMPLETED)}), 0)
            FROM blocks b LEFT JOIN observations o ON o.block_id = b.block_id
            WHERE b.plan_id = ? GROUP BY b.block_id ORDER BY b.start, b.block_id""",
                                (plan_id,)).fetchall()
        fid, start, good, done = (np.array(c) for c in zip(*rows, strict=True)) if rows else (
            np.zeros(0),) * 4
        return fid.astype(np.int64), start.astype(np.float64), good.astype(bool), done.astype(bool)

    def _blocks(self, plan_id: str, condition: str) -> list[SchedulingBlock]:
        names = ", ".join(f'b."{c}"' for c in BLOCK_COLUMNS)
        rows = self._db.execute(f"SELECT {names} FROM blocks b WHERE b.plan_id = ? {condition} "
                                "ORDER BY b.start, b.site, b.block_id", (plan_id,)).fetchall()
        return [_block_from_row(row) for row in rows]

    # -- feedback weights -----------------------------------------------------------------

    def set_weights(self, field_ids: np.ndarray, weights: np.ndarray, *,
                    plan_id: str | None = None) -> None:
        """Store weights; with ``plan_id``, also mark that plan's feedback applied, atomically."""
        ids = np.asarray(field_ids, dtype=np.int64)
        w = np.asarray(weights, dtype=np.float64)
        if ids.shape != w.shape or not np.all(np.isfinite(w) & (w > 0)):
            raise InputError("weights must be finite, > 0 and one per field id",
                             source=f"{self.path}: set_weights", value=weights)
        now = time.time()
        with self.atomic():
            self._db.executemany(
                "INSERT INTO weights VALUES (?, ?, ?) ON CONFLICT (field_id) DO UPDATE SET "
                "weight = excluded.weight, updated_at = excluded.updated_at",
                [(int(i), float(x), now) for i, x in zip(ids, w, strict=True)])
            if plan_id is not None:
                self._db.execute("INSERT OR IGNORE INTO feedback_applied VALUES (?, ?)",
                                 (plan_id, now))

    def weights(self) -> tuple[np.ndarray, np.ndarray]:
        """(field_ids, weights) of every field with a stored weight; others weigh 1."""
        rows = self._db.execute("SELECT field_id, weight FROM weights ORDER BY field_id")
        rows = rows.fetchall()
        if not rows:
            return np.zeros(0, np.int64), np.zeros(0)
        ids, w = zip(*rows, strict=True)
        return np.array(ids, dtype=np.int64), np.array(w, dtype=np.float64)

    def feedback_applied(self, plan_id: str) -> bool:
        row = self._db.execute("SELECT 1 FROM feedback_applied WHERE plan_id = ?", (plan_id,))
        return row.fetchone() is not None

    def day_closed(self, plan_id: str) -> bool:
        """Feedback was applied for the day whose first plan is ``plan_id``.

        Or for a replan of it (``<plan_id>-replan<n>``): a day closes with its last plan.
        """
        row = self._db.execute("SELECT 1 FROM feedback_applied WHERE plan_id = ? OR "
                               "substr(plan_id, 1, ?) = ?",
                               (plan_id, len(plan_id) + 7, f"{plan_id}-replan"))
        return row.fetchone() is not None

    # -- targets of opportunity -----------------------------------------------------------

    def record_target(self, target: Target) -> None:
        """Store (or replace) a target with its current state."""
        values = [target_to_sql(getattr(target, c)) for c in TARGET_COLUMNS]
        with self.atomic():
            self._db.execute(_TARGET_UPSERT, (*values, time.time()))

    def record_follow_ups(self, horizon: Horizon, plan_id: str, revisions: Mapping[str, int],
                          planned: Mapping[str, Sequence[SchedulingBlock]],
                          done: Mapping[str, Sequence[SchedulingBlock]]) -> None:
        """Replace the follow-up blocks of the running plan and its SitePlan revisions.

        The plan ``plan_id`` on ``horizon`` (the blocks' slots count on it); ``planned``/
        ``done``: per target id, the blocks of its planned visit and of its done visits
        (:class:`~tasched_ros.core.loop.targets.TargetBook`), atomically with each site's
        revision number, so a restarted global scheduler sends what the sites hold.
        """
        h = horizon
        rows = [(tid, int(is_done), *_block_row(b)) for is_done, held in ((0, planned), (1, done))
                for tid, blocks in held.items() for b in blocks]
        with self.atomic():
            self._db.execute("DELETE FROM follow_up_blocks")
            self._db.execute("DELETE FROM follow_up_plan")
            self._db.executemany(
                "INSERT INTO follow_up_plan VALUES (?, ?, ?, ?, ?, ?, ?)",
                [(site, plan_id, int(r), h.start, h.duration_s, h.slot_s, h.block_s)
                 for site, r in revisions.items()])
            marks = ", ".join("?" * (len(BLOCK_COLUMNS) + 2))
            self._db.executemany(f"INSERT INTO follow_up_blocks VALUES ({marks})", rows)

    def follow_ups(self) -> tuple[Horizon, str, dict[str, int],
                                  dict[str, tuple[SchedulingBlock, ...]],
                                  dict[str, tuple[SchedulingBlock, ...]]] | None:
        """What :meth:`record_follow_ups` kept last: (horizon, plan id, revisions, planned, done).

        ``None``: nothing kept (no plan ran yet, or a file older than schema 3).
        """
        if not self._db.execute("SELECT 1 FROM sqlite_master WHERE name = 'follow_up_plan'"
                                ).fetchone():
            return None
        plan = self._db.execute("SELECT site, revision, plan_id, horizon_start, duration_s, "
                                "slot_s, block_s FROM follow_up_plan").fetchall()
        if not plan:
            return None
        names = ", ".join(f'"{c}"' for c in BLOCK_COLUMNS)
        held: tuple[dict, dict] = ({}, {})
        for tid, is_done, *row in self._db.execute(
                f"SELECT target_id, done, {names} FROM follow_up_blocks ORDER BY rowid"):
            kept = held[is_done]
            kept[tid] = (*kept.get(tid, ()), _block_from_row(row))
        return (Horizon(*plan[0][3:]), plan[0][2], {site: r for site, r, *_ in plan}, *held)

    def targets(self) -> list[Target]:
        """Every stored target, in submission order (none in a schema-1 file opened read-only).

        A column the file does not have yet (opened read-only) reads as the field's default.
        """
        have = {row[1] for row in self._db.execute("PRAGMA table_info(targets)")}
        columns = [c for c in TARGET_COLUMNS if c in have]
        if not columns:
            return []
        names = ", ".join(f'"{c}"' for c in columns)
        return [Target(**{c: target_from_sql(c, v) for c, v in zip(columns, row, strict=True)})
                for row in self._db.execute(f"SELECT {names} FROM targets ORDER BY rowid")]
