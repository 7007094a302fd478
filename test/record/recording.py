"""A hand-driven graph (``graph_publisher.py``) and the recorder, run as processes.

``record_graph`` runs both on this test process's ROS domain and returns the bag folder and
what the publisher sent, per topic. With ``kill=True`` the recorder is SIGKILLed once
everything was sent (and flushed: ``flush_s`` is 0.3 s here), as a crashed recorder would be.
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


def record_graph(folder: Path, kill: bool = False) -> Recorded:
    folder.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    pub_log = open(folder / "publisher.log", "w")  # noqa: SIM115
    rec_log = open(folder / "recorder.log", "w")  # noqa: SIM115
    publisher = subprocess.Popen([sys.executable, str(HERE / "graph_publisher.py"), str(folder)],
                                 stdout=pub_log, stderr=subprocess.STDOUT, env=env)
    recorder = None
    try:
        wait_for(lambda: (folder / "ready").exists() or publisher.poll() is not None,
                 "latched plan from the publisher")
        assert publisher.poll() is None, (folder / "publisher.log").read_text()
        recorder = subprocess.Popen(
            [str(BIN / "tasched-bag-recorder"), "--ros-args", "-p", f"output:={folder / 'bag'}",
             "-p", "use_sim_time:=true", "-p", "flush_s:=0.3", "-p", "poll_s:=0.5"],
            stdout=rec_log, stderr=subprocess.STDOUT, env=env)
        wait_for(lambda: sent_complete(folder) or publisher.poll() is not None,
                 "complete publishing", 120.0)
        if kill:
            time.sleep(1.5)  # several flush periods after the last result
            recorder.send_signal(signal.SIGKILL)
        (folder / "stop").write_text("")
        assert publisher.wait(timeout=30) == 0, (folder / "publisher.log").read_text()
        if not kill:
            time.sleep(1.0)  # the last messages in flight
            recorder.send_signal(signal.SIGINT)
        status = recorder.wait(timeout=30)
    finally:
        for proc in (publisher, recorder):
            if proc is not None and proc.poll() is None:
                proc.kill()
                proc.wait()
        pub_log.close()
        rec_log.close()
    sent = json.loads((folder / "sent.json").read_text())
    return Recorded(folder / "bag", sent, status, (folder / "recorder.log").read_text())
