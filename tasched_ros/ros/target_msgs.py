"""SubmitTarget requests and TargetState messages <-> the core's :class:`Target`."""

from __future__ import annotations

import math

from tasched_interfaces.msg import TargetState
from tasched_interfaces.srv import SubmitTarget

from tasched_ros.core.planning.region import RegionSpec
from tasched_ros.core.survey.targets import Target
from tasched_ros.ros.timeconv import from_time_msg, to_time_msg


def target_from_request(req: SubmitTarget.Request, target_id: str) -> Target:
    """A validated request (:func:`~tasched_ros.ros.validate.target_problem`) as a Target."""
    return Target(
        target_id=target_id,
        name=req.name,
        ra_deg=float(req.ra_deg),
        dec_deg=float(req.dec_deg),
        window_start=from_time_msg(req.window_start),
        window_end=from_time_msg(req.window_end),
        priority=float(req.priority),
        duration_s=float(req.duration_s),
        filter=req.filter,
        n_telescopes=int(req.n_telescopes),
        n_visits=max(1, int(req.n_visits)),
        min_interval_s=float(req.min_interval_s),
        max_interval_s=float(req.max_interval_s),
        region=region_from_request(req),
    )


def region_from_request(req: SubmitTarget.Request) -> str:
    """The request's region as the Target keeps it ('' for a point target)."""
    if not (req.region_healpix_path or len(req.region_polygon_ra_deg)):
        return ""
    return RegionSpec(healpix_path=req.region_healpix_path,
                      polygon_ra_deg=tuple(map(float, req.region_polygon_ra_deg)),
                      polygon_dec_deg=tuple(map(float, req.region_polygon_dec_deg)),
                      max_pointings=int(req.max_pointings)).to_json()


def target_to_msg(target: Target) -> TargetState:
    return TargetState(
        target_id=target.target_id,
        name=target.name,
        state=int(target.state),
        reason=target.reason,
        sites=list(target.sites),
        block_ids=list(target.block_ids),
        start=to_time_msg(0.0 if math.isnan(target.start) else target.start),
        updated=to_time_msg(target.updated),
        n_visits=target.n_visits,
        visits_done=target.visits_done,
        covered_probability=target.covered_probability,
        pointing_ids=list(target.pointing_ids),
    )
