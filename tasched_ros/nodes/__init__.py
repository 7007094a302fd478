"""The tasched_ros node graph: global scheduler, site schedulers, mock drivers, clock, weather."""
