"""The settings of event-driven re-planning (``replan`` section of the run config).

They live beside the planner, below :mod:`..config`, because the run config is built from them;
what reads them is :class:`~tasched_ros.core.loop.replan.ReplanWatch` (the triggers) and the
global scheduler's re-plan (warm start, deadline).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..inputs.settings import Section, setting


@dataclass(frozen=True)
class ReplanConfig(Section):
    """When the global scheduler re-plans the rest of a horizon on its own, and how fast.

    Off by default: each horizon runs on its first plan. On, the global scheduler and the
    offline simulator re-plan alike, at the same sim instants (docs/operations.md, "Automatic
    re-plans"); ``min_interval_s`` counts from the sim instant a re-plan was decided.
    """

    enabled: bool = setting(False, "re-plan the rest of the horizon on its own when a site is "
                                   "closed, a telescope out of service or a site silent")
    closed_after_s: float = setting(3600.0, "sim seconds a site reports no telescope available "
                                            "(dome closed, or all down) before it counts as "
                                            "closed", lo=0.0, hi=86400.0)
    out_of_service_after_s: float = setting(1800.0, "sim seconds a telescope is missing from "
                                                    "its site's report (FAULT/OFFLINE) before "
                                                    "it counts as out", lo=0.0, hi=86400.0)
    on_silent: bool = setting(True, "a site marked silent (site_silent_after_s) triggers too")
    on_return: bool = setting(True, "a closed site or out telescope back in service triggers "
                                    "too (else it stays without survey blocks to the horizon "
                                    "end)")
    min_interval_s: float = setting(1800.0, "sim seconds from one plan of the horizon (the "
                                            "instant it was decided) to an automatic re-plan",
                                    lo=0.0, hi=86400.0)
    deadline_s: float = setting(20.0, "wall seconds a re-plan's solve may take (at most "
                                      "milp.time_limit_s); the warm start is sent, flagged, if "
                                      "the solver has no better plan by then", lo=0.1,
                                hi=3600.0)
    warm_start: bool = setting(True, "start the re-plan's MILP from the current plan (CBC "
                                     "warmStart); false = from the flow relaxation only")
