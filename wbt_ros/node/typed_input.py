"""The typed input ``interaction/events`` read into a ``StampedEvent``, or rejected with its line.

The node's typed subscription is raw: its callback gets the serialized message, which
``msg_adapters.typed_cdr`` reads straight from the bytes in the common case (no rclpy message
is built: its constructors were ~5 % of the node's callback time).  Anything that reader
leaves (another encapsulation, a new or invalid id, a rider report, any fault) is deserialized
by rclpy and read as a message by ``msg_adapters.typed``, so every rejection keeps its text.
A component of :class:`~.input_path.InputPath`, present when the typed interfaces are.
"""

from __future__ import annotations

from typing import Any

from rclpy.serialization import deserialize_message

from msg_adapters import typed
from msg_adapters.inputs import InvalidMessage
from msg_adapters.typed_cdr import stamped_event_from_cdr

from .. import contract
from ..timeline import StampedEvent
from .input_report import InputReport


class TypedInput:
    """Reads the typed input's data (see the module docstring); rejections go to ``report``."""

    def __init__(self, report: InputReport, event_type: Any) -> None:
        self.report = report
        self.event_type = event_type

    def read(self, data: Any, problem: str | None) -> StampedEvent | None:
        """The stamped event of ``data`` (the serialized message, or a message given in the
        process, e.g. by a test), or None when it is rejected -- malformed, or ``problem``
        (the clock's, :func:`.node_clock.clock_problem`) -- and said."""
        serialized = isinstance(data, bytes)
        se = stamped_event_from_cdr(data, contract.EVENTS) if serialized and problem is None else None
        if se is not None:
            return se
        return self._from_message(self._deserialized(data) if serialized else data, problem)

    def _deserialized(self, data: bytes) -> Any:
        """rclpy's message of ``data``; None when it does not deserialize (then rejected as
        not an InteractionEvent)."""
        try:
            return deserialize_message(data, self.event_type)
        except Exception:  # noqa: BLE001 -- the node must outlive any single message
            return None

    def _from_message(self, msg: Any, problem: str | None) -> StampedEvent | None:
        """The message path.  Its readable form (``typed.describe``) is made only for a
        rejection line: from the message when it is malformed, else later from the engine
        value (:func:`.input_report.shown_of`), so an accepted input never pays for it."""
        topic = contract.EVENTS
        try:
            se = typed.stamped_event_from_message(msg, topic)
        except InvalidMessage as exc:
            self.report.reject(topic, f"{typed.describe(msg)}: {exc}")
            return None
        except Exception as exc:  # noqa: BLE001
            self.report.reject(topic, f"{typed.describe(msg)}: internal error {exc.__class__.__name__}: {exc}")
            return None
        if problem:
            self.report.reject(topic, f"{typed.describe(msg)}: {problem}")
            return None
        return se
