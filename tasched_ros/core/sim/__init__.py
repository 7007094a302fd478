"""The offline survey simulator and the graph-vs-offline verification.

Every level runs in-process here, driven by the same core objects as the node graph.
"""
