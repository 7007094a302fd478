"""When a running horizon's books close: every site's final report is in, or waiting timed out.

A site's final report for a plan is stamped at or after the horizon end and sent once every
planned task it still queued has its result. Not later: the next 24 h horizon starts at this
one's end, where the sim clock holds until the sites have the next plan, and that plan is made
only after this horizon closed -- a final report due one slot past the end (as before
2026-12-25) was never sent, and every multi-day night waited out ``report_wall_timeout_s`` at
each horizon's end. The global level closes once every site sent one for the current plan, the
ledger holds a good result of every block those reports call completed, and no result arrived
for ``settle_s`` wall seconds. The second condition is what a restarted global scheduler needs:
the sites' final reports are latched, so it hears them at once, while the results they count
come later, re-sent from the sites' stores (seen: a scheduler killed near the horizon end closed
0.8 s after its restart, before the re-sent results, and 222 of 738 were never stored). It
stops waiting for a silent site ``report_timeout_s`` sim seconds after the end or
``report_wall_timeout_s`` wall seconds after it first saw the end (a held or stopped sim clock),
and names the missing sites.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from ..errors import InputError
from ..model import Horizon


def report_is_final(stamp: float, horizon: Horizon) -> bool:
    """A SiteReport stamped at or after its horizon's end is final: the last results are in."""
    return stamp >= horizon.end


@dataclass(frozen=True)
class Closing:
    """The decision to close; ``missing``: sites without a final report (closing on timeout)."""

    missing: tuple[str, ...] = ()

    @property
    def timed_out(self) -> bool:
        return bool(self.missing)


@dataclass(frozen=True)
class ClosingRule:
    """The waits of the module docstring, in seconds."""

    settle_s: float = 0.5
    report_timeout_s: float = 1800.0
    report_wall_timeout_s: float = 120.0

    def __post_init__(self) -> None:
        for name in ("settle_s", "report_timeout_s", "report_wall_timeout_s"):
            value = getattr(self, name)
            if not value >= 0.0:  # NaN too
                raise InputError(f"must be >= 0 seconds, not {value!r}", source=f"closing.{name}",
                                 value=value)

    def decide(self, horizon: Horizon, plan_id: str, sites: tuple[str, ...],
               reports: Mapping[str, tuple[str, float]], *, now: float, waited_wall_s: float,
               quiet_wall_s: float, unstored: Mapping[str, int] | None = None) -> Closing | None:
        """Close now (a :class:`Closing`) or keep waiting (``None``).

        ``reports``: each site's latest report as (plan_id, stamp); ``unstored``: per site, how
        many blocks its report calls completed have no good result in the ledger yet (a site
        with any is still missing); ``now``: the sim clock;
        ``waited_wall_s``: wall seconds since the end was first seen; ``quiet_wall_s``: wall
        seconds since the last result or report arrived.
        """
        if now < horizon.end:
            return None
        unstored = unstored or {}
        final = {site for site, (pid, stamp) in reports.items()
                 if pid == plan_id and report_is_final(stamp, horizon) and not unstored.get(site)}
        missing = tuple(s for s in sites if s not in final)
        if not missing and quiet_wall_s >= self.settle_s:
            return Closing()
        late = now >= horizon.end + self.report_timeout_s
        if late or waited_wall_s > self.report_wall_timeout_s:
            return Closing(missing)
        return None
