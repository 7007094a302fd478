"""Node processes forked from a supervisor that already imported the scheduling core.

Each node process of a night spends ~1.5 CPU s importing numpy, scipy, astropy and the core
before it does anything; 23 of them on two cores made start-up the longest part of a
simulated night. Forking copies the imported interpreter instead (copy-on-write), and the
child then runs exactly what the console script would: it imports the entry point named in
``setup.py`` (the ROS part, ~0.15 s) and calls ``main(argv)``, with its own environment,
session and log. rclpy is never imported before the fork: importing it starts middleware
threads, and a thread holding a lock at fork time deadlocks the child (seen: one site in
four nights hung before creating its node). :func:`fork_entry_point` refuses if it was.
"""

from __future__ import annotations

import os
import signal
import sys
import traceback
from collections.abc import Callable, Mapping, Sequence
from functools import cache
from importlib import import_module
from importlib.metadata import EntryPoint, entry_points

#: What every node process imports and no module of it starts threads: the scheduling core.
PRELOAD = ("tasched_ros.core.sim.simulator",)


def preload(modules: Sequence[str] = PRELOAD) -> None:
    """Import ``modules`` here, once, so that forked children inherit them."""
    for name in modules:
        import_module(name)


@cache  # a metadata scan of every installed distribution, once per script
def entry_point(executable: str) -> EntryPoint:
    """The console script ``executable`` (a path or a name) of an installed package."""
    name = os.path.basename(executable)
    found = entry_points(group="console_scripts", name=name)
    if not found:
        raise LookupError(f"no console script {name!r} is installed")
    return next(iter(found))


class ForkedProcess:
    """The part of :class:`subprocess.Popen` a supervisor uses, for a forked child."""

    def __init__(self, pid: int, args: Sequence[str]) -> None:
        self.pid = pid
        self.args = list(args)
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode


def fork_entry_point(cmd: Sequence[str], environ: Mapping[str, str], log_fd: int,
                     before_main: Callable[[], None]) -> ForkedProcess:
    """Run ``cmd`` (console script + arguments) in a forked child; stdout/stderr to ``log_fd``.

    ``before_main`` runs first in the child (session, parent-death signal).
    """
    script = entry_point(cmd[0])
    if "rclpy" in sys.modules:
        raise RuntimeError("rclpy was imported before forking node processes (see prefork)")
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid:
        return ForkedProcess(pid, cmd)
    status = 1
    try:
        before_main()
        devnull = os.open(os.devnull, os.O_RDONLY)
        os.dup2(devnull, 0)
        os.dup2(log_fd, 1)
        os.dup2(log_fd, 2)
        os.environ.clear()
        os.environ.update(environ)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        sys.argv = list(cmd)
        status = script.load()()  # as the console-script wrapper calls it: argv in sys.argv
    except SystemExit as exc:
        status = exc.code if isinstance(exc.code, int) else 1
    except BaseException:  # the child must never return into the supervisor's code
        traceback.print_exc()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status or 0)
