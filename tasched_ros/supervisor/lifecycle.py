"""A small lifecycle manager, as nav2's: brings managed nodes up in order, names any that fail.

It speaks only the standard lifecycle services of each node, ``<node>/get_state`` and
``<node>/change_state`` (docs/interfaces.md, "Lifecycle"), so it drives any managed node, ours
or a real driver's. :meth:`LifecycleManager.bring_up` configures every node, parents before
children -- by namespace depth (:func:`stages`): the global scheduler, then the site
schedulers, then the drivers, the nodes of one depth together --, then activates them in the
same order. A node already at the goal is left alone; a node that fails is logged and returned
by name with the state it is left in, and the others still come up (one bad site does not keep
the array down; the caller decides what a failure means). Each service has ``wait_s`` to
appear (a process still starting) and each transition ``transition_timeout_s`` to answer.

The manager's node must be spun by another thread (a :class:`~tasched_ros.ros.harness.RosHarness`).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.node import Node

#: Wall seconds to wait for one answer before asking (get_state) where the node is: under load
#: a service's response can be sent before the server matched the client's reader, and is lost
#: (seen: a night's first get_state to the global scheduler unanswered for the whole 60 s).
ANSWER_S = 5.0
#: Nodes of one stage taken through a transition at once (each call waits in its own thread).
PARALLEL = 8
#: Wall seconds between looks for a service still to appear (rclpy's wait_for_service looks
#: every 0.25 s: up to a quarter of a second lost on each of a command's services).
POLL_S = 0.02
#: How far up each primary state is.
_RANK = {State.PRIMARY_STATE_UNCONFIGURED: 0, State.PRIMARY_STATE_INACTIVE: 1,
         State.PRIMARY_STATE_ACTIVE: 2}
_LABELS = {State.PRIMARY_STATE_UNCONFIGURED: "unconfigured",
           State.PRIMARY_STATE_INACTIVE: "inactive", State.PRIMARY_STATE_ACTIVE: "active"}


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
        self._heard: set[str] = set()  # nodes a service of which answered this manager
        self._lock = threading.Lock()  # the clients are made from the stage's threads

    def _client(self, srv_type, name: str, service: str):
        key = (name, service)
        with self._lock:
            if key not in self._clients:
                self._clients[key] = self.node.create_client(srv_type, f"{name}/{service}")
            return self._clients[key]

    def _ask(self, srv_type, name: str, service: str, request):
        """One request: its response; None if unanswered within :data:`ANSWER_S`; why if none.

        A string is returned when the service did not appear within ``wait_s``. Once any
        service of the node answered, its others are called without waiting for them to look
        ready: fresh-clone CI runs saw a node answer ``get_state``, then its ``change_state``
        not look ready for 10 s (cause not shown; rmw_fastrtps calls a service ready only while
        the graph holds as many request readers as response writers under its name, and as
        many matched on each side, so a server of the name half gone from an earlier test in
        the domain hides a working one). A request sent before the server matched is lost and
        unanswered: the callers ask again, up to their deadline.
        """
        client = self._client(srv_type, name, service)
        deadline = time.monotonic() + self.wait_s
        while name not in self._heard and not client.service_is_ready():
            if time.monotonic() >= deadline or not self.node.context.ok():
                return f"no {service} service after {self.wait_s:g} s (is the process up?)"
            time.sleep(POLL_S)
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(ANSWER_S):
            client.remove_pending_request(future)
            return None
        self._heard.add(name)
        return future.result()

    def state(self, name: str, deadline: float | None = None) -> tuple[int, str]:
        """(state id, label) of node ``name``; (PRIMARY_STATE_UNKNOWN, why) without an answer.

        Asked again until ``deadline`` (monotonic; default one transition timeout). A node
        in a transition answers once it is done (its lifecycle services share one callback
        group), so this also waits for a transition to end.
        """
        deadline = time.monotonic() + self.transition_timeout_s if deadline is None else deadline
        while True:
            got = self._ask(GetState, name, "get_state", GetState.Request())
            if isinstance(got, str):
                return State.PRIMARY_STATE_UNKNOWN, got
            if got is not None:
                return got.current_state.id, got.current_state.label
            if time.monotonic() >= deadline:
                return (State.PRIMARY_STATE_UNKNOWN,
                        f"no answer from get_state within {self.transition_timeout_s:g} s")
            self.node.get_logger().warn(f"{name}: no answer from get_state within "
                                        f"{ANSWER_S:g} s, asking again")

    def change(self, name: str, step: Step) -> Outcome:
        """Take node ``name`` through ``step`` (e.g. :data:`ACTIVATE`); a failure is logged.

        A node already at or past the step's goal is left alone: ACTIVATE on an active node
        (one started with ``autostart``) succeeds without a call, so does CONFIGURE. An
        unanswered request is judged by ``get_state``: at the goal, done (the answer was lost);
        still at the start, asked again (the request was lost) until the transition timeout.
        """
        deadline = time.monotonic() + self.transition_timeout_s
        state_id, state = self.state(name, deadline)
        if not step.needed(state_id) and state_id != State.PRIMARY_STATE_UNKNOWN:
            return Outcome(name, state)
        request = ChangeState.Request(transition=Transition(id=step.transition_id))
        while True:
            if state_id == State.PRIMARY_STATE_UNKNOWN:
                return self._failed(name, "unknown", f"{step.label}: {state}")
            if state_id == step.goal:
                break
            if state_id != step.start:
                return self._failed(name, state, f"cannot {step.label} a node that is {state}")
            if time.monotonic() >= deadline:
                return self._failed(name, state, f"{step.label}: no answer within "
                                                 f"{self.transition_timeout_s:g} s")
            got = self._ask(ChangeState, name, "change_state", request)
            if isinstance(got, str):
                return self._failed(name, "unknown", f"{step.label}: {got}")
            if got is not None and not got.success:
                _, state = self.state(name, deadline)
                return self._failed(name, state, f"{step.label} failed, the node is {state} "
                                                 "(its log says why)")
            if got is not None:
                break
            self.node.get_logger().warn(f"{name}: no answer to {step.label} within "
                                        f"{ANSWER_S:g} s, asking its state")
            state_id, state = self.state(name, deadline)  # unanswered: where is it now?
        state = _LABELS[step.goal]
        self.node.get_logger().info(f"{name}: {step.label} -> {state}")
        return Outcome(name, state)

    def _failed(self, name: str, state: str, problem: str) -> Outcome:
        self.node.get_logger().error(f"{name}: {problem}")
        return Outcome(name, state, problem)

    def bring_up(self, names: Sequence[str]) -> list[Outcome]:
        """Configure ``names`` stage by stage (:func:`stages`), then activate those that did.

        Returns one :class:`Outcome` per node, in the order of ``names`` (``ok`` when it is
        active); failures are named in the log as they happen. A failed transition is not retried:
        the caller reports and decides.
        """
        outcomes: dict[str, Outcome] = {}
        for step in (CONFIGURE, ACTIVATE):
            ready = [name for name in names if name not in outcomes or outcomes[name].ok]
            for stage in stages(ready):
                outcomes.update(zip(stage, self.together(stage, step)))
        return [outcomes[name] for name in names]

    def together(self, names: Sequence[str], step: Step) -> list[Outcome]:
        """:meth:`change` of every node of ``names`` at once (their own processes work alone)."""
        if len(names) < 2:
            return [self.change(name, step) for name in names]
        with ThreadPoolExecutor(min(PARALLEL, len(names)), thread_name_prefix="lifecycle") as pool:
            return list(pool.map(lambda name: self.change(name, step), names))

    def pause(self, names: Iterable[str]) -> list[Outcome]:
        """Deactivate each of ``names`` (an operator's pause; docs/operations.md)."""
        return [self.change(name, DEACTIVATE) for name in names]

    def close(self) -> None:
        for client in self._clients.values():
            self.node.destroy_client(client)
        self._clients.clear()
        self._heard.clear()


def stages(names: Iterable[str]) -> list[list[str]]:
    """``names`` grouped by namespace depth, shallowest first (order kept within a depth).

    Parents come up before their children: ``/global_scheduler``, then the
    ``/<site>/site_scheduler`` nodes, then the ``/<site>/<telescope>/telescope_driver`` nodes.
    """
    by_depth: dict[int, list[str]] = {}
    for name in names:
        by_depth.setdefault(name.count("/"), []).append(name)
    return [by_depth[depth] for depth in sorted(by_depth)]
