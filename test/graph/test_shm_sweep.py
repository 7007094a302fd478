"""The shared-memory sweep removes segments whose lock nobody holds, and nothing else."""

from __future__ import annotations

import fcntl
import os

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
