"""Recorder tests: two recordings of one run of the hand-driven graph, shared by the modules."""

from __future__ import annotations

import pytest
import rclpy  # noqa: F401  (these tests need ROS: fail loudly, never skip)
import tasched_interfaces  # noqa: F401

from .recording import Recorded, record_graph


@pytest.fixture(scope="session")
def recordings(tmp_path_factory) -> tuple[Recorded, Recorded]:
    """Two recordings of one run of the hand-driven graph: stopped cleanly, and SIGKILLed."""
    return record_graph(tmp_path_factory.mktemp("graph"))


@pytest.fixture(scope="session")
def recorded(recordings) -> Recorded:
    """The cleanly stopped recording (the recorder and replay tests)."""
    return recordings[0]


@pytest.fixture(scope="session")
def killed(recordings) -> Recorded:
    """The recording whose recorder was SIGKILLed (the repair tests)."""
    return recordings[1]
