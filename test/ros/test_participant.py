"""The machine-wide participant lock really excludes other processes, and never hangs one."""

from __future__ import annotations

import multiprocessing
import os
import time
from pathlib import Path

from tasched_ros.ros.participant import creation_lock


def _hold(path: str, seconds: float, started) -> None:
    with creation_lock(path=Path(path)):
        started.set()
        time.sleep(seconds)


def test_a_second_process_waits_until_the_first_released_the_lock(tmp_path):
    path = tmp_path / "lock"
    ctx = multiprocessing.get_context("fork")  # a real second process, not a thread
    started = ctx.Event()
    holder = ctx.Process(target=_hold, args=(str(path), 1.0, started))
    holder.start()
    try:
        assert started.wait(30.0)
        t0 = time.monotonic()
        with creation_lock(path=path) as taken:
            waited = time.monotonic() - t0
        assert taken
        assert waited > 0.5  # held for 1 s by the other process
    finally:
        holder.join(30.0)


def _hold_then_hand_over(path: str, seconds: float, started) -> None:
    """Hold the lock ``seconds``; half-way, touch it as the next holder taking it would."""
    with creation_lock(path=Path(path)):
        started.set()
        time.sleep(seconds / 2)
        os.utime(path)
        time.sleep(seconds / 2)


def test_a_queue_of_holders_longer_than_the_timeout_is_waited_out(tmp_path):
    """The timeout is one holder's time: 20 healthy creations in a row may take 30 s and more."""
    path = tmp_path / "lock"
    ctx = multiprocessing.get_context("fork")
    started = ctx.Event()
    holder = ctx.Process(target=_hold_then_hand_over, args=(str(path), 1.6, started))
    holder.start()
    try:
        assert started.wait(30.0)
        t0 = time.monotonic()
        with creation_lock(timeout_s=1.0, path=path) as taken:
            waited = time.monotonic() - t0
        assert taken and waited > 1.2
    finally:
        holder.join(30.0)


def test_a_lock_held_too_long_is_passed_with_a_warning(tmp_path, capsys):
    path = tmp_path / "lock"
    ctx = multiprocessing.get_context("fork")
    started = ctx.Event()
    holder = ctx.Process(target=_hold, args=(str(path), 5.0, started))
    holder.start()
    try:
        assert started.wait(30.0)
        t0 = time.monotonic()
        with creation_lock(timeout_s=0.3, path=path) as taken:
            waited = time.monotonic() - t0
        assert not taken
        assert 0.3 <= waited < 3.0
        assert f"participant lock {path} still held after 0.3 s" in capsys.readouterr().err
    finally:
        holder.kill()
        holder.join(30.0)
