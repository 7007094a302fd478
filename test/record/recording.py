"""A hand-driven graph (``graph_publisher.py``) and two recorders of it, run as processes.

``record_graph`` runs them on this test process's ROS domain and returns, for each recorder,
the bag folder and what the publisher sent, per topic. Both record the same run: one is
stopped cleanly with SIGINT; the other is SIGKILLed once everything was sent (and flushed:
``flush_s`` is 0.3 s here), as a crashed recorder would be.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
BIN = Path(sys.executable).parent


@dataclass(frozen=True)
class Recorded:
    bag: Path
    sent: dict[str, int]  # per topic, counted by the publisher
    recorder_status: int
    recorder_log: str


def wait_for(condition, what: str, timeout_s: float = 60.0) -> None:
    end = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < end, f"no {what} after {timeout_s:g} s"
        time.sleep(0.1)


def sent_complete(folder: Path) -> bool:
    path = folder / "sent.json"
    try:
        return "/late/result" in json.loads(path.read_text())
    except (OSError, ValueError):
        return False


def record_graph(folder: Path) -> tuple[Recorded, Recorded]:
    """(the cleanly stopped recording, the killed one) of one run of the publisher."""
    folder.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    logs = {name: open(folder / f"{name}.log", "w")  # noqa: SIM115
            for name in ("publisher", "recorder", "killed")}
    publisher = subprocess.Popen(
        [sys.executable, str(HERE / "graph_publisher.py"), str(folder), "2"],
        stdout=logs["publisher"], stderr=subprocess.STDOUT, env=env)
    recorders: dict[str, subprocess.Popen] = {}
    try:
        wait_for(lambda: (folder / "ready").exists() or publisher.poll() is not None,
                 "latched plan from the publisher")
        assert publisher.poll() is None, (folder / "publisher.log").read_text()
        for name, bag in (("recorder", "bag"), ("killed", "killed_bag")):
            recorders[name] = subprocess.Popen(
                [str(BIN / "tasched-bag-recorder"), "--ros-args", "-p",
                 f"output:={folder / bag}", "-p", "use_sim_time:=true", "-p", "flush_s:=0.3",
                 "-p", "poll_s:=0.5", "-r", f"__node:=bag_{name}"],
                stdout=logs[name], stderr=subprocess.STDOUT, env=env)
        wait_for(lambda: sent_complete(folder) or publisher.poll() is not None,
                 "complete publishing", 120.0)
        time.sleep(1.5)  # several flush periods after the last result
        recorders["killed"].send_signal(signal.SIGKILL)
        (folder / "stop").write_text("")
        assert publisher.wait(timeout=30) == 0, (folder / "publisher.log").read_text()
        time.sleep(1.0)  # the last messages in flight
        recorders["recorder"].send_signal(signal.SIGINT)
        status = {name: proc.wait(timeout=30) for name, proc in recorders.items()}
    finally:
        for proc in (publisher, *recorders.values()):
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        for log in logs.values():
            log.close()
    sent = json.loads((folder / "sent.json").read_text())
    clean, killed = (Recorded(folder / bag, sent, status[name],
                              (folder / f"{name}.log").read_text())
                     for name, bag in (("recorder", "bag"), ("killed", "killed_bag")))
    return clean, killed
