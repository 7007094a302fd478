"""The two-site test night: ALMA and Cerro Tololo, both dark 02:00-05:00 UTC.

Their longitudes differ by 3 deg, so one 3 h horizon from 2026-03-21T02:00Z is astronomical
night at both for every slot (checked with the core's visibility: telescope_time is all true).
Core tests run it offline and graph tests through the node graph; one table and one config
keep them on the same night, so an offline figure and a graph figure stay comparable.
"""

from __future__ import annotations

from pathlib import Path

import yaml

PAIR_SITES = {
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
    sites.write_text(yaml.safe_dump(PAIR_SITES, sort_keys=False))
    config = folder / "night_pair.yaml"
    config.write_text(yaml.safe_dump({
        "inputs": {"sites": str(sites), "site_set": "pair", "fields": "50"},
        "horizon": {"start": "2026-03-21T02:00:00Z", "hours": 3},
        "milp": {"time_limit_s": 10.0},
        "simulation": {"days": 1, "seed": 3},
    }, sort_keys=False))
    return config
