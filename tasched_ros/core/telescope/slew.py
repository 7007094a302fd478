"""Slew-time model shared by the site dispatcher (to order work) and the mock driver (to spend it).

One formula in one place so that the cost the dispatcher minimises is the time the simulated
telescope actually loses: moving ``d`` degrees costs ``d / slew_rate_deg_s + settle_s`` (no
settle when the telescope does not move) and each exposure adds ``readout_s``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..model import Telescope
from ..sky.sphere import angular_separation_deg


def slew_time_s(telescope: Telescope, distance_deg: np.ndarray | float) -> np.ndarray:
    """Seconds to move ``distance_deg`` and settle; zero for no move."""
    return _slew(np.asarray(distance_deg, dtype=np.float64), telescope.slew_rate_deg_s,
                 telescope.settle_s)


def visit_overhead_s(telescope: Telescope, distance_deg: np.ndarray | float,
                     n_exposures: int = 1) -> np.ndarray:
    """Dead time of one visit: the slew to the field plus one readout per exposure."""
    return slew_time_s(telescope, distance_deg) + n_exposures * telescope.readout_s


def slew_matrix_s(telescopes: Sequence[Telescope], from_ra: np.ndarray, from_dec: np.ndarray,
                  to_ra: np.ndarray, to_dec: np.ndarray) -> np.ndarray:
    """Slew seconds [telescope, target]; a NaN start pointing (unknown) costs nothing."""
    d = angular_separation_deg(np.asarray(from_ra)[:, None], np.asarray(from_dec)[:, None],
                             np.asarray(to_ra)[None, :], np.asarray(to_dec)[None, :])
    rate = np.array([t.slew_rate_deg_s for t in telescopes], dtype=np.float64)[:, None]
    settle = np.array([t.settle_s for t in telescopes], dtype=np.float64)[:, None]
    return np.nan_to_num(_slew(d, rate, settle), nan=0.0)


def _slew(d: np.ndarray, rate: np.ndarray | float, settle: np.ndarray | float) -> np.ndarray:
    return np.where(d > 0.0, d / rate + settle, 0.0)
