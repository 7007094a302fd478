"""ROS 2 glue of tasched_ros: environment defaults, QoS profiles, names, conversions, nodes.

Importing this package applies :mod:`tasched_ros.ros.env` (localhost discovery by default).
"""

from tasched_ros.ros import env as _env  # noqa: F401  (side effect: environment defaults)
