"""The scheduling science: plain Python and numpy, no ROS.

Nodes, command-line tools, benchmarks and experiments all drive this one engine. The
subpackages follow the paper's levels: ``sky`` (what is observable), ``planning`` (the global
MILP), ``site`` (telescope queues), ``telescope`` (execution), ``survey`` (ledger and metrics),
with ``inputs`` below them, ``loop`` (the per-horizon survey loop the simulator and the
``global_scheduler`` node both drive) and ``world``/``sim`` for simulation. The names below
are the public API; they load on first use, so importing one subpackage does not import them
all::

    from tasched_ros.core import Ledger, Simulator, load_run_config

    config = load_run_config(None, ["inputs.site_set=n2", "inputs.fields=100"])
    with Ledger(":memory:") as ledger:
        for day in Simulator(config, ledger).run(2):
            print(day.metrics.as_row())
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_PUBLIC = {
    # inputs and configuration
    "RunConfig": "config", "load_run_config": "config", "InputError": "errors",
    "load_sites": "inputs.sites", "load_fields": "inputs.fields", "field_set": "inputs.fields",
    # the shared model
    "Site": "model", "Telescope": "model", "FieldCatalog": "model", "Horizon": "model",
    "SchedulingBlock": "model", "GlobalPlan": "model", "ObservationTask": "model",
    "ObservationRecord": "model", "Outcome": "model", "Visibility": "model",
    # the levels
    "compute_visibility": "sky.visibility", "VisibilityConfig": "sky.visibility",
    "HorizonPlanner": "planning.horizon_planner", "plan_horizon": "planning.global_plan",
    "MilpConfig": "planning.milp", "dispatch_site": "site.dispatch",
    "DispatchConfig": "site.dispatch", "run_site": "site.site_run",
    "run_queue": "telescope.session", "TelescopeSession": "telescope.session",
    # the survey and the simulator
    "Ledger": "survey.ledger", "survey_metrics": "survey.metrics",
    "SurveyMetrics": "survey.metrics", "SurveyLoop": "loop.survey_loop",
    "Simulator": "sim.simulator",
}
__all__ = sorted(_PUBLIC)


def __getattr__(name: str) -> Any:
    """Load a public name from the module that defines it (PEP 562)."""
    if name not in _PUBLIC:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f".{_PUBLIC[name]}", __name__), name)
    globals()[name] = value
    return value
