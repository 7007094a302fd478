"""Recorder tests: one clean recording of the hand-driven graph, shared by the modules."""

from __future__ import annotations

import pytest
import rclpy  # noqa: F401  (these tests need ROS: fail loudly, never skip)
import tasched_interfaces  # noqa: F401

from .recording import Recorded, record_graph


@pytest.fixture(scope="session")
def recorded(tmp_path_factory) -> Recorded:
    """A cleanly stopped recording of the hand-driven graph (the recorder and replay tests)."""
    return record_graph(tmp_path_factory.mktemp("graph"))
