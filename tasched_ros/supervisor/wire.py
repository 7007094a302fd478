"""A host's link with latency and loss, emulated in user space between two TAP devices.

``tc netem`` needs the kernel's ``sch_netem``, which many kernels -- container hosts, minimal
builds, this project's build machines -- do not have. A private host (:mod:`.netns`) whose link
must be slow or lossy therefore hangs on the switch through two TAP devices instead of a veth
pair: ``eth0`` in the host's namespace and its switch port on the bridge. This process is the
cable between them: every Ethernet frame read from one end is dropped with probability
``loss``, else written to the other end ``delay`` later -- both directions, each on its own,
as netem on both ends of a veth does (a round trip then takes twice the delay).

The delay is constant, so each direction is a FIFO and frames keep their order. The process
runs under the real-time policy ``SCHED_FIFO`` (:func:`run_first`): at a 20-site start the
machine is full and the discovery burst is tens of thousands of frames a second per host; at
nice -10 a wire fell behind, its TAP queue overflowed (up to 13 000 frames lost on one host)
and the lost discovery traffic came back as retransmission storms that left sites deaf. It
sleeps in ``epoll`` whenever no frame is due, so it never holds a CPU it does not use. Its
loss draws are seeded.

    python -m tasched_ros.supervisor.wire HOST_NETNS SWITCH_NETNS PORT DELAY_MS LOSS_PCT SEED
"""

from __future__ import annotations

import errno
import fcntl
import os
import random
import select
import struct
import sys
import time
from collections import deque

from .netns import enter_netns

TUNSETIFF = 0x400454CA
IFF_TAP, IFF_NO_PI = 0x0002, 0x1000
FRAME_MAX = 65536


def open_tap(netns: str, device: str) -> int:
    """A non-blocking fd on the (persistent) TAP ``device`` of namespace ``netns``."""
    enter_netns(netns)  # a TAP is looked up in the caller's namespace
    fd = os.open("/dev/net/tun", os.O_RDWR | os.O_NONBLOCK)
    fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", device.encode(), IFF_TAP | IFF_NO_PI))
    return fd


class Wire:
    """Frames between two TAP fds, each delayed ``delay_s`` and lost with ``loss``."""

    def __init__(self, a: int, b: int, delay_s: float, loss: float, seed: int) -> None:
        self.delay_s, self.loss, self.rng = delay_s, loss, random.Random(seed)
        self.other = {a: b, b: a}
        self.due: dict[int, deque[tuple[float, bytes]]] = {a: deque(), b: deque()}  # per out fd
        self.poll = select.epoll()
        for fd in (a, b):
            self.poll.register(fd, select.EPOLLIN)

    def run(self) -> None:
        """Carry frames until an end goes away (its namespace deleted)."""
        while True:
            waits = [q[0][0] for q in self.due.values() if q]
            timeout = max(0.0, min(waits) - time.monotonic()) if waits else -1
            for fd, _ in self.poll.poll(timeout):
                if not self.take(fd):
                    return
            self.send_due(time.monotonic())

    def take(self, fd: int) -> bool:
        """Read every frame waiting on ``fd``; False when the device is gone."""
        now = time.monotonic()
        while True:
            try:
                frame = os.read(fd, FRAME_MAX)
            except BlockingIOError:
                return True
            except OSError as exc:
                return exc.errno == errno.EIO  # EIO: the link is down (a cut); else gone
            if not frame:
                return False
            if self.rng.random() >= self.loss:
                self.due[self.other[fd]].append((now + self.delay_s, frame))

    def send_due(self, now: float) -> None:
        for fd, queue in self.due.items():
            while queue and queue[0][0] <= now:
                frame = queue.popleft()[1]
                try:
                    os.write(fd, frame)
                except OSError:  # the port is down (a cut): the frame is lost, as on a wire
                    pass


def run_first() -> None:
    """Real-time priority (``SCHED_FIFO``); without ``CAP_SYS_NICE``, nice -10 and a warning."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except OSError as exc:
        print(f"wire: no SCHED_FIFO ({exc}); frames wait for the CPU under load", file=sys.stderr)
        try:
            os.nice(-10)
        except OSError:
            pass


def main(argv: list[str] | None = None) -> int:
    host_ns, switch_ns, port, delay_ms, loss_pct, seed = (argv or sys.argv[1:])[:6]
    run_first()
    host = open_tap(host_ns, "eth0")
    switch = open_tap(switch_ns, port)
    Wire(host, switch, float(delay_ms) / 1000.0, float(loss_pct) / 100.0, int(seed)).run()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
