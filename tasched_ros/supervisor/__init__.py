"""Running the whole node graph: the night supervisor and its process-group helper."""
