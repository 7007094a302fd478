# tasched_ros run configuration: shared by tasched-plan, tasched-simulate and the ROS nodes.
# Every key is optional (defaults shown); unknown keys and out-of-range values are refused.
# Override any key on the command line: --set milp.time_limit_s=10
inputs:
  sites: sites/table1.yaml   # the paper's Table 1 (20 observatories, 2 telescopes each)
  site_set: n20              # n1, n2, n5, n10, n20, north_heavy_10, south_heavy_10
  fields: "1000"             # shipped field set size (50..10000) or a CSV/refimpl file path
horizon:
  start: "2026-03-20T12:00:00Z"
  hours: 24                  # long-term scheduling coverage
  slot_minutes: 5
  block_minutes: 30
visibility:
  twilight_deg: -18.0        # astronomical twilight
  min_altitude_deg: 30.0
  min_moon_separation_deg: 30.0
milp:
  # Uniformity over priority: with 0.3 / 0.1 (instead of the code defaults 1 / 1) UNO after
  # 10 days fell from 4.41 to 3.73 (20 sites x 1000 fields) and 15.23 to 12.15 (10 x 200) with
  # TAR unchanged (docs/paper-comparison.md).
  w_priority: 0.3
  rho: 0.1                   # cancels with uniformity_scale: median
  # eq. 3 squashed as s/(s + median s of the observed fields) rather than s/(1+s): with the
  # fixed centre the observed fields drift into the squash's flat tail as counts grow. With it
  # and w_airmass 0.25, day-10 UNO fell at every Table-2 size (2 x 50: 18.56 -> 15.9) at
  # median airmass within 0.09 of w_airmass 0.1 with the fixed centre (docs/results.md,
  # "Cross-day uniformity"). fixed = the previous score.
  uniformity_scale: median
  # Image quality: mean 1/airmass of a block's visible slots, 1 at the zenith. 0 = off;
  # larger weights concentrate visits on fields passing near the zenith (docs/results.md).
  w_airmass: 0.25
  # Plan only above the altitude where a moonless visit at weather.seeing_median_arcsec can
  # pass the quality cut (23.3 deg here, below the 30 deg limit: no effect). At an altitude
  # limit of 0 it took TAR from 55 % to 97 % (docs/results.md, Table 3).
  quality_floor: true
  # Which path solved each horizon is PlanStatistics.solver (docs/milp.md): the exact min-cost
  # flow ("ortools-mcf ...") without revisit windows; with min_revisit_blocks >= 2 the flow's
  # rounding ("... + rounding") when within mip_gap of the flow bound, else the PuLP MILP below.
  solver: cbc                # COIN_CMD on the CBC PuLP bundles; HiGHS, any of pulp.listSolvers
  lp_fast_path: true         # false: always solve the PuLP MILP (warm-started from the flow)
  time_limit_s: 30.0         # hard deadline of the solve: the PuLP solver is killed after it
  mip_gap: 0.001
  export: none               # lp | mps: each horizon's PuLP model to <export_dir>/<plan_id>.mps
dispatch:
  n_reserve: 2
quality:
  filter: z                  # the paper evaluates the 5-sigma depth in z
  exposure_s: 30.0
simulation:
  days: 1
  seed: 0
  weather: false
follow_up:                   # targets of opportunity (SubmitTarget): relaxed against visibility
  min_altitude_deg: 20.0
  twilight_deg: -12.0        # never above 0: no follow-up in daylight
replan:                      # automatic re-plans of the rest of a horizon (docs/operations.md)
  enabled: false             # graph only: the offline simulator keeps each horizon's first plan
  closed_after_s: 3600.0     # a site reporting no telescope that long (sim s) counts as closed
  out_of_service_after_s: 1800.0
  min_interval_s: 1800.0     # the rate limit, sim s after the last plan of the horizon
  deadline_s: 20.0           # wall s; past it the warm start (the current plan) goes out, flagged
faults:                      # random telescope faults, the same offline and in the graph
  mtbf_h: 0.0                # mean hours between failures of each telescope (0: never fails)
  mttr_h: 1.0                # mean hours to repair
