"""Sweep Fast DDS shared-memory segments left behind by killed processes.

Fast DDS's shared-memory transport keeps each port and each participant segment in
``/dev/shm/fastrtps_*`` with a companion ``*_el`` lock file that its live owner holds with an
exclusive ``flock``. A SIGKILLed process leaves both behind; on a machine that runs many short
nights (tests, soak runs) they pile up (27 stale of 57 after a quarter of an hour of test runs
here), and a new participant that maps a stale port segment can log ``RTPS_TRANSPORT_SHM ...
open_and_lock_file failed``. This is what ``fastdds shm clean`` does, without needing the Fast
DDS tools: a segment whose lock nobody holds is removed. Segments younger than ``min_age_s`` are
left alone (a starting process creates the segment a moment before it locks it).

Why not turn the transport off instead: with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (this
project's rule on a shared host) rmw_fastrtps 8.4 installs its own transports and ignores an XML
profile's ``useBuiltinTransports=false`` (measured: the segments are still mapped); the XML
profile works with ``SUBNET`` inside network namespaces (see docs/deployment.md).
"""

from __future__ import annotations

import fcntl
import os
import time
from pathlib import Path

SHM_DIR = Path("/dev/shm")


def stale_segments(directory: Path = SHM_DIR, *, min_age_s: float = 10.0,
                   now: float | None = None) -> list[Path]:
    """Lock files ``fastrtps_*_el`` (older than ``min_age_s``) that no process holds."""
    now = time.time() if now is None else now
    stale = []
    for lock in sorted(directory.glob("fastrtps_*_el")):
        try:
            if now - lock.stat().st_mtime < min_age_s:
                continue
            fd = os.open(lock, os.O_RDWR)
        except OSError:
            continue  # gone meanwhile, or not ours to open
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            continue  # a live participant holds it
        else:
            fcntl.flock(fd, fcntl.LOCK_UN)
            stale.append(lock)
        finally:
            os.close(fd)
    return stale


def sweep(directory: Path = SHM_DIR, *, min_age_s: float = 10.0) -> int:
    """Remove every stale segment with its lock file; the number of segments removed."""
    removed = 0
    for lock in stale_segments(directory, min_age_s=min_age_s):
        segment = lock.with_name(lock.name[: -len("_el")])
        for path in (segment, lock):
            try:
                path.unlink()
            except FileNotFoundError:
                pass
        removed += 1
    return removed
