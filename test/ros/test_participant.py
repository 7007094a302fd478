"""The machine-wide participant lock really excludes other processes, and never hangs one."""

from __future__ import annotations

import multiprocessing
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
