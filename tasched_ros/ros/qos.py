"""Named QoS profiles of every topic in the graph (docs/interfaces.md is the prose version).

Use these constants, never ad-hoc depths, so publishers and subscribers always match::

    from tasched_ros.ros.qos import SITE_PLAN_QOS
    node.create_publisher(SitePlan, names.site_plan_topic(site), SITE_PLAN_QOS)
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def latched(depth: int = 1) -> QoSProfile:
    """Reliable + transient_local, keep_last ``depth``: the last messages reach late joiners."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def reliable_stream(depth: int) -> QoSProfile:
    """Reliable + volatile, keep_last ``depth``: every message while connected, no history."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


#: ``/<site>/site_plan`` (SitePlan), global_scheduler -> site_scheduler.
SITE_PLAN_QOS = latched()
#: ``/plan_statistics`` (PlanStatistics), global_scheduler -> anyone.
PLAN_STATISTICS_QOS = latched()
#: ``/<site>/<telescope>/queue`` (TelescopeQueue), site_scheduler -> driver; revisioned.
TELESCOPE_QUEUE_QOS = latched()
#: ... as the driver reads it: keep_last 16, so a revision superseded before the driver took it
#: still acts from its stamp, in order, as offline (seen: a re-plan's take-over queue, then a
#: dome closing's 300 sim s -- 0.15 s wall at 2000x -- later; a depth-1 reader kept only the
#: second, and the old queue's visit ran on until it). A late joiner still gets only the last:
#: the writer keeps one (transient_local replays the writer's history).
TELESCOPE_QUEUE_READER_QOS = latched(16)
#: ``/<site>/<telescope>/status`` (TelescopeStatus), driver -> site_scheduler. Depth 50, not 1:
#: IDLE, IDLE, SLEWING within a millisecond reached a depth-1 reader as SLEWING only, and a
#: site's restore must see every transition (a late joiner gets the last 50, in order).
TELESCOPE_STATUS_DEPTH = 50
TELESCOPE_STATUS_QOS = latched(TELESCOPE_STATUS_DEPTH)
#: ``/<site>/site_report`` (SiteReport), site_scheduler -> global_scheduler.
SITE_REPORT_QOS = latched()
#: ``/<site>/<telescope>/result`` (ObservationResult), driver -> site_scheduler, as readers
#: subscribe: every result while matched (a reader that was away is made whole otherwise: the
#: site's stored results, docs/operations.md).
TELESCOPE_RESULT_QOS = reliable_stream(1000)
#: ... as our drivers offer it: the same, but transient_local, so a late joiner that asks for
#: history -- the bag recorder, matched a second after the first results at 2000x (seen: a
#: bag without a site's first block) -- still gets them. Volatile readers are served as before.
TELESCOPE_RESULT_WRITER_QOS = latched(1000)
#: ``/observation_results`` (ObservationResult), site_scheduler -> global_scheduler / ledger,
#: as a reader that wants only what is sent while it is there subscribes (a progress count).
OBSERVATION_RESULTS_QOS = reliable_stream(1000)
#: ... as the site scheduler offers it and the global scheduler reads it: transient_local, so
#: results sent before the global matched the writer still reach the ledger from the writer's
#: history -- a restarted site's first results (seen: a killed site's two cut exposures,
#: reported ABORTED 20 ms after its restart, never reached the ledger), the global's own
#: restart -- and the late joiners above too. The ledger keeps each result once.
OBSERVATION_RESULTS_KEPT_QOS = latched(1000)
#: ``/<site>/conditions`` (SiteConditions), weather -> site_scheduler.
SITE_CONDITIONS_QOS = reliable_stream(10)
#: ``/global_scheduler/heartbeat`` (diagnostic_msgs/DiagnosticArray), global_scheduler -> sites.
HEARTBEAT_QOS = latched()
#: ``/diagnostics`` (diagnostic_msgs/DiagnosticArray), every node -> anyone (ROS default QoS).
DIAGNOSTICS_QOS = reliable_stream(10)
#: ``/clock`` (rosgraph_msgs/Clock) publisher of sim_clock. rclpy's own /clock subscription is
#: best effort, depth 1; a reliable publisher is compatible with it.
CLOCK_QOS = reliable_stream(1)
#: ``/sim_clock/waiting_for`` (diagnostic_msgs/DiagnosticStatus), sim_clock -> site_scheduler:
#: latched, so a site that matches it late still learns that the clock waits for it.
CLOCK_WAITING_QOS = latched()
