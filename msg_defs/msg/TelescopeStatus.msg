# State of one telescope, published by its driver on every state change and at least every 10 s
# of wall time (TELESCOPE_STATUS_QOS: reliable, transient_local, keep_last 50). `sequence` counts
# every status message of a driver run, so a subscriber can tell a missed message from a repeat.

# Values of `state`.
uint8 IDLE=0                  # ready, nothing to do
uint8 SLEWING=1               # moving to a target (includes settling)
uint8 EXPOSING=2              # taking an exposure (includes readout)
uint8 FAULT=3                 # hardware or software fault; needs an operator or set_state
uint8 OFFLINE=4               # taken out of the schedule by an operator
uint8 CLOSED=5                # dome/enclosure closed (weather, daytime); cannot observe

std_msgs/Header header                    # stamp = time of the state report
string site                               # site name
string telescope                          # telescope name within the site
uint8 state                               # one of the constants above
string current_task_id                    # task being executed, empty when none
float64 ra_deg                            # current pointing, right ascension (ICRS), degrees
float64 dec_deg                           # current pointing, declination (ICRS), degrees
float64 alt_deg                           # current pointing, altitude above horizon, degrees
float64 az_deg                            # current pointing, azimuth (north = 0, east = 90), degrees
uint64 queue_epoch                        # TelescopeQueue.epoch the driver is executing (0 = none)
uint32 queue_revision                     # TelescopeQueue.revision the driver is executing (0 = none)
uint32 sequence                           # 1 for the driver's first status, + 1 with every status it publishes
string reason                             # why the telescope is in this state (free text, for humans)
