"""The global MILP as sparse matrices: which field each site observes in each scheduling block.

Variables (columns), all with lower bound 0:

* ``y[s, f, b]`` integer, one per candidate triple (the paper's Y_ijs): field ``f`` visible at
  least ``min_block_slots`` slots of block ``b`` from site ``s`` with ``capacity[s, b] > 0``.
  Upper bound ``min(max_per_block[f], capacity[s, b])``: 1 for survey fields (binary, eq. 5),
  up to n telescopes at one site for a target of opportunity.
* ``z[f, k]`` continuous, k = 1..min(K_f, repeat_levels): the k-th visit of field ``f`` in this
  horizon, in [0, 1] and worth :func:`scoring.repeat_penalty` (decreasing); the last rank takes
  every further visit (upper bound ``K_f - k + 1``). Linked by ``sum_k z[f, k] = sum y[., f, .]``.
  ``K_f`` is the most visits the field could get, or ``max_visits_per_field`` if smaller -- so the
  visit cap is a bound, not an extra row. Omitted when ``w_repeat = 0`` and no cap is set.

Rows (``A_ub x <= b_ub``, ``A_eq x = b_eq``):

1. capacity: ``sum_f y[s, f, b] <= capacity[s, b]`` (telescopes available at the site);
2. field per block: ``sum_s y[s, f, b] <= max_per_block[f]`` (one site per block for a survey
   field; n telescopes at one site or split over sites for a target of opportunity);
3. visit link (equality, above);
4. revisit gap ``g = min_revisit_blocks >= 2``: ``sum y[., f, w..w+g-1] <= max_per_block[f]`` for
   every window start ``w``: two visits of a field are >= g blocks apart (replaces rows 2).

Rows that cannot bind (the sum of their variables' upper bounds is within the right-hand side)
are dropped. Without row family 4 the matrix is a network matrix (two laminar families: (s, b)
and (f, b) ⊂ f), so every LP vertex is integral and the LP *is* the MILP; the sliding windows
break that. The matrices are built on first use: the exact flow reads only the arrays, so on
its path they cost nothing (they were 0.4 of the 1.3 s of building 50 sites x 10000 fields).
Objective (maximised): ``sum c y + sum d z`` with ``c`` from :mod:`scoring`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import sparse

from ..inputs.settings import Section, setting
from ..model import FieldHistory, Visibility
from . import scoring, solver_names


@dataclass(frozen=True)
class MilpConfig(Section):
    """Objective weights, model options and solver controls of the global scheduler."""

    w_priority: float = setting(1.0, "weight of eq. (1): priority x feedback weight", lo=0.0)
    w_length: float = setting(1.0, "weight of eq. (2): visible fraction of the block", lo=0.0)
    w_uniformity: float = setting(1.0, "weight of eq. (3): squashed uniformity score", lo=0.0)
    w_airmass: float = setting(0.1, "weight of the image-quality term: mean 1/airmass "
                                   "(sin altitude) of the block's visible slots, 1 at the "
                                   "zenith; 0 = off (docs/milp.md)", lo=0.0, hi=100.0)
    rho: float = setting(1.0, "eq. (3) constant (T in hours); a score of 1 maps to 0.5", lo=0.0)
    uniformity_scale: str = setting("fixed", "centre of eq. (3)'s squash: fixed = s/(1+s); "
                                    "median = s/(s+median s of the observed fields), rho "
                                    "cancels (docs/milp.md)", choices=("fixed", "median"))
    w_repeat: float = setting(1.0, "the k-th visit of a field in the horizon loses "
                                   "w_repeat * (1 - 1/k); 0 = off", lo=0.0)
    min_block_slots: int = setting(1, "visible slots a block needs to be a candidate", lo=1)
    quality_floor: bool = setting(True, "plan a field only where a visit at the median "
                                        "seeing passes the quality cut: above the altitude "
                                        "where a dark one does, and not where the moon makes "
                                        "it poor (docs/milp.md)")
    max_visits_per_field: int = setting(0, "visits of one field per horizon; 0 = no cap", lo=0)
    min_revisit_blocks: int = setting(0, "blocks between visits of a field; 0/1 = off", lo=0)
    solver: str = setting("cbc", "PuLP solver of the MILP: any name "
                          "pulp.listSolvers(onlyAvailable=True) gives, cbc (COIN_CMD on the "
                          "CBC PuLP bundles) or highs (HiGHS); greedy = the greedy planner, "
                          "no flow and no MILP")
    lp_fast_path: bool = setting(True, "accept the min-cost flow (exact without revisit gap) "
                                       "or its rounding when within mip_gap; false = always "
                                       "run the PuLP MILP, warm-started")
    time_limit_s: float = setting(30.0, "wall-clock deadline of the solve phase", lo=0.0)
    mip_gap: float = setting(1e-3, "relative gap at which the MILP stops", lo=0.0, hi=1.0)
    threads: int = setting(1, "solver threads (1 is deterministic)", lo=1, hi=64)
    seed: int = setting(1, "solver random seed", lo=0, hi=2**31 - 1)
    repeat_levels: int = setting(4, "visit ranks with their own value; later visits all get "
                                     "the last rank's", lo=1, hi=1000)
    kill_grace_s: float = setting(0.5, "time a solver gets past the deadline before it is killed",
                                  lo=0.0, hi=30.0)
    export: str = setting("none", "write each horizon's PuLP model as <plan_id>.lp or .mps",
                          choices=("none", "lp", "mps"))
    export_dir: str = setting("", "folder of exported models ('' = the run folder's models/)")

    def __post_init__(self) -> None:
        super().__post_init__()
        solver_names.canonical(self.solver)  # refused as "milp.solver", with the list


CAPACITY, PER_BLOCK, WINDOW = 0, 1, 2


@dataclass(eq=False)
class MilpModel:
    """``max c @ x`` s.t. ``a_ub @ x <= b_ub``, ``a_eq @ x == b_eq``, ``0 <= x <= upper``.

    Columns ``[0, n_y)`` are the integer ``y`` (candidate ``i`` is ``site[i], field[i],
    block[i]``), the rest the continuous ``z`` (``z_field``, visit rank ``z_rank`` from 0).
    Row ``r`` of ``a_ub`` belongs to family ``row_family[r]`` (:data:`CAPACITY`,
    :data:`PER_BLOCK`, :data:`WINDOW`) with key ``row_key[r]`` (``site * n_blocks + block``,
    ``field * n_blocks + block``, ``field * n_windows + window start``); ``a_eq`` has one row per
    linked field, in field order. Both only name the rows of an exported model. The rows are
    derived from the arrays (:meth:`row_families`) when first read.
    """

    c: np.ndarray
    upper: np.ndarray
    site: np.ndarray
    field: np.ndarray
    block: np.ndarray
    length: np.ndarray
    z_field: np.ndarray
    z_rank: np.ndarray
    capacity: np.ndarray
    max_per_block: np.ndarray
    visit_cap: np.ndarray
    revisit_blocks: int
    site_names: tuple[str, ...]
    field_ids: np.ndarray

    @property
    def n_y(self) -> int:
        return int(self.site.shape[0])

    @property
    def n_variables(self) -> int:
        return int(self.c.shape[0])

    @property
    def n_constraints(self) -> int:
        """Rows of ``a_ub`` and ``a_eq``, counted without building them."""
        return (sum(int(self.binding(*family[1:]).sum()) for family in self.row_families())
                + self.linked_fields.shape[0])

    def row_families(self) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
        """Per family of ``<=`` rows: (family, key of each member, its column, limit per key).

        Keys are ``site * n_blocks + block``, ``field * n_blocks + block`` or ``field *
        n_windows + window start`` (every possible key has a limit; the rows of keys without
        members never bind).
        """
        nb = self.capacity.shape[1]
        all_y = np.arange(self.n_y)
        families = [(CAPACITY, self.site * nb + self.block, all_y,
                     self.capacity.ravel().astype(np.float64))]
        g = self.revisit_blocks
        if g >= 2:
            n_windows = max(nb - g + 1, 1)
            starts = self.block[:, None] - np.arange(g)[None, :]
            valid = (starts >= 0) & (starts < n_windows)
            member = np.broadcast_to(all_y[:, None], starts.shape)[valid]
            families.append((WINDOW, self.field[member] * n_windows + starts[valid], member,
                             np.repeat(self.max_per_block.astype(np.float64), n_windows)))
        else:
            families.append((PER_BLOCK, self.field * nb + self.block, all_y,
                             np.repeat(self.max_per_block.astype(np.float64), nb)))
        return families

    def binding(self, key: np.ndarray, members: np.ndarray, limit: np.ndarray) -> np.ndarray:
        """Per key: whether its members' upper bounds can exceed its limit (else no row)."""
        return np.bincount(key, weights=self.upper[members], minlength=limit.shape[0]) > limit

    @cached_property
    def inequalities(self) -> tuple[sparse.csr_matrix, np.ndarray, np.ndarray, np.ndarray]:
        """``(a_ub, b_ub, row_family, row_key)``: the binding rows of every family, by key."""
        rows, cols, rhs, families, keys = [], [], [], [], []
        n_rows = 0
        for family, key, members, limit in self.row_families():
            binding = self.binding(key, members, limit)
            keep = binding[key]
            rows.append((np.cumsum(binding) - 1 + n_rows)[key[keep]])
            cols.append(members[keep])
            rhs.append(limit[binding])
            keys.append(np.flatnonzero(binding))
            families.append(np.full(keys[-1].shape[0], family))
            n_rows += keys[-1].shape[0]
        a_ub = sparse.csr_matrix(
            (np.ones(sum(r.shape[0] for r in rows)), (np.concatenate(rows), np.concatenate(cols))),
            shape=(n_rows, self.n_variables))
        return a_ub, np.concatenate(rhs), np.concatenate(families), np.concatenate(keys)

    @property
    def a_ub(self) -> sparse.csr_matrix:
        return self.inequalities[0]

    @property
    def b_ub(self) -> np.ndarray:
        return self.inequalities[1]

    @property
    def row_family(self) -> np.ndarray:
        return self.inequalities[2]

    @property
    def row_key(self) -> np.ndarray:
        return self.inequalities[3]

    @property
    def linked_fields(self) -> np.ndarray:
        """Fields with visit-rank columns: one visit-link row each, in field order."""
        return np.flatnonzero(np.bincount(self.z_field, minlength=self.visit_cap.shape[0]))

    @cached_property
    def a_eq(self) -> sparse.csr_matrix:
        """The visit links ``sum y[., f, .] - sum_k z[f, k] = 0`` (rows 3)."""
        n_y, n_z = self.n_y, self.z_field.shape[0]
        if n_z == 0:
            return sparse.csr_matrix((0, n_y))
        linked = self.linked_fields
        row_of = np.full(self.visit_cap.shape[0], -1)
        row_of[linked] = np.arange(linked.shape[0])
        return sparse.csr_matrix(
            (np.concatenate([np.ones(n_y), -np.ones(n_z)]),
             (np.concatenate([row_of[self.field], row_of[self.z_field]]),
              np.concatenate([np.arange(n_y), n_y + np.arange(n_z)]))),
            shape=(linked.shape[0], n_y + n_z))

    @property
    def b_eq(self) -> np.ndarray:
        return np.zeros(self.a_eq.shape[0])

    @property
    def needs_branching(self) -> bool:
        """True when the LP relaxation may be fractional (revisit windows are active)."""
        return self.revisit_blocks >= 2

    def complete(self, y: np.ndarray) -> np.ndarray:
        """Full column vector for a plan ``y``: visits fill each field's z arcs in rank order."""
        visits = np.bincount(self.field, weights=y, minlength=self.visit_cap.shape[0])
        z = np.clip(visits[self.z_field] - self.z_rank, 0.0, self.upper[self.n_y:])
        return np.concatenate([y.astype(np.float64), z])

    def objective(self, y: np.ndarray) -> float:
        return float(self.c @ self.complete(y))


def build_model(visibility: Visibility, priority: np.ndarray, weight: np.ndarray,
                history: FieldHistory, capacity: np.ndarray, max_per_block: np.ndarray,
                config: MilpConfig) -> MilpModel:
    """Candidates, coefficients and bounds, vectorized; inputs already aligned and validated."""
    horizon = visibility.horizon
    nb = horizon.n_blocks
    n_fields = visibility.field_ids.shape[0]
    lengths = visibility.block_lengths()
    candidate = lengths >= config.min_block_slots
    if not (capacity > 0).all():  # in place: [site, field, block] temporaries are GiBs
        candidate &= (capacity > 0)[:, None, :]
    if not (max_per_block > 0).all():
        candidate &= (max_per_block > 0)[None, :, None]
    cell = np.flatnonzero(candidate)  # then divided: 40 % faster than a 3-d np.nonzero
    site, rest = np.divmod(cell, n_fields * nb)
    field, block = np.divmod(rest, nb)
    length = lengths.ravel()[cell].astype(np.int64)
    upper_y = np.minimum(capacity[site, block], max_per_block[field]).astype(np.float64)

    block_starts = horizon.start + horizon.block_s * np.arange(nb)
    c_y = (config.w_priority * scoring.priority_term(priority, weight)[field]
           + config.w_length * scoring.length_term(length, horizon.slots_per_block)
           + config.w_uniformity
           * scoring.uniformity_term(history, block_starts, config.rho,
                                     config.uniformity_scale)[field, block])
    if config.w_airmass > 0:
        c_y += config.w_airmass * scoring.airmass_term(visibility, site, field, block)

    fb = field * nb + block
    fb_upper = np.bincount(fb, weights=upper_y, minlength=n_fields * nb).reshape(n_fields, nb)
    possible = np.minimum(fb_upper, max_per_block[:, None]).sum(axis=1).astype(np.int64)
    visit_cap = (np.minimum(possible, config.max_visits_per_field)
                 if config.max_visits_per_field > 0 else possible)
    with_z = config.w_repeat > 0 or config.max_visits_per_field > 0
    z_count = (np.minimum(visit_cap, config.repeat_levels) if with_z
               else np.zeros(n_fields, np.int64))
    z_field = np.repeat(np.arange(n_fields), z_count)
    z_rank = np.arange(z_field.shape[0]) - np.repeat(np.cumsum(z_count) - z_count, z_count)
    last = z_rank == z_count[z_field] - 1
    upper_z = np.where(last, visit_cap[z_field] - z_rank, 1.0)
    c_z = scoring.repeat_penalty(int(z_count.max(initial=0)), config.w_repeat)[z_rank]

    return MilpModel(
        c=np.concatenate([c_y, c_z]), upper=np.concatenate([upper_y, upper_z]), site=site,
        field=field, block=block, length=length, z_field=z_field, z_rank=z_rank,
        capacity=capacity, max_per_block=max_per_block, visit_cap=visit_cap,
        revisit_blocks=config.min_revisit_blocks, site_names=tuple(visibility.site_names),
        field_ids=visibility.field_ids)

