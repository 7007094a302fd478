"""Reserve candidates: the spare fields the global level ships with each site's plan.

The global level holds the scores, so it ranks the unplanned fields still visible at a site;
the site level (``core/site/dispatch.py``) turns them into reserve tasks for idle telescopes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import InputError
from ..model import FieldCatalog, Horizon, SchedulingBlock, Site, Visibility
from ..slots import first_slot, longest_runs, slot_time


def reserve_candidates(site: Site, planned: Sequence[SchedulingBlock], horizon: Horizon,
                       now: float, visibility: Visibility, site_index: int,
                       fields: FieldCatalog, scores: np.ndarray,
                       n_per_telescope: int, min_task_slots: int) -> list[SchedulingBlock]:
    """Fields in no block of ``planned`` visible at the site from ``now``, best score first.

    Each candidate carries its longest visible run from ``now`` as its window. ``planned`` is
    the whole plan (every site's blocks), so no reserve doubles a field planned elsewhere.

    The global level computes these (it holds the scores) and ships them as the SitePlan's
    reserve blocks; the site turns them into reserve tasks.
    """
    if n_per_telescope == 0:
        return []
    names = visibility.site_names
    if not 0 <= site_index < len(names) or names[site_index] != site.name:
        raise InputError(f"site_index does not point at site {site.name!r}",
                         source="reserve_candidates: site_index", value=site_index)
    scores = np.asarray(scores, dtype=np.float64)
    ids = visibility.field_ids
    if scores.shape != ids.shape or not np.array_equal(fields.ids, ids):
        raise InputError("scores and fields must align with visibility.field_ids",
                         source="reserve_candidates: scores", value=scores.shape)
    mask = visibility.mask[site_index].copy()
    mask[:, : first_slot(horizon, now)] = False
    lo, hi = longest_runs(mask)
    taken = np.isin(fields.ids, [b.field_id for b in planned])
    ok = ~taken & (hi - lo >= min_task_slots) & np.isfinite(scores)
    idx = np.flatnonzero(ok)
    idx = idx[np.lexsort((fields.ids[idx], -scores[idx]))][: n_per_telescope * site.n_telescopes]
    spb = horizon.slots_per_block
    return [SchedulingBlock(
        block_id=f"{site.name}/reserve/{int(fields.ids[i])}", field_id=int(fields.ids[i]),
        ra_deg=float(fields.ra_deg[i]), dec_deg=float(fields.dec_deg[i]), site=site.name,
        block_index=int(lo[i]) // spb, start=slot_time(horizon, lo[i]),
        end=slot_time(horizon, hi[i]), visible_slots=tuple(range(int(lo[i]), int(hi[i]))),
        priority=float(fields.priority[i]), score=float(scores[i])) for i in idx]
