"""Which MILP solvers PuLP can run here, and the names ``milp.solver`` accepts for them.

Any solver ``pulp.listSolvers(onlyAvailable=True)`` lists is accepted by its PuLP name
(``PULP_CBC_CMD``, ``HiGHS``, ``HiGHS_CMD``, ``COIN_CMD``, ``GUROBI_CMD``, ...); ``cbc`` and
``highs`` stay accepted as the names earlier configurations used. ``greedy`` is not a PuLP
solver: it selects the greedy planner (:mod:`.greedy`) in place of the flow and the MILP, the
baseline experiments use it. The list is asked once per process: PuLP probes each solver's
library or binary to build it.
"""

from __future__ import annotations

from functools import cache

from ..errors import InputError

ALIASES = {"cbc": "PULP_CBC_CMD", "highs": "HiGHS"}
GREEDY = "greedy"


@cache
def available() -> tuple[str, ...]:
    import pulp

    return tuple(pulp.listSolvers(onlyAvailable=True))


def canonical(name: str, source: str = "milp.solver") -> str:
    """PuLP's name for ``name`` (or :data:`GREEDY`), else an InputError listing the accepted."""
    resolved = ALIASES.get(name, name)
    if resolved != GREEDY and resolved not in available():
        raise InputError(f"solver {name!r} is not available through PuLP here; available: "
                         f"{', '.join(available())} (aliases: "
                         f"{', '.join(f'{k}={v}' for k, v in ALIASES.items())}), or "
                         f"{GREEDY!r} for the greedy planner without a MILP",
                         source=source, value=name)
    return resolved
