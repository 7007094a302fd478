"""Session-wide test setup: network isolation for DDS, a private ROS domain, ROS fixtures.

* ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` always (no DDS traffic leaves the machine).
* ``ROS_DOMAIN_ID``: each pytest process (each xdist worker too) takes a domain in 1..101 (or in
  ``TASCHED_TEST_DOMAINS=LO-HI``) that no other process on this machine holds, by locking
  ``$TMPDIR/tasched_ros_domain_<id>.lock``; the lock is held until the process exits, so two
  test runs never see each other. A test that runs graphs side by side (each owning its
  ``/clock``) claims more domains the same way (``claim_ros_domain``).
* ``AMENT_PREFIX_PATH`` gains the venv prefix (``tasched_ros.ros.env``).
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; conflicts with the range

from tasched_ros.ros import env as _ros_env  # noqa: E402  (no rclpy import)

_ros_env.apply_defaults()

_DOMAIN_LOCKS = []  # one open, locked file per domain this process holds, until it exits


def _domain_range() -> range:
    """1..101, or the ids ``TASCHED_TEST_DOMAINS=LO-HI`` gives (an engineer's own range)."""
    given = os.environ.get("TASCHED_TEST_DOMAINS", "")
    if not given:
        return range(1, 102)
    lo, _, hi = given.partition("-")
    try:
        ids = range(int(lo), int(hi or lo) + 1)
    except ValueError:
        raise RuntimeError(f"TASCHED_TEST_DOMAINS={given!r}: expected LO-HI, e.g. 180-189") \
            from None
    if not ids or ids.start < 0 or ids.stop > 233:
        raise RuntimeError(f"TASCHED_TEST_DOMAINS={given!r}: ROS domain ids are 0..232")
    return ids


def _claim_domain_id() -> int:
    ids = _domain_range()
    first = os.getpid() % len(ids)
    for k in range(len(ids)):
        domain = ids[(first + k) % len(ids)]
        path = Path(tempfile.gettempdir()) / f"tasched_ros_domain_{domain}.lock"
        handle = open(path, "a+")  # noqa: SIM115  (held open for the whole session)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _DOMAIN_LOCKS.append(handle)
        return domain
    raise RuntimeError(f"no free ROS domain id in {ids.start}..{ids.stop - 1} on this machine")


os.environ["ROS_DOMAIN_ID"] = str(_claim_domain_id())


def pytest_sessionstart(session: pytest.Session) -> None:
    """Sweep what killed processes left in /dev/shm, as ``tasched-night`` does at its start.

    The harness's own participants are created in this process, outside any night: a port mutex
    left taken would hang their creation (docs/performance.md, session 9).
    """
    from tasched_ros.supervisor import shm

    shm.sweep()


def ros_required() -> bool:
    """True when missing ROS packages must fail the run rather than skip (make test, CI)."""
    return os.environ.get("TASCHED_REQUIRE_ROS") == "1" or os.environ.get("CI") == "true"


@pytest.fixture(scope="session")
def ros_domain_id() -> int:
    """The ROS domain id of this test process."""
    return int(os.environ["ROS_DOMAIN_ID"])


@pytest.fixture(scope="session")
def claim_ros_domain() -> Callable[[], int]:
    """Call it for one more ROS domain id of this process's own (held until the process exits)."""
    return _claim_domain_id


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The source checkout."""
    return Path(__file__).resolve().parent.parent
