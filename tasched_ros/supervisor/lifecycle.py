"""A small lifecycle manager, as nav2's: brings managed nodes up in order, names any that fail.

It speaks only the standard lifecycle services of each node, ``<node>/get_state`` and
``<node>/change_state`` (docs/interfaces.md, "Lifecycle"), so it drives any managed node, ours
or a real driver's. :meth:`LifecycleManager.bring_up` configures every node in the order
given (``tasched-night --managed``: the global scheduler, each site scheduler, then the
drivers), then activates them in the same order; a node already at the goal is left alone, a
node that fails is logged and returned by name with the state it is left in, and the others
still come up (one bad site does not keep the array down; the caller decides what a failure
means). Each service has ``wait_s`` to appear (a process still starting) and each transition
``transition_timeout_s`` to answer.

The manager's node must be spun by another thread (a :class:`~tasched_ros.ros.harness.RosHarness`).
"""

from __future__ import annotations

import threading
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.node import Node

#: How far up each primary state is.
_RANK = {State.PRIMARY_STATE_UNCONFIGURED: 0, State.PRIMARY_STATE_INACTIVE: 1,
         State.PRIMARY_STATE_ACTIVE: 2}


@dataclass(frozen=True)
class Step:
    """A transition the manager asks for: its id and label, from one primary state to another."""

    transition_id: int
    label: str
    start: int
    goal: int

    def needed(self, state_id: int) -> bool:
        """Whether a node in ``state_id`` still has to take it (one at or past the goal: no)."""
        up = _RANK[self.goal] > _RANK[self.start]
        rank = _RANK.get(state_id)
        return rank is None or (rank < _RANK[self.goal] if up else rank > _RANK[self.goal])


CONFIGURE = Step(Transition.TRANSITION_CONFIGURE, "configure",
                 State.PRIMARY_STATE_UNCONFIGURED, State.PRIMARY_STATE_INACTIVE)
ACTIVATE = Step(Transition.TRANSITION_ACTIVATE, "activate",
                State.PRIMARY_STATE_INACTIVE, State.PRIMARY_STATE_ACTIVE)
DEACTIVATE = Step(Transition.TRANSITION_DEACTIVATE, "deactivate",
                  State.PRIMARY_STATE_ACTIVE, State.PRIMARY_STATE_INACTIVE)
CLEANUP = Step(Transition.TRANSITION_CLEANUP, "cleanup",
               State.PRIMARY_STATE_INACTIVE, State.PRIMARY_STATE_UNCONFIGURED)


@dataclass(frozen=True)
class Outcome:
    """Where one node is after a request: its state label, and why not the goal ('' if it is)."""

    node: str
    state: str
    problem: str = ""

    @property
    def ok(self) -> bool:
        return not self.problem

    def as_dict(self) -> dict[str, str]:
        return {"node": self.node, "state": self.state, "problem": self.problem}


class LifecycleManager:
    """Drives managed nodes through their ``change_state`` / ``get_state`` services."""

    def __init__(self, node: Node, *, transition_timeout_s: float = 30.0,
                 wait_s: float = 60.0) -> None:
        self.node = node
        self.transition_timeout_s = transition_timeout_s
        self.wait_s = wait_s
        self._clients: dict[tuple[str, str], object] = {}

    def _client(self, srv_type, name: str, service: str):
        key = (name, service)
        if key not in self._clients:
            self._clients[key] = self.node.create_client(srv_type, f"{name}/{service}")
        return self._clients[key]

    def _call(self, srv_type, name: str, service: str, request, timeout_s: float):
        """The response, or a string saying what went wrong (no service, no answer)."""
        client = self._client(srv_type, name, service)
        if not client.wait_for_service(timeout_sec=self.wait_s):
            return f"no {service} service after {self.wait_s:g} s (is the process up?)"
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(timeout_s):
            client.remove_pending_request(future)
            return f"no answer from {service} within {timeout_s:g} s"
        return future.result()

    def state(self, name: str) -> tuple[int, str]:
        """(state id, label) of node ``name``; (0, why) when it does not answer."""
        got = self._call(GetState, name, "get_state", GetState.Request(),
                         self.transition_timeout_s)
        if isinstance(got, str):
            return State.PRIMARY_STATE_UNKNOWN, got
        return got.current_state.id, got.current_state.label

    def change(self, name: str, step: Step) -> Outcome:
        """Take node ``name`` through ``step`` (e.g. :data:`ACTIVATE`); a failure is logged.

        A node already at or past the step's goal is left alone: ACTIVATE on an active node
        (one started with ``autostart``) succeeds without a call, so does CONFIGURE.
        """
        state_id, state = self.state(name)
        if state_id == State.PRIMARY_STATE_UNKNOWN:
            return self._failed(name, "unknown", f"{step.label}: {state}")
        if not step.needed(state_id):
            return Outcome(name, state)
        request = ChangeState.Request(transition=Transition(id=step.transition_id))
        got = self._call(ChangeState, name, "change_state", request, self.transition_timeout_s)
        if isinstance(got, str):
            return self._failed(name, "unknown", f"{step.label}: {got}")
        _, state = self.state(name)
        if not got.success:
            return self._failed(name, state, f"{step.label} failed, the node is {state} "
                                             "(its log says why)")
        self.node.get_logger().info(f"{name}: {step.label} -> {state}")
        return Outcome(name, state)

    def _failed(self, name: str, state: str, problem: str) -> Outcome:
        self.node.get_logger().error(f"{name}: {problem}")
        return Outcome(name, state, problem)

    def bring_up(self, names: Sequence[str]) -> list[Outcome]:
        """Configure each of ``names`` in order, then activate those that configured; in order.

        Returns one :class:`Outcome` per node (``ok`` when it is active); failures are named in
        the log as they happen. Nothing is retried: the caller reports and decides.
        """
        configured = {name: self.change(name, CONFIGURE) for name in names}
        activated = {name: self.change(name, ACTIVATE)
                     for name, got in configured.items() if got.ok}
        return [activated.get(name, configured[name]) for name in names]

    def pause(self, names: Iterable[str]) -> list[Outcome]:
        """Deactivate each of ``names`` (an operator's pause; docs/operations.md)."""
        return [self.change(name, DEACTIVATE) for name in names]

    def close(self) -> None:
        for client in self._clients.values():
            self.node.destroy_client(client)
        self._clients.clear()


def failures(outcomes: Iterable[Outcome]) -> list[Outcome]:
    """The outcomes of nodes that did not get where they were asked to go."""
    return [o for o in outcomes if not o.ok]
