# The ordered work list of one telescope, published latched by the site scheduler.
# A queue replaces the previous one; a driver ignores a revision lower than the one it holds.

std_msgs/Header header                    # stamp = when the queue was made
string site                               # site name
string telescope                          # telescope name within the site
string plan_id                            # SitePlan.plan_id the queue was derived from
uint32 revision                           # increases by one with every new queue for this telescope
ObservationTask[] tasks                   # in execution order; reserve tasks may follow the regular ones
