# The global scheduler's plan for one site: the blocks the site should execute on its telescopes.
# Published latched on /<site>/site_plan; a new plan_id replaces the previous plan entirely.
# Within one plan_id a higher `revision` replaces the held one mid-horizon (a target of
# opportunity added or withdrawn); a site ignores a revision not above the one it holds.

std_msgs/Header header                    # stamp = when the plan was made; frame_id unused
string site                               # site name (ROS namespace of the site, no slash)
string plan_id                            # unique id of the global plan this slice belongs to
builtin_interfaces/Time horizon_start     # first instant of the planning horizon (UTC)
builtin_interfaces/Time horizon_end       # end of the planning horizon (UTC)
float64 slot_s                            # length of one time slot, seconds (e.g. 300)
float64 block_s                           # length of one scheduling block, seconds, multiple of slot_s (e.g. 1800)
SchedulingBlock[] blocks                  # assigned blocks, ordered by start then block_id
SchedulingBlock[] reserve_blocks          # spare candidates the site may use when an assigned block cannot be observed
uint32 revision                           # 0 = the plan as solved; + 1 with every change of this plan_id's slice for the site
