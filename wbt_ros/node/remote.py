"""Operate a running ``wbt_decision_support`` node over its ROS interfaces, without ros2cli.

What ``ros2 param``, ``ros2 service call``, ``ros2 lifecycle`` and a ``/diagnostics`` echo
would do, with rclpy only (a pip install has no ``ros2`` command): :class:`RemoteNode`
calls the node's standard parameter services (``~/get_parameters``, ``~/set_parameters``,
``~/describe_parameters``, ``~/list_parameters``), its ``~/reset`` (std_srvs/Trigger), the
lifecycle services of the managed node (``~/get_state``, ``~/change_state``,
``~/get_available_transitions``) and reads its status from ``/diagnostics``.

Errors are one line: :class:`Unreachable` (no such node / service within the timeout),
:class:`Refused` (the node answered no: a refused value, a failed transition).
"""

from __future__ import annotations

import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.parameter import Parameter, parameter_value_to_python
from std_srvs.srv import Trigger

from msg_adapters.diagnostics import status_from_message

from ..contract import DIAGNOSTICS, NODE_NAME, RESET_SERVICE_NAME, absolute
from ..ros_session import RosSession

#: How often an unanswered request is sent again: right after discovery a reply can be lost
#: (a known ROS 2 service race; see bags.live.NodeBarrier).
RETRY_S = 1.0


class RemoteError(Exception):
    """A remote operation failed; ``str()`` is one line."""


class Unreachable(RemoteError):
    """The node (or the service asked for) did not answer within the timeout."""


class Refused(RemoteError):
    """The node answered, and said no."""


class BadValue(RemoteError):
    """The value given on the command line cannot be the parameter's type (a usage error: the
    client refuses it before asking the node)."""


def node_name(namespace: str | None = None, name: str = NODE_NAME, node: str | None = None) -> str:
    """Fully qualified node name from ``--node /ns/name`` or ``--namespace`` + ``--name``."""
    if node:
        return node if node.startswith("/") else "/" + node
    return absolute(namespace, name)


def parse_value(text: str, current: Any) -> Any:
    """``text`` as the type of the parameter's current value (ROS parameters are typed)."""
    if isinstance(current, bool):
        lowered = text.strip().lower()
        if lowered not in ("true", "false"):
            raise BadValue(f"value {text!r}: expected true or false")
        return lowered == "true"
    if isinstance(current, int):
        try:
            return int(text)
        except ValueError:
            raise BadValue(f"value {text!r}: expected an integer") from None
    if isinstance(current, float):
        try:
            return float(text)
        except ValueError:
            raise BadValue(f"value {text!r}: expected a number (double)") from None
    return text


class RemoteNode:
    """One node, addressed by its fully qualified name, over a private :class:`RosSession`."""

    def __init__(self, session: RosSession, fqn: str, timeout_s: float = 5.0):
        self.session, self.fqn, self.timeout_s = session, fqn, timeout_s

    # -- plumbing -----------------------------------------------------------------------------
    def _call(self, srv_type, service: str, request) -> Any:
        name = f"{self.fqn}/{service}"
        client = self.session.node.create_client(srv_type, name)
        try:
            if not self.session.spin_until(client.service_is_ready, self.timeout_s):
                raise Unreachable(
                    f"{name}: no such service after {self.timeout_s:g} s (is the node running? "
                    "check --namespace / --name)"
                )
            deadline = time.monotonic() + self.timeout_s
            while (remaining := deadline - time.monotonic()) > 0:
                future = client.call_async(request)
                if self.session.spin_until(future.done, min(RETRY_S, remaining)):
                    return future.result()
                client.remove_pending_request(future)
            raise Unreachable(f"{name}: no answer within {self.timeout_s:g} s")
        finally:
            self.session.node.destroy_client(client)

    # -- status ---------------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        """The node's next ``/diagnostics`` status (level, name, message, values)."""
        found: list[dict] = []

        def on_message(msg):
            if msg.status and msg.status[0].hardware_id == self.fqn and not found:
                found.append(status_from_message(msg))

        sub = self.session.node.create_subscription(DiagnosticArray, DIAGNOSTICS, on_message, 10)
        try:
            if not self.session.spin_until(lambda: bool(found), self.timeout_s):
                raise Unreachable(
                    f"{self.fqn}: no status on {DIAGNOSTICS} within {self.timeout_s:g} s (is the "
                    "node running? check --namespace / --name)"
                )
            return found[0]
        finally:
            self.session.node.destroy_subscription(sub)

    # -- ~/reset ----------------------------------------------------------------------------------
    def reset(self) -> str:
        try:
            response = self._call(Trigger, RESET_SERVICE_NAME, Trigger.Request())
        except Unreachable as exc:
            state = self._unconfigured_state() if "no such service" in str(exc) else None
            if state is None:
                raise
            raise Refused(
                f"{self.fqn} is {state}: a managed node has ~/reset once configured "
                "(wbt node lifecycle configure, then activate)"
            ) from None
        if not response.success:
            raise Refused(f"{self.fqn}/reset: {response.message}")
        return response.message

    def _unconfigured_state(self) -> str | None:
        """The lifecycle state of a managed node that has no ``~/reset`` yet, else None."""
        client = self.session.node.create_client(GetState, f"{self.fqn}/get_state")
        try:
            if not self.session.spin_until(client.service_is_ready, 1.0):
                return None
        finally:
            self.session.node.destroy_client(client)
        try:
            return self.lifecycle_state()
        except RemoteError:
            return None

    # -- parameters ---------------------------------------------------------------------------------
    def list_parameters(self) -> list[str]:
        return sorted(self._call(ListParameters, "list_parameters", ListParameters.Request()).result.names)

    def get_parameters(self, names: list[str]) -> dict[str, Any]:
        values = self._call(GetParameters, "get_parameters", GetParameters.Request(names=list(names))).values
        if len(values) != len(names):  # rclpy answers nothing at all if one name is not declared
            declared = set(self.list_parameters())
            unknown = [n for n in names if n not in declared] or list(names)
            raise Refused(f"{self.fqn}: parameter(s) not declared: {', '.join(unknown)} (see `wbt node param list`)")
        out = {}
        for name, value in zip(names, values):
            if value.type == ParameterType.PARAMETER_NOT_SET:
                raise Refused(f"{self.fqn}: parameter {name!r} is not declared (see `wbt node param list`)")
            out[name] = parameter_value_to_python(value)
        return out

    def describe_parameters(self, names: list[str]) -> list[Any]:
        self.get_parameters(names)  # unknown names: one clear error, not an empty descriptor
        return list(
            self._call(
                DescribeParameters, "describe_parameters", DescribeParameters.Request(names=list(names))
            ).descriptors
        )

    def set_parameter(self, name: str, text: str) -> Any:
        """Set ``name`` from its text (converted to the parameter's type); the new value."""
        current = self.get_parameters([name])[name]
        value = parse_value(text, current)
        request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        (result,) = self._call(SetParameters, "set_parameters", request).results
        if not result.successful:
            raise Refused(f"{self.fqn}: {name} not set: {result.reason}")
        return value

    # -- lifecycle ---------------------------------------------------------------------------------
    def lifecycle_state(self) -> str:
        return self._lifecycle_call(GetState, "get_state", GetState.Request()).current_state.label

    def available_transitions(self) -> list[str]:
        response = self._lifecycle_call(
            GetAvailableTransitions, "get_available_transitions", GetAvailableTransitions.Request()
        )
        return [t.transition.label for t in response.available_transitions]

    def transition(self, label: str) -> str:
        """Trigger ``label`` (configure, activate, deactivate, cleanup, shutdown); the new state."""
        before = self.lifecycle_state()
        available = self.available_transitions()
        if label not in available:
            raise Refused(f"{self.fqn}: cannot {label} from state {before} (possible: {', '.join(available)})")
        request = ChangeState.Request()
        request.transition.label = label
        ok = self._lifecycle_call(ChangeState, "change_state", request).success
        if ok and label == "shutdown":
            return "finalized"  # wbt-lifecycle-node exits: nothing left to ask
        after = self.lifecycle_state()
        if not ok:
            raise Refused(f"{self.fqn}: {label} failed; the node is {after} (its log and `wbt node status` say why)")
        return after

    def _lifecycle_call(self, srv_type, service: str, request) -> Any:
        try:
            return self._call(srv_type, service, request)
        except Unreachable as exc:
            if "no such service" in str(exc):
                raise Unreachable(
                    f"{exc}; a managed node has it: is this node started as wbt-lifecycle-node?"
                ) from None
            raise
