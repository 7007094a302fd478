"""The shared-memory sweep removes segments whose lock nobody holds, and nothing else."""

from __future__ import annotations

import ctypes
import ctypes.util
import fcntl
import os

from tasched_ros.supervisor import shm
from tasched_ros.supervisor.shm import stale_segments, sweep


def make_segment(directory, name, *, age_s=60.0):
    segment, lock = directory / name, directory / f"{name}_el"
    segment.write_bytes(b"\0" * 64)
    lock.write_bytes(b"")
    past = os.path.getmtime(lock) - age_s
    os.utime(lock, (past, past))
    return segment, lock


def test_only_unlocked_old_segments_are_swept(tmp_path):
    dead = make_segment(tmp_path, "fastrtps_port7011")
    live = make_segment(tmp_path, "fastrtps_port7013")
    young = make_segment(tmp_path, "fastrtps_0123456789abcdef", age_s=0.0)
    holder = os.open(live[1], os.O_RDWR)
    fcntl.flock(holder, fcntl.LOCK_EX)  # what a running participant does
    try:
        assert stale_segments(tmp_path) == [dead[1]]
        assert sweep(tmp_path) == 1
    finally:
        os.close(holder)
    assert not dead[0].exists() and not dead[1].exists()
    assert all(p.exists() for p in (*live, *young))


def test_a_port_mutex_left_taken_is_freed_and_a_free_one_left_alone():
    """A dead taker's port mutex (value 0 for good) blocks every later participant's creation."""
    libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)  # our own: variadic
    libc.sem_open.restype = ctypes.c_void_p  # sem_open(name, O_CREAT, mode, value)
    libc.sem_close.argtypes = [ctypes.c_void_p]
    prefix = f"tasched_test{os.getpid()}_port"
    made = {}
    for port, value in ((1, 0), (2, 0), (3, 1)):  # 1: dead port; 2: its listener lives; 3: free
        name = f"{prefix}{port}_mutex"
        sem = libc.sem_open(f"/{name}".encode(), os.O_CREAT, ctypes.c_uint(0o600),
                            ctypes.c_uint(value))
        assert sem, ctypes.get_errno()
        made[port] = (name, sem)
    (shm.SHM_DIR / f"{prefix}1").write_bytes(b"\0" * 64)
    live_port, live_lock = shm.SHM_DIR / f"{prefix}2", shm.SHM_DIR / f"{prefix}2_el"
    live_port.write_bytes(b"\0" * 64)
    live_lock.write_bytes(b"")
    holder = os.open(live_lock, os.O_RDWR)
    fcntl.flock(holder, fcntl.LOCK_EX)
    try:
        assert shm.stuck_port_mutexes(prefix=prefix, held_s=0.3) == [made[1][0], made[2][0]]
        assert shm.free_port_mutexes(prefix=prefix, held_s=0.3) == 2
        assert not (shm.SHM_DIR / f"{prefix}1").exists()  # the dead port went whole
        assert not (shm.SHM_DIR / f"sem.{made[1][0]}").exists()
        assert live_port.exists() and shm._value(made[2][1]) == 1  # released, kept
        assert shm._value(made[3][1]) == 1 and shm.stuck_port_mutexes(prefix=prefix) == []
    finally:
        os.close(holder)
        for name, sem in made.values():
            libc.sem_close(sem)
            libc.sem_unlink(f"/{name}".encode())
        for path in (live_port, live_lock):
            path.unlink(missing_ok=True)
