# One field assigned by the global scheduler to one scheduling block (SB) of one site.
# Mirrors tasched_ros.core.model.SchedulingBlock.

# Values of `mode` (== tasched_ros.core.model.Mode).
uint8 MODE_SURVEY=0           # regular survey visit
uint8 MODE_FOLLOW_UP=1        # follow-up of a submitted target (SubmitTarget service)

string block_id                           # globally unique id of this assignment
SkyField field                            # the field to observe
string site                               # site name (ROS namespace of the site, no slash)
uint32 block_index                        # index of the SB on the plan horizon, 0 = first block
builtin_interfaces/Time start             # SB start (UTC instant)
builtin_interfaces/Time end               # SB end (UTC instant), end > start
uint16[] visible_slots                    # slot indices on the plan's slot grid (slot k starts at horizon_start + k * slot_s) in which the field is observable from the site, ascending
float64 priority                          # priority the global level used for this block, >= 0
float64 score                             # objective contribution of this assignment (dimensionless)
uint8 mode                                # MODE_* constant above
string filter                             # photometric filter name, e.g. "g", "r", "i", "z"
float64 exposure_s                        # exposure time of one visit, seconds, > 0
uint8 n_telescopes                        # telescopes of the site wanted simultaneously, >= 1
