"""The whole node graph in one process and one SingleThreadedExecutor (``--single-process``).

Arguments are ``<executable>=<params file>`` pairs written by ``tasched-night``: each builds the
nodes that executable would run, with that file's ``/**`` parameters as overrides, so one
process holds exactly the graph the multi-process night starts. The process ends when the
global scheduler shuts the context down after the last horizon (or on SIGINT/SIGTERM).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from rclpy.node import Node
from rclpy.parameter import Parameter

from ..core.inputs import yaml_text
from ..nodes.bag_recorder import BagRecorder
from ..nodes.global_scheduler import GlobalScheduler
from ..nodes.sim_clock import SimClock
from ..nodes.site_process import site_nodes
from ..nodes.weather import Weather
from ..ros.runner import run_nodes

BUILDERS: dict[str, Callable[[list[Parameter]], list[Node]]] = {
    "tasched-bag-recorder": lambda p: [BagRecorder(parameter_overrides=p)],
    "tasched-global-scheduler": lambda p: [GlobalScheduler(parameter_overrides=p)],
    "tasched-sim-clock": lambda p: [SimClock(parameter_overrides=p)],
    "tasched-weather": lambda p: [Weather(parameter_overrides=p)],
    "tasched-site": lambda p: site_nodes(parameter_overrides=p),
}


def parameters(path: Path) -> list[Parameter]:
    """The ``/**`` block of a params file as typed parameter overrides."""
    values = yaml_text.safe_load(path.read_text())["/**"]["ros__parameters"]
    return [Parameter(k, Parameter.Type.STRING_ARRAY, v) if isinstance(v, list)
            else Parameter(k, value=v) for k, v in values.items()]


def graph(pairs: Sequence[str]) -> Callable[[], list[Node]]:
    """A factory building every process's nodes, in the order given."""
    def build() -> list[Node]:
        nodes: list[Node] = []
        for pair in pairs:
            name, _, path = pair.partition("=")
            nodes += BUILDERS[name](parameters(Path(path)))
        return nodes
    return build


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv if argv is None else argv)
    pairs = [a for a in args[1:] if "=" in a and not a.startswith("-")]
    return run_nodes(graph(pairs), [args[0]])


if __name__ == "__main__":
    raise SystemExit(main())
