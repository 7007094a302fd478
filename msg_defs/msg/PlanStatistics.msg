# How big the global model was, how long each phase took, and how optimal the answer is.
# Mirrors tasched_ros.core.model.PlanStatistics.

# Values of `status` (== tasched_ros.core.model.SolveStatus).
uint8 OPTIMAL=0               # solver proved optimality (within its gap tolerance)
uint8 FEASIBLE=1              # feasible solution, optimality not proven
uint8 TIME_LIMIT_INCUMBENT=2  # time limit hit, best incumbent used
uint8 GREEDY_FALLBACK=3       # solver failed or timed out without incumbent; greedy plan used
uint8 INFEASIBLE=4            # model infeasible; no plan
uint8 EMPTY=5                 # nothing to schedule (no candidates)

std_msgs/Header header                    # stamp = when the plan was made
string plan_id                            # id of the global plan
uint32 n_sites                            # sites in the model
uint32 n_fields                           # fields in the catalogue considered
uint32 n_slots                            # time slots on the horizon
uint32 n_candidates                       # (site, field, block) candidates after visibility pruning
uint32 n_variables                        # decision variables in the model
uint32 n_constraints                      # constraints in the model
uint32 n_assigned                         # blocks assigned in the plan
float64 objective                         # objective value of the returned plan
float64 best_bound                        # best proven bound on the objective
float64 gap                               # max(best_bound - objective, 0) / |best_bound| (maximised)
float64 visibility_s                      # wall time computing visibility, seconds
float64 build_s                           # wall time building the model, seconds
float64 solve_s                           # wall time in the solver, seconds
string solver                             # path and version: "ortools-mcf 9.15.6755" (exact flow),
                                          # "... + rounding" (revisit windows), or the PuLP solver,
                                          # e.g. "PULP_CBC_CMD (CBC 2.10.3)", "HiGHS 1.16.0"
uint8 status                              # one of the constants above
string detail                             # solver message or fallback reason, for humans
