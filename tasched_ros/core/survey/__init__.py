"""The survey's memory.

The ledger of plans and observations, feedback weights and the paper's metrics.
"""
