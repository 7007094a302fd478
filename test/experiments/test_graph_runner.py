"""``tasched-experiment --ros``: a configuration through the node graph equals its offline run.

The graph run is a real ``tasched-night`` (processes talking over DDS); its metrics are read
back from the run folder, the offline run's come from the simulator in this process. Same
config and seed: the same observations, record by record, and the same metrics.
"""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path

import pytest
from proc_tree import descendants

from tasched_ros.core.sim.verify import compare
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.experiments.graph_runner import run_on_graph
from tasched_ros.experiments.runner import RunSpec, run_offline

pytestmark = pytest.mark.ros

#: Two sites, 50 fields, a 4 h horizon from 12:00 UTC (night at Subaru): 7 s of sim at 2000x.
SPEC = RunSpec("2x50", "2 sites x 50 fields, 4 h", ("inputs.site_set=n2", "inputs.fields=50",
                                                    "horizon.hours=4"), days=1)


def same(a: object, b: object) -> bool:
    """Equal, NaN equal to NaN (undefined metrics), in dicts too (TAR by site)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=1e-9,
                                                                 abs_tol=1e-9)
    return a == b


def test_a_configuration_through_the_graph_equals_its_offline_run(tmp_path: Path) -> None:
    ticks: list[int] = []
    graph = run_on_graph(SPEC, tmp_path / "graph", on_horizon=lambda: ticks.append(1))
    offline = run_offline(SPEC, tmp_path / "offline")
    assert ticks == [1]  # one horizon, one progress tick
    with Ledger(tmp_path / "graph" / "ledger.sqlite", read_only=True) as g, \
            Ledger(tmp_path / "offline" / "ledger.sqlite", read_only=True) as o:
        result = compare(g.observations(), o.observations())
    assert result.identical and result.n_graph > 0, result
    (ours,), (theirs,) = graph.metrics, offline.metrics
    for key, value in asdict(ours).items():
        assert same(value, asdict(theirs)[key]), key
    assert graph.timings_s[0]["solve"] >= 0.0 and (tmp_path / "graph" / "bag").is_dir()


def test_an_experiment_stopped_by_sigterm_stops_its_night(tmp_path: Path) -> None:
    """A ``--ros`` experiment ended by a signal (a service manager's stop) took its night's
    processes with it -- before 2026-12-25 they ran on, orphaned, after it exited."""
    cmd = [str(Path(sys.executable).parent / "tasched-experiment"), "table2", "--quick",
           "--ros", "--no-figures", "--quiet", "--out", str(tmp_path / "exp")]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 60.0
        night: list[int] = []
        while len(night) < 6 and time.monotonic() < deadline:  # the night and its children
            time.sleep(0.2)
            night = descendants(proc.pid)
        assert len(night) >= 6, night
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, out  # "interrupted", as on Ctrl-C
    assert [p for p in night if Path(f"/proc/{p}").exists()] == [], "the night ran on"
