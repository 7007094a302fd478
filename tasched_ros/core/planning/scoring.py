"""Objective coefficients of the global MILP: the paper's eqs. (1)-(3), each on a [0, 1] scale.

The three terms have unrelated units (priority points, slots, a ratio of times), so each is mapped
to [0, 1] before weighting; with that, weights 1/1/1 mean "equally important":

* priority (eq. 1): ``P_i * weight_i / max(P * weight)`` over the fields being planned, so
  the feedback weight (>= 1 for missed or poor fields) raises a field's share;
* length (eq. 2): visible slots of the block / slots per block;
* uniformity (eq. 3): ``s = rho * (t_c - t_l) / (f * T)`` with ``t_c`` the block start and
  ``t_c - t_l`` and ``T`` both in **hours** (f is a count), squashed as ``s / (1 + s)``. The
  squash keeps the order of eq. (3), is immune to one stale outlier (a max-normalisation would
  flatten every other field to ~0) and keeps ``rho`` meaningful: ``s = 1`` scores 0.5.
  A field never observed (f = 0, T = 0 or t_l unknown) scores 1, the supremum of any observed
  field, so a new field is preferred to every observed one. ``t_c < t_l`` counts as 0.
  With ``uniformity_scale: median`` the squash is centred on the observed fields' median
  score instead of ``s = 1`` (:func:`uniformity_term` says why).

A fourth term is ours, for image quality (the paper prioritises fields near the zenith, its
figure 9, without saying how): :func:`airmass_term`, the mean ``1 / airmass`` of the block's
visible slots, 1 at the zenith and 0.5 at 30 deg.

The diminishing-returns term (k-th visit of a field within one horizon is worth less) is
:func:`repeat_penalty`; it is our replacement for the paper's per-slot re-solve, see docs/milp.md.
"""

from __future__ import annotations

import numpy as np

from ..model import FieldHistory, Visibility

HOUR_S = 3600.0


def priority_term(priority: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Eq. (1) per field, scaled so the most urgent field scores 1 (all zero stays zero)."""
    p = np.asarray(priority, np.float64) * np.asarray(weight, np.float64)
    top = p.max(initial=0.0)
    return p / top if top > 0 else np.zeros_like(p)


def length_term(length: np.ndarray, slots_per_block: int) -> np.ndarray:
    """Eq. (2): fraction of the block in which the field is visible."""
    return np.asarray(length, np.float64) / float(slots_per_block)


def uniformity_term(history: FieldHistory, block_start: np.ndarray, rho: float,
                    scale: str = "fixed") -> np.ndarray:
    """Eq. (3) per (field, block), squashed to [0, 1]; never-observed fields score 1.

    ``scale`` says where the squash is steepest. ``fixed``: ``s / (1 + s)``, steepest at
    ``s = 1`` (set by ``rho``). ``median``: ``s / (s + s_med)`` with ``s_med`` the median
    eq. (3) score of the observed fields at the first block, so the field of median score gets
    0.5 on every day and at every size (``rho`` cancels). eq. (3) falls as ``1 / (f T)``, about
    the square of a field's count, so a fixed centre sits in the flat tail of the squash once
    the counts grow (every field near 0 or near 1) and its pull towards less-observed fields
    depends on the day and on the survey's size; the median centre keeps it where the fields are.
    """
    exposure_h = history.count * (history.total_s / HOUR_S)
    observed = (history.count > 0) & (exposure_h > 0) & np.isfinite(history.last_end)
    since_h = (np.asarray(block_start)[None, :] - history.last_end[:, None]) / HOUR_S
    with np.errstate(invalid="ignore", divide="ignore"):
        s = rho * np.clip(since_h, 0.0, None) / exposure_h[:, None]
        centre = 1.0
        if scale == "median" and observed.any() and s.shape[1]:
            first = np.median(np.nan_to_num(s[observed, 0], nan=0.0))
            centre = first if first > 0 else 1.0
        squashed = s / (centre + s)
    return np.where(observed[:, None], np.nan_to_num(squashed, nan=0.0), 1.0)


def airmass_term(visibility: Visibility, site: np.ndarray, field: np.ndarray,
                 block: np.ndarray) -> np.ndarray:
    """Mean ``1 / X = sin(altitude)`` (plane-parallel airmass X) of each candidate's visible slots.

    A reward in [0, 1] rather than a penalty in X: it has no unbounded tail at low altitude
    limits, and as it is never negative it never makes an observation worth less than an idle
    telescope, so it trades zenith distance against the other terms without costing TAR. The
    visibility pass takes the mean at the slot middles (``Visibility.inv_airmass``).
    """
    return visibility.inv_airmass[site, field, block]


def repeat_penalty(n_visits: int, strength: float) -> np.ndarray:
    """Value lost by the k-th visit (k = 1..n_visits): ``-strength * (1 - 1/k)``.

    Strictly decreasing marginals make the per-field value concave, so the LP spreads visits
    over fields, while the loss stays below ``strength``: a free telescope is never left idle
    for the sake of uniformity when the visit itself is worth more than ``strength``.
    """
    k = np.arange(1, n_visits + 1, dtype=np.float64)
    return -strength * (1.0 - 1.0 / k)
