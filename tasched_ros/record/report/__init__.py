"""``tasched-report``: a self-contained HTML report of a run folder, with the paper's figures."""
