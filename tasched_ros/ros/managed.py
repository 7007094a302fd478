"""Managed (lifecycle) nodes: the states an observatory's software lives by.

:class:`ManagedNode` is an ``rclpy.lifecycle`` node whose subclass only says what each
transition means for it; the states and services are the standard ones
(``<node>/change_state``, ``<node>/get_state``; docs/interfaces.md, "Lifecycle")::

    unconfigured --configure--> inactive --activate--> active
         ^                         |  ^                   |
         +--------cleanup----------+  +----deactivate-----+

* ``configure`` runs the subclass's :meth:`~ManagedNode.configure` -- load the run config,
  open files, connect the (mock) hardware, create every publisher, subscription, service,
  timer and action server. It fails (the node stays unconfigured, the reason in its log) on
  any exception, e.g. a bad parameter.
* ``activate`` / ``deactivate`` set :attr:`~ManagedNode.active` and call the subclass's
  hooks; an inactive node keeps its endpoints but takes no work and publishes nothing (an
  operator's pause: the nodes gate their callbacks on :attr:`~ManagedNode.active`).
* ``cleanup`` / ``shutdown`` close what configure opened (:attr:`~ManagedNode.resources`)
  and destroy every entity and parameter configure made, so a second configure starts afresh
  from the parameters and the files as they are then.

With the ``autostart`` parameter (default true, as nav2's lifecycle manager option) a node
configures and activates itself in its constructor: built directly, or started as a process
without a manager, it behaves as a plain node did -- a configure failure raises its exception
from the constructor (a bad parameter: exit status 2 through :func:`~.runner.run_nodes`).
"""

from __future__ import annotations

import traceback
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field

from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from tasched_ros.ros.event_handlers import WithoutEventHandlers
from tasched_ros.ros.params import declare

SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE


@dataclass
class _Made:
    """What a node had before configure: everything else configure made, cleanup unmakes."""

    entities: frozenset[int]
    parameters: frozenset[str]
    parameter_callbacks: list[Callable] = field(default_factory=list)


class ManagedNode(WithoutEventHandlers, LifecycleNode):
    """A lifecycle node whose subclass implements :meth:`configure` (and optionally the hooks).

    Subclasses: put the old constructor's body in :meth:`configure`; register what must be
    closed on cleanup with ``self.resources.callback(...)``; gate work on :attr:`active`;
    :meth:`activate` / :meth:`deactivate` say what resuming and pausing mean for the node.
    """

    _made: _Made | None = None  # set while configured (rclpy's constructor adds callbacks)

    def __init__(self, node_name: str, **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.active = False
        self.resources = ExitStack()  # closed on cleanup, shutdown, a failed configure
        self.configure_error: Exception | None = None
        autostart = declare(
            self, "autostart", True,
            "configure and activate at start-up; false: wait in 'unconfigured' for a "
            "lifecycle manager's change_state (tasched-night --managed)")
        if autostart:
            if self.trigger_configure() != SUCCESS:
                raise self.configure_error or RuntimeError(f"{self.get_name()}: configure failed")
            if self.trigger_activate() != SUCCESS:
                raise RuntimeError(f"{self.get_name()}: activate failed (see its log)")

    # -- what a subclass says ---------------------------------------------------------------

    def configure(self) -> None:
        """Load the config, open files and hardware, create the endpoints; raise to fail."""
        raise NotImplementedError

    def activate(self) -> None:
        """Called once :attr:`active` is true: resume (publish the state, take work again)."""

    def deactivate(self) -> None:
        """Called while :attr:`active` is still true: pause (finish or abort the work)."""

    # -- state ------------------------------------------------------------------------------

    @property
    def lifecycle_state(self) -> str:
        """The state label: unconfigured, inactive, active, finalized (or a transition)."""
        return self._state_machine.current_state[1]

    # -- transitions (run by rclpy from change_state or the trigger_* calls) ----------------

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._made = _Made(frozenset(map(id, self._entities())),
                           frozenset(self.list_parameters([], 0).names))
        try:
            self.configure()
        except Exception as exc:  # noqa: BLE001  (any failure leaves the node unconfigured)
            self.configure_error = exc
            self.get_logger().error(f"configure failed: {type(exc).__name__}: {exc}")
            self._release()
            return FAILURE
        self.configure_error = None
        self.get_logger().info("configured (inactive)")
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = True
        if not self._hook(self.activate, "activate"):
            self.active = False
            return FAILURE
        self.get_logger().info("active")
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        if not self._hook(self.deactivate, "deactivate"):
            return FAILURE
        self.active = False
        self.get_logger().info("deactivated (inactive: no work taken, nothing published)")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        self.get_logger().info("cleaned up (unconfigured)")
        return SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        return SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        return SUCCESS  # back to unconfigured: a manager may configure it again

    def add_on_set_parameters_callback(self, callback):
        """As rclpy's; one added during configure is removed again on cleanup."""
        if self._made is not None:
            self._made.parameter_callbacks.append(callback)
        return super().add_on_set_parameters_callback(callback)

    def release(self) -> None:
        """Close what configure opened (the ledger, files): the process is stopping."""
        self.active = False
        self.resources.close()

    def destroy_node(self) -> None:
        """Release (:meth:`release`) before the node goes."""
        self.release()
        super().destroy_node()

    # -- internals --------------------------------------------------------------------------

    def _hook(self, hook: Callable[[], None], what: str) -> bool:
        try:
            hook()
        except Exception as exc:  # noqa: BLE001  (reported; the transition fails)
            self.get_logger().error(f"{what} failed: {type(exc).__name__}: {exc}\n"
                                    f"{traceback.format_exc()}")
            return False
        return True

    def _entities(self) -> list:
        return [*self.publishers, *self.subscriptions, *self.clients, *self.services,
                *self.timers, *self.guards, *self.waitables]

    def _release(self) -> None:
        """Close the resources, then destroy every entity and parameter configure made."""
        self.active = False
        try:
            self.resources.close()
        finally:
            self.resources = ExitStack()
            made, self._made = self._made, None
            if made is not None:
                self._unmake(made)

    def _unmake(self, made: _Made) -> None:
        def new(entities) -> list:
            return [e for e in entities if id(e) not in made.entities]

        for entities, destroy in ((self.publishers, self.destroy_publisher),
                                  (self.subscriptions, self.destroy_subscription),
                                  (self.clients, self.destroy_client),
                                  (self.services, self.destroy_service),
                                  (self.timers, self.destroy_timer),
                                  (self.guards, self.destroy_guard_condition)):
            for entity in new(entities):
                destroy(entity)
        for waitable in new(self.waitables):  # action servers remove themselves
            waitable.destroy()
            if waitable in list(self.waitables):
                self.remove_waitable(waitable)
        for callback in made.parameter_callbacks:
            self.remove_on_set_parameters_callback(callback)
        for name in set(self.list_parameters([], 0).names) - made.parameters:
            # rclpy refuses to undeclare a read-only one; a fresh configure declares it again
            self.describe_parameter(name).read_only = False
            self.undeclare_parameter(name)
