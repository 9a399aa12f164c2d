"""A private rclpy context + node + executor for the tools (replay --live, record, demo, `wbt node`).

Each tool owns its own ``rclpy.Context`` so it never disturbs a caller's global context (tests
run several in one process), installs no signal handlers of rclpy's (the tools handle
SIGINT/SIGTERM themselves so they can finish their files), and waits on *conditions* with a
timeout rather than sleeping for fixed times.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from .rcl_errors import rcl_reason


class RosSessionError(RuntimeError):
    """rclpy could not start (bad ROS_DOMAIN_ID, RMW failure); ``str()`` is one line."""


class RosSession:
    def __init__(self, node_name: str, namespace: str = ""):
        self.context = Context()
        try:
            rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        except Exception as exc:  # RCLError and friends
            raise RosSessionError(f"cannot start ROS: {rcl_reason(exc)}") from None
        try:
            self.node = rclpy.create_node(
                node_name, namespace=namespace or "", context=self.context, start_parameter_services=False
            )
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
        except BaseException as exc:
            self.context.try_shutdown()
            if isinstance(exc, Exception):
                raise RosSessionError(f"cannot create ROS node {node_name!r}: {rcl_reason(exc)}") from None
            raise

    def spin_once(self, timeout_s: float = 0.05) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def spin_until(self, condition: Callable[[], bool], timeout_s: float, step_s: float = 0.02) -> bool:
        """Process callbacks until ``condition()`` holds; False if ``timeout_s`` passed first."""
        deadline = time.monotonic() + timeout_s
        while True:
            if condition():
                return True
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return condition()
            self.executor.spin_once(timeout_sec=min(step_s, remaining))

    def spin_for(self, duration_s: float) -> None:
        """Spin the session's executor for ``duration_s`` seconds (the bag tools' waits)."""
        deadline = time.monotonic() + duration_s
        while (remaining := deadline - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(0.05, remaining))

    def close(self) -> None:
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            self.context.try_shutdown()


@contextmanager
def ros_session(node_name: str, namespace: str = "") -> Iterator[RosSession]:
    session = RosSession(node_name, namespace)
    try:
        yield session
    finally:
        session.close()
