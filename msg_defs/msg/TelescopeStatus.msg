# State of one telescope, published latched by its driver on every state change (and periodically).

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
uint32 queue_revision                     # TelescopeQueue.revision the driver is executing (0 = none)
string reason                             # why the telescope is in this state (free text, for humans)
