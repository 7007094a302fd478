"""Bags of a night: rosbag2 bags (MCAP storage) written and read with rosbags, no rosbag2."""
