"""``wbt_msgs/msg/Query`` (output ``wellbeing_trust/query``) <-> plain values: what to ask the rider.

The node's query component (``wbt_ros/node/query_path.py``) hands over a question kind by its
engine name (``intention``, ``wellbeing``, ``trust``, ``wellbeing_trust``:
``wbt_ros.engine.query_value.QUERY_KINDS``) and the numbers the engine computed; this module
only maps the name to the message's constant and fills the fields.  The reader is duck-typed
on fields, so a Query decoded from an MCAP file reads as well as an rclpy one.  ``wbt_msgs`` is
imported at the first message (the node builds this component only when queries are on).
"""

from __future__ import annotations

import functools
from types import SimpleNamespace
from typing import Any

QUERY_TYPE = "wbt_msgs/msg/Query"

#: Query.msg's KIND_* constants by kind name (repeated so that reading needs no generated code;
#: tests/test_node_queries.py pins them to the generated class).
KIND_CODES = {"intention": 0, "wellbeing": 1, "trust": 2, "wellbeing_trust": 3}
KIND_OF_CODE = {code: kind for kind, code in KIND_CODES.items()}


@functools.cache
def _classes() -> Any:
    """``Query``, ``Header`` and ``Time``, imported once (not at every message)."""
    from builtin_interfaces.msg import Time
    from std_msgs.msg import Header
    from wbt_msgs.msg import Query

    return SimpleNamespace(Query=Query, Header=Header, Time=Time)


def query_msg(
    kind: str, value: float, cost: float, objective: str, stamp_ns: int, trip_id: str, decision_id: int
) -> Any:
    """The Query asking ``kind`` (a name of ``KIND_CODES``; KeyError otherwise) for decision
    ``decision_id`` of trip ``trip_id``, stamped ``stamp_ns`` (ns since the epoch)."""
    c = _classes()
    return c.Query(
        header=c.Header(stamp=c.Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000), frame_id=""),
        trip_id=trip_id,
        decision_id=int(decision_id),
        kind=KIND_CODES[kind],
        value_of_information=float(value),
        cost=float(cost),
        objective=objective,
    )


def query_from_message(msg: Any) -> dict[str, Any]:
    """A Query as plain values (``kind`` by name; an unknown code as ``"code N"``)."""
    stamp = msg.header.stamp
    code = int(msg.kind)
    return {
        "stamp_ns": int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec),
        "trip_id": msg.trip_id,
        "decision_id": int(msg.decision_id),
        "kind": KIND_OF_CODE.get(code, f"code {code}"),
        "value_of_information": float(msg.value_of_information),
        "cost": float(msg.cost),
        "objective": msg.objective,
    }
