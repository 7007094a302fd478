"""Closing the loop (paper 3.4): missed or poor fields weigh more in the next plan.

Each missed planned observation multiplies its field's weight by ``1 + missed_boost``, each
poor-quality one by ``1 + poor_boost``, capped at ``max_weight``; a good observation resets the
weight to 1 (only what happened after a field's last good observation keeps counting). The
global MILP multiplies a field's priority by this weight (``FieldHistory.weight``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..inputs.settings import Section, setting
from ..model import ObservationRecord, Outcome
from .ledger import Ledger, lookup


@dataclass(frozen=True)
class FeedbackConfig(Section):
    missed_boost: float = setting(0.25, "weight factor - 1 per missed observation", lo=0.0,
                                  hi=10.0)
    poor_boost: float = setting(0.25, "weight factor - 1 per poor-quality observation",
                                lo=0.0, hi=10.0)
    max_weight: float = setting(4.0, "cap on a field's weight", lo=1.0, hi=1000.0)


DEFAULT_FEEDBACK = FeedbackConfig()


@dataclass(eq=False)
class WeightUpdate:
    """The fields whose weight was recomputed, their new weights, and what drove them."""

    field_ids: np.ndarray
    weights: np.ndarray
    n_good: int
    n_poor: int
    n_missed: int
    applied: bool = True


def fold_weights(old: np.ndarray, index: np.ndarray, time: np.ndarray, good: np.ndarray,
                 poor: np.ndarray, config: FeedbackConfig) -> np.ndarray:
    """New weights of the fields ``old`` given events (field index, time, good/poor/missed).

    An event that is neither good nor poor is a miss. Events at the time of a field's last
    good observation do not count against it.
    """
    n = old.shape[0]
    last_good = np.full(n, -np.inf)
    np.maximum.at(last_good, index[good], time[good])
    after = ~good & (time > last_good[index])
    n_poor = np.bincount(index[after & poor], minlength=n)
    n_missed = np.bincount(index[after & ~poor], minlength=n)
    base = np.where(np.isfinite(last_good), 1.0, old)
    factor = (1.0 + config.missed_boost) ** n_missed * (1.0 + config.poor_boost) ** n_poor
    return np.minimum(base * factor, config.max_weight)


def update_weights(ledger: Ledger, source: str | Sequence[ObservationRecord], *,
                   config: FeedbackConfig = DEFAULT_FEEDBACK,
                   replaced: Mapping[str, float] | None = None) -> WeightUpdate:
    """Fold results into the ledger's weights.

    ``source`` is either a ``plan_id`` -- each planned block counts once: good if an
    observation of it completed with ``quality_ok``, poor if one completed otherwise, missed if
    none completed; applied at most once per plan -- or records, each counting as good, poor
    (COMPLETED, not ``quality_ok``) or missed (any other outcome), applied as given.
    ``replaced``: the plans of the horizon that the plan ``source`` took over from, each with
    the instant the next one took over (:func:`~..loop.replan.in_force_until`); each one's
    blocks count up to it, what ran under it -- a poor or missed field of the night's first
    hours gains weight though a re-plan followed.
    """
    plan_id = source if isinstance(source, str) else None
    if plan_id is not None:
        if ledger.feedback_applied(plan_id):
            empty = np.zeros(0)
            return WeightUpdate(empty.astype(np.int64), empty, 0, 0, 0, applied=False)
        parts = []
        for pid, until in [*(replaced or {}).items(), (plan_id, np.inf)]:
            rows = ledger.block_results(pid)
            parts.append(tuple(c[rows[1] < until] for c in rows))
        fid, time, good, done = (np.concatenate(c) for c in zip(*parts, strict=True))
        poor = done & ~good
    else:
        fid = np.array([r.field_id for r in source], dtype=np.int64)
        time = np.array([r.end for r in source], dtype=np.float64)
        done = np.array([r.outcome == Outcome.COMPLETED for r in source], dtype=bool)
        good = done & np.array([bool(r.quality_ok) for r in source], dtype=bool)
        poor = done & ~good
    ids, index = np.unique(fid, return_inverse=True)
    stored_ids, stored = ledger.weights()
    at, hit = lookup(stored_ids, ids)
    old = np.where(hit, stored[at] if stored.size else 1.0, 1.0)
    new = fold_weights(old, index, time, good, poor, config)
    ledger.set_weights(ids, new, plan_id=plan_id)
    return WeightUpdate(ids, new, int(good.sum()), int(poor.sum()),
                        int((~good & ~poor).sum()))
