"""Child processes that each lead their own process group, stopped as a whole.

A node process may start helpers (solver threads, a re-exec by the ROS-wheels bootstrap), so
stopping sends signals to the whole group, not just the pid: SIGINT first (rclpy shuts down
cleanly), then SIGTERM and SIGKILL to whatever is left after a grace period. Children run in
their own session so a Ctrl-C in the terminal reaches only the supervisor, which then stops
them in order. ``PR_SET_PDEATHSIG`` makes a child get SIGTERM if the supervisor itself dies
(Linux ties it to the thread that started the child: start children from the main thread).
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import BinaryIO

from .prefork import ForkedProcess, fork_entry_point

_PR_SET_PDEATHSIG = 1
try:  # resolved here, in the parent: the child only calls them (no dlopen between fork and exec)
    _LIBC = ctypes.CDLL(None, use_errno=True)
    _PRCTL, _SIGNAL = _LIBC.prctl, _LIBC.signal
except (OSError, AttributeError):  # not Linux: the session still isolates the child
    _PRCTL = _SIGNAL = None
_SIG_DFL = 0


def _die_with_parent() -> None:
    """Runs in the child between fork and exec: SIGTERM when the parent goes away.

    SIGINT gets its default action back: a supervisor started in the background by a shell
    inherits SIGINT ignored and would pass that on, so the polite first stop would be lost.
    """
    if _PRCTL is not None:
        _PRCTL(_PR_SET_PDEATHSIG, int(signal.SIGTERM))
        _SIGNAL(int(signal.SIGINT), _SIG_DFL)


def child_setup(nice: int) -> None:
    """In the child before exec or main: :func:`_die_with_parent`, then ``nice`` added.

    Set here, before the child starts a thread, every thread it ever has inherits it.
    """
    _die_with_parent()
    if nice:
        os.nice(nice)


def _new_session(nice: int) -> None:
    """In a forked child: its own session (and group), then :func:`child_setup`."""
    os.setsid()
    child_setup(nice)


def process_groups() -> dict[int, list[int]]:
    """Process group id -> pids of its live (non-zombie) members, from one /proc scan."""
    groups: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path("/proc", entry, "stat").read_text()
        except OSError:
            continue
        # the fields after the parenthesised command: state ppid pgrp ...
        state, _ppid, pgrp = stat.rsplit(")", 1)[1].split()[:3]
        if state != "Z":
            groups.setdefault(int(pgrp), []).append(int(entry))
    return groups


def group_members(pgid: int) -> list[int]:
    """Pids of the live processes in process group ``pgid``."""
    return process_groups().get(pgid, [])


@dataclass
class Child:
    """One started process: its name, Popen handle and log file."""

    name: str
    proc: subprocess.Popen | ForkedProcess
    log_path: Path

    @property
    def pgid(self) -> int:
        return self.proc.pid  # a session leader's group id is its pid

    def signal_group(self, sig: int) -> None:
        try:
            os.killpg(self.pgid, sig)
        except ProcessLookupError:
            pass


@dataclass
class ProcessGroup:
    """The supervisor's children; ``stop()`` ends them all, however they behave."""

    environ: Mapping[str, str]
    log_dir: Path
    children: list[Child] = field(default_factory=list)

    def start(self, name: str, cmd: Sequence[str], env: Mapping[str, str] | None = None,
              append: bool = False, nice: int = 0) -> Child:
        """Start ``cmd`` in its own session, stdout and stderr into ``<log_dir>/<name>.log``.

        ``env`` replaces the group's environment for this child (a host of its own); with
        ``append`` the log goes on after what an earlier run of that name wrote (a restart);
        ``nice`` is added to the child's niceness (lower CPU priority).
        """
        return self._launch(name, append, lambda log: subprocess.Popen(
            list(cmd),
            env=dict(self.environ if env is None else env),
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            preexec_fn=partial(child_setup, nice),  # a resolved prctl call, nice: fork-safe
        ))

    def fork(self, name: str, cmd: Sequence[str], nice: int = 0,
             env: Mapping[str, str] | None = None) -> Child:
        """Like :meth:`start`, but fork this (already imported) interpreter: see prefork."""
        return self._launch(name, False, lambda log: fork_entry_point(
            cmd, self.environ if env is None else env, log.fileno(),
            partial(_new_session, nice)))

    def _launch(self, name: str, append: bool,
                spawn: Callable[[BinaryIO], subprocess.Popen | ForkedProcess]) -> Child:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log_path = self.log_dir / f"{name}.log"
        with open(log_path, "ab" if append else "wb") as log:
            child = Child(name, spawn(log), log_path)
        self.children.append(child)
        return child

    def exited(self) -> dict[str, int]:
        """Name -> exit status of every child that has ended."""
        return {c.name: c.proc.returncode for c in self.children if c.proc.poll() is not None}

    def forget(self, name: str) -> Child:
        """Take the ended child ``name`` off the group (before it is started again)."""
        child = next(c for c in self.children if c.name == name and c.proc.poll() is not None)
        self.children.remove(child)
        return child

    def pids(self) -> list[int]:
        return [c.proc.pid for c in self.children]

    def stop(self, grace_s: float = 5.0, children: Sequence[Child] | None = None) -> None:
        """SIGINT every group, then SIGTERM after ``grace_s``, then SIGKILL; reap all."""
        targets = list(self.children if children is None else children)
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = self._alive(targets)
            if not alive:
                return
            for child in alive:
                child.signal_group(sig)
            deadline = time.monotonic() + grace_s
            while alive and time.monotonic() < deadline:
                time.sleep(0.05)
                alive = self._alive(alive)

    @staticmethod
    def _alive(children: Sequence[Child]) -> list[Child]:
        """Children whose leader runs or whose group still has a member."""
        groups = process_groups()
        return [c for c in children if c.proc.poll() is None or c.pgid in groups]
