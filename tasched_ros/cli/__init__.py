"""Command-line tools: offline planning and simulation (no ROS needed)."""
