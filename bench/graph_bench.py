"""What the node-graph benches share: their command line, and the night's processes kept up.

``bench_too.py`` and ``bench_reassign.py`` each start the night's processes as ``tasched-night
--exec`` would (the same specs, params files and environment), measure from a harness node of
their own on a private ROS domain with localhost discovery, and stop the processes after each
trial. A site process that judges itself deaf exits 75 and counts on its supervisor to start
it again; :class:`BenchGraph` answers with tasched-night's own policy
(``tasched_ros/supervisor/restarts.py``) and prints every restart as it happens and with the
figures, so a figure measured across one is never taken for a quiet one.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tasched_ros.core.config import RunConfig
from tasched_ros.supervisor.night import (
    ProcessSpec,
    child_environment,
    node_command,
    process_specs,
    write_params,
)
from tasched_ros.supervisor.procgroup import ProcessGroup
from tasched_ros.supervisor.restarts import RestartPolicy


@dataclass(frozen=True)
class BenchOptions:
    """The options every graph bench takes, with that bench's defaults."""

    speeds: tuple[float, ...]
    domain_id: int
    settle_s: float
    settle_help: str
    overrides: tuple[str, ...] = ()

    def parser(self, doc: str) -> argparse.ArgumentParser:
        """The parser with the shared options; the bench adds its own before :meth:`parse`."""
        parser = argparse.ArgumentParser(description=doc.splitlines()[0])
        speeds = " and ".join(f"{s:g}" for s in self.speeds)
        parser.add_argument("--speed", type=float, action="append",
                            help=f"sim speed (repeatable; default {speeds})")
        parser.add_argument("--domain-id", type=int, default=self.domain_id)
        parser.add_argument("--settle", type=float, default=self.settle_s, help=self.settle_help)
        parser.add_argument("--set", dest="overrides", action="append", default=None,
                            help=f"config overrides (default: "
                                 f"{' '.join(self.overrides) or 'none, the shipped config'})")
        return parser

    def parse(self, parser: argparse.ArgumentParser,
              argv: Sequence[str] | None = None) -> argparse.Namespace:
        """The arguments, defaults filled in; this process's ROS confined to its domain."""
        args = parser.parse_args(argv)
        args.speed = args.speed or list(self.speeds)
        args.overrides = list(self.overrides) if args.overrides is None else args.overrides
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
        return args


@dataclass
class BenchGraph:
    """One trial's processes: started on entry, stopped on exit, restarted as tasched-night does.

    Call :meth:`keep_up` often (:meth:`wait_for` and :meth:`sleep` do) from the thread that
    entered: a child started from another thread would get SIGTERM when that thread ends
    (``procgroup``'s ``PR_SET_PDEATHSIG``).
    """

    bench: str  # the run folder's prefix, the printed lines', the harness node the clock waits for
    config: RunConfig
    overrides: Sequence[str]
    speed: float
    domain_id: int
    policy: RestartPolicy = field(default_factory=RestartPolicy)
    ended: dict[str, int] = field(default_factory=dict)  # exits not restarted: status
    t0: float = field(default_factory=time.monotonic)

    def __post_init__(self) -> None:
        self.run = Path(tempfile.mkdtemp(prefix=f"{self.bench}_{self.speed:g}x_"))
        print(f"{self.speed:g}x: the processes' logs in {self.run / 'logs'}", flush=True)
        self.group = ProcessGroup(child_environment(self.domain_id), self.run / "logs")
        self.specs: dict[str, ProcessSpec] = {
            s.name: s for s in process_specs(self.config, "", self.overrides, self.run,
                                             self.speed, watcher=f"/{self.bench}")}

    def __enter__(self) -> BenchGraph:
        try:
            for spec in self.specs.values():
                write_params(spec, self.run / "params")
                self.group.start(spec.name, node_command(spec, self.run / "params"),
                                 nice=spec.nice)
        except BaseException:
            self.group.stop(grace_s=3.0)
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.group.stop(grace_s=3.0)

    def wall(self) -> float:
        """Wall seconds since the trial began (the restarts' time base)."""
        return time.monotonic() - self.t0

    def keep_up(self) -> None:
        """Start again every ended process the restart policy allows; say so, and what ended."""
        for name, status in self.group.exited().items():
            spec = self.specs.get(name)
            if spec is not None and self.policy.allows(name, status):
                restart = self.policy.restart(
                    self.group, name, status, self.wall(),
                    lambda extra, spec=spec: self.group.start(
                        spec.name, node_command(spec, self.run / "params", extra), append=True,
                        nice=spec.nice))
                print(f"{self.bench}: RESTART at +{restart.wall_s:.1f} s: {name} "
                      f"{restart.why()}; started again (figures from here follow it)",
                      flush=True)
            elif name not in self.ended:
                self.ended[name] = status
                print(f"{self.bench}: {name} exited with status {status}, not restarted "
                      f"({self.run / 'logs' / f'{name}.log'})", flush=True)

    def restarted(self) -> int:
        """How many restarts this trial has had so far (a row measured after one says so)."""
        return len(self.policy.restarts)

    def wait_for(self, predicate: Callable[[], Any], timeout: float, what: str) -> Any:
        """``RosHarness.wait_for``, keeping the graph up while it waits."""
        from tasched_ros.ros.harness import RosHarness

        def check() -> Any:
            self.keep_up()
            return predicate()
        return RosHarness.wait_for(check, timeout, what)

    def sleep(self, seconds: float) -> None:
        """``time.sleep``, keeping the graph up meanwhile."""
        deadline = time.monotonic() + seconds
        while True:
            self.keep_up()
            left = deadline - time.monotonic()
            if left <= 0.0:
                return
            time.sleep(min(left, 0.05))

    def wait_for_first_queues(self, received: dict[tuple[str, str], list]) -> None:
        """Until every telescope has a queue (``received``: per telescope, what arrived).

        A site that never got its plan is named, and the bench measures at the others.
        """
        from tasched_ros.ros.harness import RosTimeout

        try:
            self.wait_for(lambda: all(received.values()), 300.0, "every telescope's queue")
        except RosTimeout:
            print("no queue yet at", [k for k, q in received.items() if not q], flush=True)

    def restart_lines(self) -> list[str]:
        """The trial's restarts, for the figures' heading: none is said too."""
        if not self.policy.restarts:
            return ["restarts: none"]
        return [f"restart at +{r.wall_s:.1f} s: {r.process} {r.why()} (rows marked *)"
                for r in self.policy.restarts]
