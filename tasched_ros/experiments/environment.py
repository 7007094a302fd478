"""The machine and software an experiment ran on, written beside its tables."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

PACKAGES = ("tasched_ros", "numpy", "scipy", "astropy", "astropy-iers-data", "pyerfa",
            "astroplan", "PuLP", "ortools", "highspy", "matplotlib", "PyYAML", "rich")


def versions() -> dict[str, str]:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def memory_gib() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        pass
    return None


def git_revision() -> str:
    """The checkout's commit, with ``+dirty`` when tracked files differ; '' outside git."""
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here, check=True,
                             capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=here, check=True, capture_output=True, text=True,
                               timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""
    return rev + ("+dirty" if dirty else "")


def environment() -> dict[str, Any]:
    return {"platform": platform.platform(), "machine": platform.machine(),
            "processor": platform.processor(), "cpu_count": os.cpu_count(),
            "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
            "memory_gib": memory_gib(), "python": sys.version.split()[0],
            "git": git_revision(), "packages": versions()}


def environment_markdown(env: dict[str, Any]) -> str:
    packages = ", ".join(f"{k} {v}" for k, v in env["packages"].items())
    return (f"- machine: {env['platform']} ({env['machine']}), {env['cpu_count']} CPUs, "
            f"{env['memory_gib']} GiB, load average at start "
            f"{', '.join(f'{x:.1f}' for x in env['load_average'] or [])}\n"
            f"- Python {env['python']}, git {env['git'] or 'n/a'}\n- packages: {packages}\n")
