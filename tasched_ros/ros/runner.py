"""The ``main`` of every tasched_ros node executable.

::

    def main(args=None):
        return run_node(MyNode, args)        # or run_nodes(lambda: [a, b], args)

* applies the environment defaults (localhost discovery) before ``rclpy.init``;
* spins until Ctrl-C / SIGTERM / shutdown, then destroys the nodes and shuts rclpy down cleanly;
* turns a rejected parameter into one line on stderr naming the parameter and exit status 2.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node

from tasched_ros.ros import env
from tasched_ros.ros.params import ParameterError

EXIT_BAD_PARAMETER = 2


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Create the node with ``factory`` and spin it; return the process exit status."""
    return run_nodes(lambda: [factory()], args)


def run_nodes(factory: Callable[[], Iterable[Node]], args: Sequence[str] | None = None) -> int:
    """Build nodes with ``factory``, spin them in one MultiThreadedExecutor; the exit status."""
    argv = list(sys.argv if args is None else args)
    prog = argv[0].rsplit("/", 1)[-1] if argv else "tasched"
    env.apply_defaults()  # rcl reads the environment at init, so this is early enough
    rclpy.init(args=argv)
    nodes: list[Node] = []
    executor = MultiThreadedExecutor()
    try:
        for node in factory():
            nodes.append(node)
            executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParameterError, ParameterException) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr, flush=True)
        return EXIT_BAD_PARAMETER
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
