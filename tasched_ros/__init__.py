"""tasched_ros: multilevel scheduling of a distributed survey-telescope array on ROS 2."""

__version__ = "0.1.0"
