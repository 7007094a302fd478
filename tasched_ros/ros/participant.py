"""A process's DDS participant: created once, and one at a time on the whole machine.

rmw_fastrtps creates a process's participant with its first node and destroys it with its last,
and Fast DDS gives each new participant its shared-memory ports by taking the first free port
number. That is not atomic across processes: two participants initialising in the same instant
can both take one port, and the loser's port is broken (``RTPS_TRANSPORT_SHM ... Failed init_port
... open_and_lock_file failed``): it then hears nothing that peers send it over shared memory
while UDP discovery looks healthy -- the deaf site of docs/performance.md. With
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` the transport cannot be turned off (rmw_fastrtps
installs it itself), so the creation is serialised instead: under an exclusive ``flock`` on one
file that every tasched_ros process of the machine shares, whatever its domain (the port numbers
are the same in every domain). The lock is held for the creation only: 0.1-0.2 s on a quiet
machine, 1-2.5 s while two dozen processes start on two cores, so the queue of a 20-site night
is itself 20-30 s of its start-up (docs/performance.md).

:func:`anchored` also keeps one participant for the process's whole life: a process whose first
node is a short-lived probe (``tasched-site`` reads its parameters with one) would otherwise
destroy its participant and create a second one.
"""

from __future__ import annotations

import faulthandler
import fcntl
import math
import os
import signal
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import TypeVar

from rclpy.context import Context
from rclpy.node import Node

#: Every tasched_ros process of the machine takes this lock to create its participant.
LOCK_NAME = "tasched_participant.lock"
#: Wall seconds one holder may keep the lock before a waiter creates its participant anyway
#: (with a warning): a process hung while holding it must not stop the machine's others from
#: starting. It counts from the current holder's taking it (the file's mtime, touched then), not
#: from the wait's start: a long queue of healthy holders is waited out.
LOCK_TIMEOUT_S = 30.0
#: A participant's creation (wait included) slower than this is logged.
SLOW_S = 1.0
#: Wall seconds a participant's creation may take once the lock is held; past them the process
#: is ended by its own alarm (SIGALRM), its threads' stacks in its log, and its supervisor
#: starts it again (:func:`hang_watchdog`). Seen: a site process forked into a 20-site
#: night that logged nothing and held the lock for good (the others passed it after
#: LOCK_TIMEOUT_S; the clock then waited for that site until the night timed out). A healthy
#: creation takes 0.1-4.3 s here, even while two dozen processes start on two cores.
HANG_S = 20.0

N = TypeVar("N", bound=Node)


def lock_path() -> Path:
    """Beside Fast DDS's shared-memory segments (``/dev/shm``) where there is one."""
    shm = Path("/dev/shm")
    return (shm if shm.is_dir() and os.access(shm, os.W_OK)
            else Path(tempfile.gettempdir())) / LOCK_NAME


@contextmanager
def creation_lock(timeout_s: float = LOCK_TIMEOUT_S, path: Path | None = None) -> Iterator[bool]:
    """Hold the machine-wide participant lock; yields whether it was taken (False: passed).

    Passed when one holder kept it ``timeout_s`` (or this wait began that long ago and no one
    took it since): each holder touches the file as it takes the lock.
    """
    path = lock_path() if path is None else path
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        began = time.time()
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                with suppress(OSError):  # another user's file: the timeout counts from `began`
                    os.utime(fd)
                taken = True
                break
            except BlockingIOError:
                if time.time() - max(began, os.fstat(fd).st_mtime) >= timeout_s:
                    print(f"participant lock {path} still held after {timeout_s:g} s: creating "
                          "the participant without it", file=sys.stderr, flush=True)
                    taken = False
                    break
                time.sleep(0.01)
        try:
            yield taken
        finally:
            if taken:
                fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


@contextmanager
def hang_watchdog(limit_s: float) -> Iterator[None]:
    """Within the block, a process that did not get through it in ``limit_s`` is ended.

    By the kernel, not by Python: ``alarm(2)`` with SIGALRM's default action, so a creation
    stuck in C++ that holds the GIL is ended too (a ``threading.Timer`` watchdog never ran in
    the hang it was written for). A second before, faulthandler's own C thread writes every
    thread's Python stack to stderr (``Timeout (0:00:19)!``). The status, killed by SIGALRM
    (-14), is the process's own verdict: the supervisor restarts it as one that asked
    (supervisor/restarts.py).
    """
    if signal.getsignal(signal.SIGALRM) not in (signal.SIG_DFL, None):
        yield  # someone else's alarm: not ours to take
        return
    log = _stderr_with_fd()
    if log is not None:
        faulthandler.dump_traceback_later(max(limit_s - 1.0, 0.1), file=log)
    signal.alarm(math.ceil(limit_s))
    try:
        yield
    finally:
        signal.alarm(0)
        if log is not None:
            faulthandler.cancel_dump_traceback_later()


def _stderr_with_fd():
    """The standard error stream, as faulthandler needs it: with a real file descriptor.

    A captured one (pytest's) has none; then the process's own fd 2; None if neither has one.
    """
    for stream in (sys.stderr, sys.__stderr__):
        try:
            stream.fileno()
        except (AttributeError, OSError, ValueError):
            continue
        return stream
    return None


def first_node(make: Callable[[], N], hang_s: float = HANG_S) -> N:
    """``make()`` the first node of a context (which creates its participant) under the lock.

    A creation that took over :data:`SLOW_S` in all goes to the node's log (how long it waited
    for the lock, how long it held it): on a loaded machine two dozen processes starting at
    once queue here, and that queue is start-up time. One that takes ``hang_s`` once the lock
    is held ends the process with a restart request (:func:`hang_watchdog`).
    """
    t0 = time.monotonic()
    with creation_lock():
        t1 = time.monotonic()
        with hang_watchdog(hang_s):
            node = make()
    held, waited = time.monotonic() - t1, t1 - t0
    if held + waited > SLOW_S:
        node.get_logger().info(f"participant created in {held:.2f} s after {waited:.2f} s "
                               f"waiting for {lock_path()}")
    return node


@contextmanager
def anchored(context: Context | None = None) -> Iterator[None]:
    """Create the context's participant now (under the lock) and keep it while nodes are built.

    A hidden node holds the participant until the block ends; the nodes made inside the block
    keep it from then on.
    """
    anchor = first_node(lambda: Node(
        f"_participant_{os.getpid()}", context=context, enable_rosout=False,
        start_parameter_services=False))
    try:
        yield
    finally:
        anchor.destroy_node()
