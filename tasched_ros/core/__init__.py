"""The scheduling science: plain Python and numpy, no ROS.

Nodes, command-line tools, benchmarks and experiments all drive this one engine.
"""
