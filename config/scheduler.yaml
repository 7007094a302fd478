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
  rho: 0.1
  solver: cbc                # cbc (default) or highs, both through PuLP
  lp_fast_path: true         # exact when the LP relaxation is integral; else the full MILP
  time_limit_s: 30.0
  mip_gap: 0.001
dispatch:
  n_reserve: 2
quality:
  filter: z                  # the paper evaluates the 5-sigma depth in z
  exposure_s: 30.0
simulation:
  days: 1
  seed: 0
  weather: false
