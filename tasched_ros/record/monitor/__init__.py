"""``tasched-monitor``: a terminal view of what the graph is doing now, from its topics."""
