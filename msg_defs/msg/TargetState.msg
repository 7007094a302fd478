# Where one submitted target (SubmitTarget) stands. Answered by /global_scheduler/get_target_state;
# the ledger keeps it, so it survives a restart of the global scheduler.

# Values of `state`.
uint8 PENDING=0               # accepted, waiting for a horizon in which it is observable
uint8 SCHEDULED=1             # in a site plan (MODE_FOLLOW_UP block) at `sites`
uint8 OBSERVED=2              # a COMPLETED, quality-ok result of one of its tasks is in the ledger
uint8 EXPIRED=3               # its window ended without one; `reason` says why
uint8 CANCELLED=4             # withdrawn by CancelTarget; its pending tasks left the queues

string target_id                          # the id SubmitTarget returned
string name                               # SubmitTarget.name
uint8 state                               # one of the constants above
string reason                             # why it is in this state (refusal, expiry, cancel reason)
string[] sites                            # sites whose plan holds its block(s); empty unless SCHEDULED/OBSERVED
string[] block_ids                        # its SchedulingBlock ids (one per site), in the order of `sites`
builtin_interfaces/Time start             # planned start of its observation; 0 when not scheduled
builtin_interfaces/Time updated           # when the state last changed (scheduler time)
uint16 n_visits                           # visits asked (1 without cadence)
uint16 visits_done                        # COMPLETED, quality-ok visits so far (cadence)
float64 covered_probability               # region targets: probability of the observed pointings, [0, 1]; 0 otherwise
string[] pointing_ids                     # region targets: the ids of its pointings (each a target of its own), best first
