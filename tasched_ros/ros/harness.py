"""A small synchronous driver for rclpy, for tests, demos and scripts.

:class:`RosHarness` owns one ``rclpy`` Context (own domain id if given), one node and an executor
spun in a background thread, and tears all of it down in the right order (executor, thread,
nodes, context) -- letting the interpreter exit with a spinning executor thread aborts it::

    with RosHarness("probe", domain_id=42) as ros:
        got = ros.collect(SitePlan, "/site_a/site_plan", qos.SITE_PLAN_QOS)
        ros.wait_for(lambda: got, timeout=5.0, what="a site plan")
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rclpy.action import ActionClient
from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile

from tasched_ros.ros import env
from tasched_ros.ros.participant import first_node
from tasched_ros.ros.runner import spin_through_errors


class RosTimeout(AssertionError):
    """Something expected on the graph did not happen in time."""


class RosHarness:
    """One context + node + background executor; use as a context manager."""

    def __init__(
        self,
        node_name: str,
        *,
        domain_id: int | None = None,
        namespace: str = "",
        args: Sequence[str] | None = None,
        executor_type: type[Executor] = SingleThreadedExecutor,
    ) -> None:
        env.apply_defaults()  # rcl reads the environment at init
        self.context = Context()
        init_kwargs: dict[str, Any] = {"context": self.context, "args": list(args or [])}
        if domain_id is not None:
            init_kwargs["domain_id"] = int(domain_id)
        rclpy.init(**init_kwargs)
        self.node = first_node(lambda: Node(node_name, namespace=namespace, context=self.context))
        self.executor = executor_type(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name=f"{node_name}-spin", daemon=True)
        self._thread.start()
        self._closed = False

    def _spin(self) -> None:
        """Spin until closed; a callback's exception is logged and survived, as in a node.

        It used to end the spin silently: the supervisor's monitor, hearing its first /clock
        before it had finished building itself, then heard nothing more -- a CI night whose
        night.json had no plan and no result of the 24 in its ledger.
        """
        try:
            spin_through_errors(self.executor, self.node.get_name())
        except Exception:  # noqa: BLE001  (shutdown races end the spin)
            pass

    def __enter__(self) -> RosHarness:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the executor, join its thread, destroy the node, shut the context down."""
        if self._closed:
            return
        self._closed = True
        self.executor.shutdown(timeout_sec=2.0)
        self._thread.join(timeout=5.0)
        self.node.destroy_node()
        self.context.try_shutdown()

    @staticmethod
    def wait_for(
        predicate: Callable[[], Any], timeout: float = 10.0, what: str = "condition"
    ) -> Any:
        """Poll ``predicate`` until truthy; return its value or raise :class:`RosTimeout`."""
        deadline = time.monotonic() + timeout
        while True:
            value = predicate()
            if value:
                return value
            if time.monotonic() > deadline:
                raise RosTimeout(f"timed out after {timeout:.1f} s waiting for {what}")
            time.sleep(0.01)

    def collect(self, msg_type: type, topic: str, qos: QoSProfile) -> list:
        """Subscribe and return the list that received messages are appended to."""
        received: list = []
        self.node.create_subscription(msg_type, topic, received.append, qos)
        return received

    def publisher(
        self,
        msg_type: type,
        topic: str,
        qos: QoSProfile,
        *,
        wait_subscribers: int = 1,
        timeout: float = 10.0,
    ):
        """Create a publisher and wait until ``wait_subscribers`` subscriptions matched it."""
        pub = self.node.create_publisher(msg_type, topic, qos)
        if wait_subscribers:
            self.wait_for(
                lambda: pub.get_subscription_count() >= wait_subscribers,
                timeout,
                f"{wait_subscribers} subscriber(s) on {topic}",
            )
        return pub

    def call(self, srv_type: type, name: str, request: Any, timeout: float = 10.0,
             resend_s: float | None = None) -> Any:
        """Call a service (waiting for it to appear) and return the response.

        A server can answer before it has matched a new client's response reader, and the
        answer is then lost ("failed to send response (timeout)" in the server's log). For a
        request that is safe to repeat (a query), ``resend_s`` sends it again whenever that
        long passed without an answer, until ``timeout``.
        """
        client = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise RosTimeout(f"service {name} did not appear within {timeout:.1f} s")
            deadline = time.monotonic() + timeout
            while True:
                future = client.call_async(request)
                wait = deadline - time.monotonic()
                if resend_s is not None:
                    wait = min(wait, resend_s)
                try:
                    self.wait_for(future.done, max(wait, 0.0), f"the response of {name}")
                    return future.result()
                except RosTimeout:
                    client.remove_pending_request(future)
                    if resend_s is None or time.monotonic() >= deadline:
                        raise
        finally:
            self.node.destroy_client(client)

    def run_action(
        self, action_type: type, name: str, goal: Any, timeout: float = 20.0
    ) -> tuple[Any, list]:
        """Send a goal, wait for the result; return ``(result, feedback_messages)``."""
        client = ActionClient(self.node, action_type, name)
        feedback: list = []
        try:
            if not client.wait_for_server(timeout_sec=timeout):
                raise RosTimeout(f"action server {name} did not appear within {timeout:.1f} s")
            sent = client.send_goal_async(
                goal, feedback_callback=lambda m: feedback.append(m.feedback)
            )
            handle = self.wait_for(
                lambda: sent.done() and sent.result(), timeout, f"acceptance of a goal on {name}"
            )
            if not handle.accepted:
                raise AssertionError(f"goal rejected by {name}")
            result_future = handle.get_result_async()
            self.wait_for(result_future.done, timeout, f"the result of {name}")
            return result_future.result().result, feedback
        finally:
            client.destroy()


def console_script(name: str) -> str:
    """Path of a console script installed next to this interpreter (or on ``PATH``)."""
    path = os.path.join(os.path.dirname(sys.executable), name)
    if os.path.exists(path):
        return path
    found = shutil.which(name)
    if not found:
        raise FileNotFoundError(f"console script {name} not installed (run `make setup`)")
    return found


def node_command(module: str, *ros_args: str) -> list[str]:
    """Command line running ``python -m <module> --ros-args <ros_args>`` with this interpreter."""
    cmd = [sys.executable, "-m", module]
    if ros_args:
        cmd += ["--ros-args", *ros_args]
    return cmd


def start_process(
    cmd: Sequence[str], domain_id: int | None = None, **kwargs: Any
) -> subprocess.Popen:
    """Start a node process with localhost discovery (and ``ROS_DOMAIN_ID`` if given)."""
    environ = dict(os.environ)
    env.apply_defaults(environ)
    if domain_id is not None:
        environ["ROS_DOMAIN_ID"] = str(int(domain_id))
    kwargs.setdefault("stdout", subprocess.PIPE)
    kwargs.setdefault("stderr", subprocess.STDOUT)
    kwargs.setdefault("text", True)
    return subprocess.Popen(list(cmd), env=environ, stdin=subprocess.DEVNULL, **kwargs)


def stop_process(proc: subprocess.Popen, timeout: float = 5.0) -> str:
    """SIGINT the process (a node shuts down cleanly), kill it if it hangs; return its output."""
    if proc.poll() is None:
        proc.send_signal(2)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate(timeout=timeout)
    return out or ""
