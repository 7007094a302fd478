# The ordered work list of one telescope, published latched by the site scheduler.
# A queue replaces the previous one. Queues are ordered by (epoch, revision): a driver takes a
# queue whose pair is greater than the one it holds and ignores any other (a stale latched copy,
# a repeat). A new epoch means the site scheduler restarted: its revisions start again at 1.

std_msgs/Header header                    # stamp = the instant this revision applies from (the fault or dome change that made it, else when it was made)
string site                               # site name
string telescope                          # telescope name within the site
string plan_id                            # SitePlan.plan_id the queue was derived from
uint64 epoch                              # start of the publishing site scheduler, wall-clock ns since the POSIX epoch; fixed for its run
uint32 revision                           # 1 for the first queue of an epoch, + 1 with every new queue for this telescope
ObservationTask[] tasks                   # in execution order; reserve tasks may follow the regular ones
