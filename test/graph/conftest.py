"""The graph tests' fixtures: the two-site test night (test/pair_night.py) and tasched-night."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import pytest
import rclpy  # noqa: F401  (the graph tests need ROS: fail loudly, never skip)
import tasched_interfaces  # noqa: F401
from pair_night import write_pair_config


@pytest.fixture(scope="module")
def pair_config(tmp_path_factory) -> Path:
    """The pair night's run config, written once per test module."""
    return write_pair_config(tmp_path_factory.mktemp("pair"))


@pytest.fixture(scope="session")
def night() -> Callable[..., list[str]]:
    """The ``tasched-night`` command line for a config and run folder (2000x sim time)."""
    executable = str(Path(sys.executable).parent / "tasched-night")

    def command(config: Path, out: Path, *extra: str) -> list[str]:
        return [executable, "--config", str(config), "--out", str(out), "--speed", "2000",
                *extra]
    return command
