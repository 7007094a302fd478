# Example parameters of every tasched_ros node (--ros-args --params-file config/nodes.yaml).
# Keys are /**/<node_name> so that they match the namespaced nodes (/<site>/site_scheduler,
# /<site>/<tel>/telescope_driver). Every node loads the run config named by config_file
# ('' = the shipped scheduler.yaml) with the section.key=value overrides applied.
/**:
  ros__parameters:
    use_sim_time: true
    config_file: ""
    overrides: ["inputs.site_set=n2", "inputs.fields=50"]
/**/global_scheduler:
  ros__parameters:
    autostart: true                 # managed node: false = wait unconfigured for a manager
    ledger_path: ""                 # '' = in memory
    run_dir: ""                     # '' = write no summary.json / plan_statistics.json
    days: 0                         # 0 = simulation.days
    exit_when_done: false
    report_timeout_s: 1800.0        # sim seconds to wait for final site reports
    report_wall_timeout_s: 120.0    # wall seconds to wait for them (the clock may hold)
    settle_s: 0.5                   # wall seconds without new results before closing a horizon
    replan:                         # automatic re-plans (docs/operations.md); off: offline == graph
      enabled: false
      closed_after_s: 3600.0        # sim s a site reports no telescope before it counts as closed
      out_of_service_after_s: 1800.0  # sim s a telescope is out before it counts
      min_interval_s: 1800.0        # sim s from a plan of the horizon to an automatic re-plan
      deadline_s: 20.0              # wall s of the re-plan's solve; past it the warm start, flagged
/**/sim_clock:
  ros__parameters:
    use_sim_time: false             # the clock itself runs on wall time
    speed: 1000.0                   # [0.1, 1e5] sim seconds per wall second
    rate_hz: 50.0
    start_time: ""                  # '' = first horizon start - 60 s
    end_time: ""                    # '' = last horizon end + 60 s
    days: 0
    hold_for_plans: true
    wait_for_nodes: []              # full names of the nodes to wait for on /clock
    exit_at_end: false
/**/weather:
  ros__parameters:
    sites: []                       # [] = every site of the config
/**/tasched_site:                   # tasched-site: the site scheduler + drivers of one site
  ros__parameters:
    site: subaru
    # external_drivers: [t1]       # telescopes a real driver node serves: no mock for them
/**/site_scheduler:
  ros__parameters:
    site: subaru
    deaf_after_s: 0.0               # > 0: exit 75 (restart me) after this long hearing nothing
    autostart: true                 # managed node: false = wait unconfigured for a manager
    pull_timeout_s: 2.0             # wall s a pull of the plan from the global may take
/**/telescope_driver:
  ros__parameters:
    site: subaru
    telescope: t1
    autostart: true                 # managed node: false = wait unconfigured for a manager
