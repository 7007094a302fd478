"""Which MILP solvers PuLP can run here, and the names ``milp.solver`` accepts for them.

Any solver ``pulp.listSolvers(onlyAvailable=True)`` lists is accepted by its PuLP name
(``PULP_CBC_CMD``, ``HiGHS``, ``HiGHS_CMD``, ``COIN_CMD``, ``GUROBI_CMD``, ...), and so are the
aliases ``cbc`` and ``highs``. ``greedy`` is not a PuLP solver: it selects the greedy planner
(:mod:`.greedy`) in place of the flow and the MILP, the baseline experiments use it. The list is
asked once per process: PuLP probes each solver's library or binary to build it.

``cbc`` is PuLP's ``COIN_CMD`` run on :func:`cbc_binary`: the CBC that PuLP's pinned wheel
bundles (CBC 2.10.3 for PuLP 3.3), else a ``cbc`` on the PATH. PuLP 3.3 deprecates its
``PULP_CBC_CMD`` interface (gone in PuLP 4.0, which expects CBC from ``pulp[cbc]``); running the
same binary through ``COIN_CMD`` keeps every plan the same without the warning, and keeps
working once a PuLP without the bundle finds CBC on the PATH.
"""

from __future__ import annotations

import os
import shutil
from functools import cache

from ..errors import InputError

ALIASES = {"cbc": "COIN_CMD", "highs": "HiGHS"}
GREEDY = "greedy"


@cache
def cbc_binary() -> str | None:
    """The CBC executable ``COIN_CMD`` runs: PuLP's bundled one, else ``cbc`` on the PATH."""
    from pulp.apis.coin_api import PULP_CBC_CMD

    bundled = PULP_CBC_CMD.pulp_cbc_path  # a class attribute: no deprecation warning
    if os.path.isfile(bundled) and os.access(bundled, os.X_OK):
        return bundled
    return shutil.which("cbc")


@cache
def available() -> tuple[str, ...]:
    import pulp

    names = pulp.listSolvers(onlyAvailable=True)
    if "COIN_CMD" not in names and cbc_binary() is not None:
        names.append("COIN_CMD")
    return tuple(names)


def make_solver(name: str, **kwargs):
    """``pulp.getSolver(name, **kwargs)``; ``COIN_CMD`` on :func:`cbc_binary`."""
    import pulp

    if name == "COIN_CMD":
        kwargs.setdefault("path", cbc_binary())
    return pulp.getSolver(name, **kwargs)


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
