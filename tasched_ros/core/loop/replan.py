"""What a replan covers: the rest of the running horizon with the telescopes still in service.

The node's Replan service and any offline replanning use these, so a replanned block lines up
with the blocks it replaces.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from ..model import Horizon, Site


def replan_horizon(horizon: Horizon, t: float) -> Horizon | None:
    """The part of ``horizon`` from the first block boundary at or after ``t``.

    Blocks keep the original grid, so a replanned block lines up with the ones it replaces;
    ``None`` when no block is left.
    """
    k = max(0, math.ceil((t - horizon.start) / horizon.block_s))
    start = horizon.block_start(k)
    if start >= horizon.end:
        return None
    return Horizon(start, horizon.end - start, horizon.slot_s, horizon.block_s)


def replan_capacity(sites: Sequence[Site], in_service: Mapping[str, int],
                    horizon: Horizon) -> np.ndarray:
    """int[site, block]: each site's telescopes in service (every one where unknown)."""
    counts = [in_service.get(s.name, s.n_telescopes) for s in sites]
    return np.repeat(np.array(counts, np.int64)[:, None], horizon.n_blocks, axis=1)
