# A site's summary of how its current plan is going, for the global scheduler.
# Published latched on /<site>/site_report after every result and on every telescope change,
# and again when none went out for report_period_s (5 s wall): the site's sign of life.
# A report stamped at or after the plan's horizon end is final; a site sends one only once
# every planned task it still queues has its result.

std_msgs/Header header                    # stamp = time of the report
string site                               # site name
string plan_id                            # SitePlan.plan_id being executed
string[] completed_block_ids              # blocks with at least one good (quality_ok) observation
string[] missed_block_ids                 # blocks whose window passed without a good observation
string[] telescopes_available             # telescopes not in FAULT / OFFLINE / CLOSED
uint32 n_blocks_planned                   # blocks in the SitePlan (excluding reserve blocks)
uint32 n_tasks_queued                     # tasks in the telescope queues of this plan
uint32 n_completed                        # results with outcome COMPLETED
uint32 n_failed                           # results with outcome FAILED
uint32 n_aborted                          # results with outcome ABORTED
uint32 n_skipped                          # results with outcome SKIPPED
