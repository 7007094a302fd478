"""The global level (paper section 4).

Scores, the MILP and its solvers, the horizon planner and the reserve candidates it ships to
sites.
"""
