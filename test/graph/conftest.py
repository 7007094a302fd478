"""A two-site night small enough for tests: ALMA and Cerro Tololo, both dark 02:00-05:00 UTC.

Their longitudes differ by 3 deg, so one 3 h horizon from 2026-03-21T02:00Z is astronomical
night at both for every slot (checked with the core's visibility: telescope_time is all true).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import pytest
import rclpy  # noqa: F401  (the graph tests need ROS: fail loudly, never skip)
import tasched_interfaces  # noqa: F401
import yaml

SITES = {
    "defaults": {"n_telescopes": 2},
    "sites": [
        {"name": "alma", "label": "ALMA", "lon_deg": -67.76, "lat_deg": -23.03,
         "height_m": 5000.0},
        {"name": "cerro_tololo", "label": "Cerro Tololo", "lon_deg": -70.82,
         "lat_deg": -30.17, "height_m": 2215.0},
    ],
    "sets": {"pair": ["alma", "cerro_tololo"]},
}


def write_pair_config(folder: Path) -> Path:
    """The test night's run config (and its site table) in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    sites = folder / "sites_pair.yaml"
    sites.write_text(yaml.safe_dump(SITES, sort_keys=False))
    config = folder / "night_pair.yaml"
    config.write_text(yaml.safe_dump({
        "inputs": {"sites": str(sites), "site_set": "pair", "fields": "50"},
        "horizon": {"start": "2026-03-21T02:00:00Z", "hours": 3},
        "milp": {"time_limit_s": 10.0},
        "simulation": {"days": 1, "seed": 3},
    }, sort_keys=False))
    return config


@pytest.fixture(scope="module")
def pair_config(tmp_path_factory) -> Path:
    return write_pair_config(tmp_path_factory.mktemp("pair"))


@pytest.fixture(scope="session")
def night() -> Callable[..., list[str]]:
    """The ``tasched-night`` command line for a config and run folder (2000x sim time)."""
    executable = str(Path(sys.executable).parent / "tasched-night")

    def command(config: Path, out: Path, *extra: str) -> list[str]:
        return [executable, "--config", str(config), "--out", str(out), "--speed", "2000",
                *extra]
    return command
