"""The ``main`` of every tasched_ros node executable.

::

    def main(args=None):
        return run_node(MyNode, args)        # or run_nodes(lambda: [a, b], args)

* applies the environment defaults (localhost discovery) before ``rclpy.init``;
* spins until Ctrl-C / SIGTERM / shutdown, then releases the nodes (closes their ledgers,
  files, journals), destroys their entities within :data:`TEARDOWN_S` and ends the process
  with its status (:func:`tear_down`);
* turns a rejected parameter into one line on stderr naming the parameter and exit status 2;
* exits with :data:`~tasched_ros.ros.liveness.EXIT_RESTART` (75) when a node asked for a
  restart (:func:`request_restart`: it judged its own participant dead);
* survives an exception escaping a callback: it is logged with its traceback, counted
  (:func:`callback_errors`, shown as ``callback_errors`` in every node's diagnostics) and the
  executor spins on. This is the last line of defence: nodes validate what they receive first
  (:mod:`tasched_ros.ros.validate`), so a malformed message never gets this far.
"""

from __future__ import annotations

import os
import sys
import threading
import traceback
from collections.abc import Callable, Iterable, Sequence
from typing import NoReturn, Protocol, runtime_checkable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from tasched_ros.ros import env
from tasched_ros.ros.liveness import EXIT_RESTART
from tasched_ros.ros.params import ParameterError
from tasched_ros.ros.participant import anchored

EXIT_BAD_PARAMETER = 2
#: Wall seconds a process that asked for a restart gets to shut down before it is ended hard.
RESTART_GRACE_S = 10.0
#: Wall seconds a stopping process gives the destruction of its DDS entities, once its nodes
#: have released what they hold. Each destroyed entity is announced to every other participant
#: (rmw's graph message and Fast DDS's discovery), so when a whole 20-site graph stops at once
#: the announcements cross: the processes blocked in Fast DDS's shared-memory pushes and timer
#: joins, and 13 of 24 outlived the supervisor's SIGINT and SIGTERM graces (5 s each) to be
#: SIGKILLed, 10.8 s after the night's end (docs/performance.md, session 16). Alone, a process
#: tears down well within it (the 2-site night stops in 0.8 s).
TEARDOWN_S = 3.0
_errors = [0]  # exceptions that escaped a callback in this process
_restart: list[str] = []  # why this process asked for a restart (empty: it did not)


def callback_errors() -> int:
    """How many exceptions escaped a callback of this process (each was logged)."""
    return _errors[0]


def request_restart(context, reason: str) -> None:
    """Shut this process down so that it exits with ``EXIT_RESTART``: its supervisor restarts it.

    A participant that hears nothing may also hang in its own shutdown, so the process is
    ended with the same status after ``RESTART_GRACE_S`` whatever happens.
    """
    if not _restart:
        print(f"requesting a restart (exit status {EXIT_RESTART}): {reason}", file=sys.stderr,
              flush=True)
        exit_after(RESTART_GRACE_S, EXIT_RESTART)
    _restart.append(reason)
    rclpy.try_shutdown(context=context)


def end(status: int, why: str = "") -> NoReturn:
    """End the process now with ``status``: standard output and error flushed, nothing else.

    Not through the interpreter's exit: once the nodes are released and destroyed nothing is
    left to save, and what that exit still ran once held a bag recorder past the supervisor's
    SIGTERM grace (status -15 after "bag closed", 1 of 10 netns nights, session 16).
    """
    if why:
        print(why, file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


def exit_after(seconds: float, status: int) -> None:
    """End the process with ``status`` in ``seconds`` unless it has ended by then.

    A daemon timer: it needs the GIL, which the destroy calls give back between entities.
    """
    backstop = threading.Timer(
        seconds, end, (status, f"ended with status {status} after {seconds:g} s of shutdown"))
    backstop.daemon = True
    backstop.start()


@runtime_checkable
class Releasable(Protocol):
    """A node that holds something to close before its DDS entities go (a ledger, a bag)."""

    def release(self) -> None: ...


def tear_down(nodes: Sequence[Node], status: int) -> NoReturn:
    """Release every node, destroy the nodes and rclpy within :data:`TEARDOWN_S`, then end.

    What must survive (ledgers, journals, the bag) is closed first, all nodes' before any
    node's entities; should the destruction outlast :data:`TEARDOWN_S`, the process ends with
    ``status`` anyway, as it would have (its supervisor's shared-memory sweep removes the
    segments a process leaves: ``supervisor/shm.py``). Either way it ends here (:func:`end`).
    """
    for node in nodes:
        if isinstance(node, Releasable):
            node.release()
    exit_after(TEARDOWN_S, status)
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown()
    end(status)


def exit_status(exc: BaseException) -> int:
    """The status Python would exit with for ``exc`` escaping ``main`` (its traceback printed)."""
    if isinstance(exc, SystemExit):
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    traceback.print_exception(exc)
    return 1


def spin_through_errors(executor: Executor, prog: str) -> None:
    """Spin until shutdown; an exception out of a callback is logged, counted, survived."""
    while True:
        try:
            executor.spin()
            return
        except (KeyboardInterrupt, ExternalShutdownException, ParameterError, ParameterException):
            raise
        except Exception as exc:  # noqa: BLE001  (any callback bug: the node must live on)
            if not executor.context.ok():  # shut down meanwhile (e.g. a restart request)
                return
            _errors[0] += 1
            print(
                f"{prog}: error in a callback (#{_errors[0]}, node keeps running): "
                f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}",
                file=sys.stderr,
                flush=True,
            )


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> NoReturn:
    """Create the node with ``factory`` and spin it until the process ends (:func:`run_nodes`)."""
    return run_nodes(lambda: [factory()], args)


def run_nodes(factory: Callable[[], Iterable[Node]],
              args: Sequence[str] | None = None) -> NoReturn:
    """Build nodes with ``factory``, spin them in one SingleThreadedExecutor; end the process.

    One thread is enough because no callback of ours waits for another one (a goal awaits sim
    time as a coroutine: docs/interfaces.md, driver rule 12; the ledger and the results store
    have threads of their own), and it is cheaper: a MultiThreadedExecutor hands every
    callback to a pool thread and wakes again, and in a 20-site night at 10000x the graph
    took 9 % more CPU with it and every one of four nights took longer (docs/performance.md,
    session 11). Under the GIL a pool bought no parallelism worth that.
    """
    argv = list(sys.argv if args is None else args)
    prog = argv[0].rsplit("/", 1)[-1] if argv else "tasched"
    env.apply_defaults()  # rcl reads the environment at init, so this is early enough
    rclpy.init(args=argv)
    nodes: list[Node] = []
    executor = SingleThreadedExecutor()
    status = 0
    try:
        with anchored():  # one participant, created while no other process creates one
            for node in factory():
                nodes.append(node)
                executor.add_node(node)
        spin_through_errors(executor, prog)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParameterError, ParameterException) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr, flush=True)
        status = EXIT_BAD_PARAMETER
    except BaseException as exc:  # noqa: BLE001  (a bug: its traceback and status 1, as ever)
        status = exit_status(exc)
    executor.shutdown()
    tear_down(nodes, EXIT_RESTART if _restart else status)
