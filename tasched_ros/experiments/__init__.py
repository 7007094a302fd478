"""The paper's experiments (section 5, appendices) and baseline schedulers, rerun offline."""
