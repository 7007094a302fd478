# One entry of a telescope queue: observe one field within a time window.
# Mirrors tasched_ros.core.model.ObservationTask.

# Values of `mode` (== tasched_ros.core.model.Mode, same as SchedulingBlock).
uint8 MODE_SURVEY=0           # regular survey visit
uint8 MODE_FOLLOW_UP=1        # follow-up of a submitted target

string task_id                            # unique id of the task (site scheduler assigns it)
string block_id                           # SchedulingBlock.block_id this task executes
SkyField field                            # the field to observe
string site                               # site name
string telescope                          # telescope name within the site
builtin_interfaces/Time start             # earliest start of the observation (UTC)
builtin_interfaces/Time end               # latest end of the observation (UTC); do not expose past it
bool reserve                              # true: spare task, run only when the telescope would otherwise idle
string filter                             # photometric filter name
float64 exposure_s                        # exposure time, seconds, > 0
float64 priority                          # priority of the task, >= 0
uint8 mode                                # MODE_* constant above
