"""The node's status -> ``diagnostic_msgs/DiagnosticArray`` (one DiagnosticStatus)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from wbt_ros.engine.text_bounds import bounded

#: Diagnostic levels by name (DiagnosticStatus constants are bytes in rclpy).
LEVELS = {"OK": DiagnosticStatus.OK, "WARN": DiagnosticStatus.WARN, "ERROR": DiagnosticStatus.ERROR}


def diagnostic_array_msg(
    stamp: Any, name: str, hardware_id: str, level: str, message: str, values: Mapping[str, Any]
) -> DiagnosticArray:
    """``level`` is ``"OK"``, ``"WARN"`` or ``"ERROR"``; values are shown as strings, the
    message and every value bounded (``engine.text_bounds.bounded``: they may carry input)."""
    status = DiagnosticStatus(
        level=LEVELS[level],
        name=name,
        message=bounded(message),
        hardware_id=hardware_id,
        values=[KeyValue(key=str(k), value=bounded(v)) for k, v in values.items()],
    )
    return DiagnosticArray(header=_header(stamp), status=[status])


def _header(stamp: Any):
    from std_msgs.msg import Header

    return Header(stamp=stamp, frame_id="")


def status_from_message(msg: Any) -> dict[str, Any]:
    """First status of a DiagnosticArray as ``{"level": "OK", "name":..., "message":..., "values": {...}}``."""
    status = msg.status[0]
    level = status.level if isinstance(status.level, int) else int.from_bytes(status.level, "little")
    names = {int.from_bytes(v, "little") if isinstance(v, bytes) else int(v): k for k, v in LEVELS.items()}
    return {
        "level": names.get(level, str(level)),
        "name": status.name,
        "message": status.message,
        "hardware_id": status.hardware_id,
        "values": {kv.key: kv.value for kv in status.values},
    }
