"""The machine-wide participant lock really excludes other processes, and never hangs one."""

from __future__ import annotations

import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from tasched_ros.ros.participant import creation_lock


def _hold(path: str, seconds: float, started) -> None:
    with creation_lock(path=Path(path)):
        started.set()
        time.sleep(seconds)


def wait_behind(holder_target, seconds: float, path: Path,
                **lock_kwargs) -> tuple[bool, float]:
    """Take the lock while a real second process holds it: (taken, wall seconds waited)."""
    # a real second process, not a thread; spawned, not forked: a fork of this pytest process,
    # which has run ROS nodes, segfaulted collecting their garbage in the child (CI, once)
    ctx = multiprocessing.get_context("spawn")
    started = ctx.Event()
    holder = ctx.Process(target=holder_target, args=(str(path), seconds, started))
    holder.start()
    try:
        assert started.wait(30.0)
        t0 = time.monotonic()
        with creation_lock(path=path, **lock_kwargs) as taken:
            return taken, time.monotonic() - t0
    finally:
        holder.kill()
        holder.join(30.0)


def _hold_then_hand_over(path: str, seconds: float, started) -> None:
    """Hold the lock ``seconds``; half-way, touch it as the next holder taking it would."""
    with creation_lock(path=Path(path)):
        started.set()
        time.sleep(seconds / 2)
        os.utime(path)
        time.sleep(seconds / 2)


def test_a_second_process_waits_until_the_first_released_the_lock(tmp_path):
    taken, waited = wait_behind(_hold, 1.0, tmp_path / "lock")
    assert taken
    assert waited > 0.5  # held for 1 s by the other process


def test_a_queue_of_holders_longer_than_the_timeout_is_waited_out(tmp_path):
    """The timeout is one holder's time: 20 healthy creations in a row may take 30 s and more."""
    taken, waited = wait_behind(_hold_then_hand_over, 1.6, tmp_path / "lock", timeout_s=1.0)
    assert taken and waited > 1.2


def test_a_lock_held_too_long_is_passed_with_a_warning(tmp_path, capsys):
    path = tmp_path / "lock"
    taken, waited = wait_behind(_hold, 5.0, path, timeout_s=0.3)
    assert not taken
    assert 0.3 <= waited < 3.0
    assert f"participant lock {path} still held after 0.3 s" in capsys.readouterr().err


HUNG_CREATION = """
import ctypes
from tasched_ros.ros.participant import first_node
first_node(lambda: ctypes.PyDLL(None).sleep(60), hang_s=1.0)  # blocks holding the GIL
print("returned")
"""


def test_a_creation_that_hangs_holding_the_gil_is_ended_by_the_process_alarm():
    """No Python runs while the hang holds the GIL: the kernel's alarm ends it, stacks logged."""
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-c", HUNG_CREATION], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == -signal.SIGALRM, proc.stdout + proc.stderr
    assert time.monotonic() - t0 < 30  # not the 60 s sleep
    assert "returned" not in proc.stdout
    assert "Timeout (0:00:00" in proc.stderr and "in <lambda>" in proc.stderr  # its stack
