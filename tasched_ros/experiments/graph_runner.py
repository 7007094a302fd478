"""One configuration of an experiment run through the ROS node graph (``--ros``).

The same configuration as :func:`~.runner.run_offline`, executed by ``tasched-night`` -- the
global scheduler, a site process per site, the mock drivers, the simulated clock, talking over
DDS -- into the run folder that ``tasched-night`` leaves. Its metrics are read back from the
folder's ``summary.json``, which the global scheduler writes after every horizon with the same
code as the offline simulator, so an experiment's table is built the same way from either.
For the same config and seed the two runs record the same observations
(``test/experiments/test_graph_runner.py`` checks it through this module).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from ..core.errors import InputError
from ..core.survey.summary import metrics_of, read_summary
from .runner import Progress, RunResult, RunSpec

NIGHT = "tasched-night"
POLL_S = 1.0  # wall seconds between looks at the summary (the progress bar's tick)
#: Wall seconds an interrupted experiment gives its night to stop (tasched-night's own stop on
#: SIGINT: 5 s of grace, then SIGTERM, then SIGKILL for each process) before killing it.
STOP_S = 60.0


class GraphRunFailed(RuntimeError):
    """``tasched-night`` did not finish the configuration (its exit status and logs say why)."""


def run_on_graph(spec: RunSpec, folder: Path, *, base: Path | None = None,
                 extra: Sequence[str] = (), on_horizon: Progress | None = None,
                 speed: float = 2000.0) -> RunResult:
    """Run ``spec`` through ``tasched-night`` into ``folder`` (which must not hold a ledger yet).

    Refused: sampled horizons (``day_step`` > 1: a night runs consecutive horizons). Raises
    :class:`GraphRunFailed` when the night exits with a failure status.
    """
    if spec.day_step != 1:
        raise InputError(f"{spec.key!r} samples one horizon every {spec.day_step} days; the "
                         "node graph runs consecutive horizons: run it offline",
                         source="--ros", value=spec.key)
    config = spec.config(base, extra)  # refuses a bad override before any process starts
    if (folder / "ledger.sqlite").exists():
        raise InputError("holds the ledger of an earlier run; choose another --out",
                         source=str(folder), value=str(folder / "ledger.sqlite"))
    overrides = [*spec.overrides, *extra, f"simulation.days={spec.days}"]
    cmd = [str(Path(sys.executable).parent / NIGHT), "--out", str(folder), "--speed",
           str(speed), "--no-report", "--quiet",
           *(["--config", str(base)] if base is not None else []),
           *(f"--set={o}" for o in overrides)]
    folder.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    with open(folder / "tasched-night.out", "w") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT)
        with _stopped_with_us(proc):
            seen = 0
            while proc.poll() is None:
                time.sleep(POLL_S)
                seen = _tick(folder, seen, on_horizon)
    _tick(folder, seen, on_horizon)
    if proc.returncode != 0:
        raise GraphRunFailed(f"tasched-night exited with status {proc.returncode} on "
                             f"{spec.key!r}: see {folder / 'tasched-night.out'} and "
                             f"{folder / 'logs'}")
    result = RunResult(spec, folder, config, wall_s=time.perf_counter() - started)
    result.metrics = [metrics_of(e) for e in read_summary(folder)]
    stats = json.loads((folder / "plan_statistics.json").read_text())
    result.timings_s = [{"visibility": s["visibility_s"], "build": s["build_s"],
                         "solve": s["solve_s"]} for s in stats]
    return result


@contextmanager
def _stopped_with_us(proc: subprocess.Popen) -> Iterator[None]:
    """An experiment interrupted (SIGINT, or SIGTERM as from a service manager) stops its night.

    Seen: a ``tasched-experiment --ros`` ended by a signal left its tasched-night and the
    night's two dozen processes running on. The night gets SIGINT, its own orderly stop (every
    process, the ledger and the bag closed), and :data:`STOP_S` for it.
    """
    def interrupt(signum: int, _frame: object) -> None:
        raise KeyboardInterrupt(f"signal {signum}")

    on_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, interrupt) if on_main else None
    try:
        yield
    finally:
        if on_main:
            signal.signal(signal.SIGTERM, previous)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=STOP_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def _tick(folder: Path, seen: int, on_horizon: Progress | None) -> int:
    """Call ``on_horizon`` once per horizon the summary gained since ``seen``."""
    try:
        done = len(read_summary(folder))
    except (OSError, ValueError):  # being rewritten this instant: look again next time
        return seen
    for _ in range(done - seen):
        if on_horizon is not None:
            on_horizon()
    return max(seen, done)
