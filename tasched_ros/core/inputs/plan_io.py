"""Plans on disk: JSON for programs, CSV for spreadsheets and astronomers."""

from __future__ import annotations

import csv
import json
from dataclasses import asdict
from pathlib import Path

from ..model import GlobalPlan, PlanStatistics

BLOCK_COLUMNS = ("block_id", "site", "block_index", "start", "end", "field_id", "ra_deg",
                 "dec_deg", "priority", "score", "n_visible_slots", "mode", "filter",
                 "exposure_s", "n_telescopes")


def stats_dict(stats: PlanStatistics) -> dict[str, object]:
    d = asdict(stats)
    d["status"] = stats.status.name
    return d


def write_plan(plan: GlobalPlan, directory: Path) -> list[Path]:
    """Write ``plan.json``, ``plan.csv`` and ``stats.json`` into ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    h = plan.horizon
    doc = {
        "plan_id": plan.plan_id,
        "horizon": {"start": h.start, "duration_s": h.duration_s, "slot_s": h.slot_s,
                    "block_s": h.block_s},
        "statistics": stats_dict(plan.stats),
        "blocks": [{**asdict(b), "mode": b.mode.name} for b in plan.blocks],
    }
    paths = [directory / "plan.json", directory / "plan.csv", directory / "stats.json"]
    paths[0].write_text(json.dumps(doc, indent=1))
    with paths[1].open("w", newline="") as out:
        writer = csv.writer(out)
        writer.writerow(BLOCK_COLUMNS)
        for b in plan.blocks:
            writer.writerow((b.block_id, b.site, b.block_index, f"{b.start:.0f}", f"{b.end:.0f}",
                             b.field_id, b.ra_deg, b.dec_deg, b.priority, f"{b.score:.6g}",
                             len(b.visible_slots), b.mode.name, b.filter, b.exposure_s,
                             b.n_telescopes))
    paths[2].write_text(json.dumps(stats_dict(plan.stats), indent=1))
    return paths
