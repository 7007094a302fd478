"""Sweep Fast DDS shared-memory segments left behind by killed processes.

Fast DDS's shared-memory transport keeps each port and each participant segment in
``/dev/shm/fastrtps_*`` with a companion ``*_el`` lock file that its live owner holds with an
exclusive ``flock``. A SIGKILLed process leaves both behind; on a machine that runs many short
nights (tests, soak runs) they pile up (27 stale of 57 after a quarter of an hour of test runs
here), and a new participant that maps a stale port segment can log ``RTPS_TRANSPORT_SHM ...
open_and_lock_file failed``. This is what ``fastdds shm clean`` does, without needing the Fast
DDS tools: a segment whose lock nobody holds is removed. Segments younger than ``min_age_s`` are
left alone (a starting process creates the segment a moment before it locks it).

Each port also has a named POSIX semaphore, ``sem.fastrtps_port<N>_mutex``, that a process takes
for the moment it opens the port. One killed while holding it leaves it taken for good, and
every later participant that probes port N for its own -- on that domain, the ninth and later
processes of a night -- blocks in its creation for ever: three 20-site nights in a row on
domain 190 here hung that way (up to 5 site processes each, their stacks in ``rclpy.Node``),
with ``sem.fastrtps_port54927_mutex`` reading 0. :func:`free_port_mutexes` finds a mutex taken
through ``held_s`` and frees it: the whole port goes when no one listens on it (its ``_el``
lock is free), else the mutex is released on the dead taker's behalf.

Why not turn the transport off instead: with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (this
project's rule on a shared host) rmw_fastrtps 8.4 installs its own transports and ignores an XML
profile's ``useBuiltinTransports=false`` (measured: the segments are still mapped); the XML
profile works with ``SUBNET`` inside network namespaces (see docs/deployment.md).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import fcntl
import os
import time
from functools import cache
from pathlib import Path

SHM_DIR = Path("/dev/shm")
#: Wall seconds a port mutex must read taken, sampled, to count as left by a dead taker (a live
#: one holds it while it opens the port: well under a millisecond).
MUTEX_HELD_S = 1.0
PORT_PREFIX = "fastrtps_port"


def lock_is_free(lock: Path) -> bool | None:
    """Whether no process holds ``lock`` (an ``flock``); None if it cannot be opened."""
    try:
        fd = os.open(lock, os.O_RDWR)
    except OSError:
        return None  # gone meanwhile, or not ours to open
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False  # a live participant holds it
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return True
    finally:
        os.close(fd)


def stale_segments(directory: Path = SHM_DIR, *, min_age_s: float = 10.0,
                   now: float | None = None) -> list[Path]:
    """Lock files ``fastrtps_*_el`` (older than ``min_age_s``) that no process holds."""
    now = time.time() if now is None else now
    stale = []
    for lock in sorted(directory.glob("fastrtps_*_el")):
        try:
            if now - lock.stat().st_mtime < min_age_s:
                continue
        except OSError:
            continue
        if lock_is_free(lock):
            stale.append(lock)
    return stale


@cache
def _libc() -> ctypes.CDLL:
    """The C library's named-semaphore calls (POSIX: names live in /dev/shm as ``sem.<name>``)."""
    libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
    libc.sem_open.restype = ctypes.c_void_p
    libc.sem_open.argtypes = [ctypes.c_char_p, ctypes.c_int]
    libc.sem_getvalue.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_int)]
    for call in (libc.sem_post, libc.sem_close):
        call.argtypes = [ctypes.c_void_p]
    libc.sem_unlink.argtypes = [ctypes.c_char_p]
    return libc


def _value(sem: int) -> int:
    value = ctypes.c_int(-1)
    _libc().sem_getvalue(sem, ctypes.byref(value))
    return value.value


def stuck_port_mutexes(*, prefix: str = PORT_PREFIX, held_s: float = MUTEX_HELD_S) -> list[str]:
    """Names (``<prefix><N>_mutex``) of the port mutexes that read taken throughout ``held_s``.

    Every mutex is sampled every 50 ms; one seen free once is out, so with none stuck this
    returns after the first look.
    """
    libc = _libc()
    opened = {}
    for path in SHM_DIR.glob(f"sem.{prefix}*_mutex"):
        name = path.name[len("sem."):]
        sem = libc.sem_open(f"/{name}".encode(), 0)
        if sem:
            opened[name] = sem
    try:
        deadline, taken = time.monotonic() + held_s, set(opened)
        while True:
            taken = {name for name in taken if _value(opened[name]) == 0}
            if not taken or time.monotonic() >= deadline:
                return sorted(taken)
            time.sleep(0.05)
    finally:
        for sem in opened.values():
            libc.sem_close(sem)


def free_port_mutexes(*, prefix: str = PORT_PREFIX, held_s: float = MUTEX_HELD_S) -> int:
    """Free every stuck port mutex (see the module); how many."""
    libc = _libc()
    stuck = stuck_port_mutexes(prefix=prefix, held_s=held_s)
    for name in stuck:
        port = SHM_DIR / name[: -len("_mutex")]
        lock = port.with_name(f"{port.name}_el")
        if lock_is_free(lock) is False:  # its listener lives: release only (None: no lock)
            sem = libc.sem_open(f"/{name}".encode(), 0)
            if sem:
                libc.sem_post(sem)
                libc.sem_close(sem)
            continue
        for path in (port, lock):
            path.unlink(missing_ok=True)
        libc.sem_unlink(f"/{name}".encode())
    return len(stuck)


def sweep(directory: Path = SHM_DIR, *, min_age_s: float = 10.0) -> int:
    """Remove every stale segment with its lock file; the number of segments removed.

    In :data:`SHM_DIR` stuck port mutexes are freed too (:func:`free_port_mutexes`, counted).
    """
    removed = 0
    for lock in stale_segments(directory, min_age_s=min_age_s):
        segment = lock.with_name(lock.name[: -len("_el")])
        for path in (segment, lock):
            path.unlink(missing_ok=True)
        removed += 1
    return removed + (free_port_mutexes() if directory == SHM_DIR else 0)
