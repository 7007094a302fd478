#!/usr/bin/env python3
"""How low UNO could be for a run's observations: the floor no scheduler can go below.

UNO (docs/metrics.md) is the std of the per-field observation counts over *all* survey fields,
so fields that no site can see at night in the run's horizons stay at 0 whatever the
scheduler does. Given the run's number of good observations N, the lowest std any plan could
reach puts ``min(cap_f, L)`` visits on each field, with ``cap_f`` the (site, block) candidates
the field had over the run and ``L`` the level at which they sum to N (water filling; a
relaxation: one telescope-block can serve several fields here, so the true floor is higher).

Reads ``RUN_DIR/config.json`` and ``ledger.sqlite`` (a closed run of ``tasched-simulate`` or
``tasched-experiment``); the visibility of every closed day is computed again as its plan saw
it. Prints JSON: observable and observed fields, UNO over all fields and over the observable
ones, and the floor.

Usage: uniformity_floor.py RUN_DIR [RUN_DIR ...]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from tasched_ros.core.config import from_mapping
from tasched_ros.core.loop.survey_loop import SurveyLoop
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.core.survey.metrics import good_observations, per_field_totals


def water_filled_std(caps: np.ndarray, total: float, n_fields: int) -> float:
    """Std over ``n_fields`` of the most even counts ``<= caps`` that sum to ``total``."""
    caps = np.asarray(caps, np.float64)
    if caps.sum() <= total:
        counts = caps
    else:
        low, high = 0.0, float(caps.max())
        for _ in range(100):
            level = (low + high) / 2
            low, high = (level, high) if np.minimum(caps, level).sum() <= total else (low, level)
        counts = np.minimum(caps, low)
    return float(np.std(np.concatenate([counts, np.zeros(n_fields - counts.size)])))


def floor(run: Path) -> dict:
    config = from_mapping(json.loads((run / "config.json").read_text()), str(run))
    with Ledger(run / "ledger.sqlite", read_only=True) as ledger:
        loop = SurveyLoop(config, ledger)
        days = loop.resume(config.simulation.days)
        counts, _ = per_field_totals(good_observations(ledger.observations()), loop.fields.ids)
    caps = sum((v.block_lengths() > 0).sum(axis=(0, 2)) for v in loop.visibilities)
    observable = np.asarray(caps) > 0
    return {"run": str(run), "days": days, "fields": int(counts.size),
            "observable": int(observable.sum()), "observed": int((counts > 0).sum()),
            "observations": int(counts.sum()), "uno": float(np.std(counts)),
            "uno_observable_fields": float(np.std(counts[observable])),
            "uno_floor": water_filled_std(np.asarray(caps)[observable], float(counts.sum()),
                                          int(counts.size))}


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    for run in map(Path, argv):
        print(json.dumps(floor(run)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
