"""YAML parsed by libyaml where PyYAML was built with it (the wheel is), else by PyYAML itself.

Every process of a night reads the run config and the site table, a site process once for
its probe and once per node; PyYAML's pure-Python parser takes 5-30 ms a file there, libyaml
about a twentieth of that, on the same documents with the same result and the same
``yaml.YAMLError`` on bad input.
"""

from __future__ import annotations

from typing import Any

import yaml

LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def safe_load(text: str) -> Any:
    """``yaml.safe_load(text)``, through :data:`LOADER`."""
    return yaml.load(text, Loader=LOADER)  # noqa: S506 -- a safe loader
