"""The tests' view of a process tree, read from /proc (no psutil in the project)."""

from __future__ import annotations

import os
from pathlib import Path


def parents() -> dict[int, int]:
    """pid -> parent pid of every live process."""
    parent = {}
    for entry in filter(str.isdigit, os.listdir("/proc")):
        try:
            stat = Path("/proc", entry, "stat").read_text()
        except OSError:
            continue
        parent[int(entry)] = int(stat.rsplit(")", 1)[1].split()[1])
    return parent


def children_of(pid: int) -> list[int]:
    """Pids whose parent is ``pid``."""
    return [p for p, pp in parents().items() if pp == pid]


def descendants(pid: int) -> list[int]:
    """Every live process below ``pid``."""
    parent = parents()
    found, frontier = [], [pid]
    while frontier:
        kids = [p for p, pp in parent.items() if pp in frontier]
        found += kids
        frontier = kids
    return found
