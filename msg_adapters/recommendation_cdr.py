"""An engine recommendation -> a serialized ``wbt_msgs/msg/Recommendation``, without rclpy's message.

Why: the node publishes a ``Recommendation`` after every decision opening and every change of
the recommendation.  Building the generated message (its constructor checks each field, then
makes a Header and a Time) and having rclpy convert it field by field before it serializes it
cost more than the bytes themselves; rclpy publishes serialized bytes as they are
(``Publisher.publish(bytes)``).  :func:`recommendation_cdr` writes the bytes rclpy would
(``rclpy.serialization.serialize_message`` of :func:`.typed.recommendation_msg`'s message: the
same bytes, checked in ``tests/test_recommendation_cdr.py``), for the fields the node fills.

Layout (XCDR1 little-endian, as Fast DDS sends it in Jazzy: the encapsulation header's 4 bytes,
then each field aligned to its size counted from the end of that header): ``header.stamp``
(int32 sec, uint32 nanosec), ``header.frame_id`` (""), ``trip_id``, ``decision_id`` (uint64),
``decision_open`` (bool), ``other_id``, ``action`` (uint8), ``expected_utility`` (float64[2]),
``objective``, ``yield_cost`` (float64), ``intention_known`` (bool); a string is a uint32 length
counting its NUL, its UTF-8 bytes and the NUL.
"""

from __future__ import annotations

import struct
from typing import Any

#: The encapsulation header of XCDR1 little-endian (CDR_LE) with no options.
CDR_LE = b"\x00\x01\x00\x00"
#: header.stamp and an empty header.frame_id (length 1: the NUL), 13 bytes from offset 0.
_STAMP_AND_FRAME = struct.Struct("<iII")
_U32 = struct.Struct("<I")
_U64_BOOL = struct.Struct("<Q?")
_F64X2 = struct.Struct("<2d")
_F64_BOOL = struct.Struct("<d?")


def _string(buf: bytearray, text: str) -> None:
    """Append ``text`` as a CDR string (aligned to 4)."""
    raw = text.encode("utf-8")
    buf += bytes(-(len(buf) - 4) % 4)
    buf += _U32.pack(len(raw) + 1)
    buf += raw
    buf.append(0)


def _align(buf: bytearray, size: int) -> None:
    buf += bytes(-(len(buf) - 4) % size)


def recommendation_cdr(
    rec: Any, stamp_ns: int, trip_id: str, decision_id: int, decision_open: bool, other_id: str
) -> bytes:
    """The serialized Recommendation of :func:`.typed.recommendation_msg` with the same
    arguments (``rec``: an engine Recommendation: action, expected_utility, objective,
    yield_cost, intention_known; ``stamp_ns`` >= 0)."""
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    buf = bytearray(CDR_LE)
    buf += _STAMP_AND_FRAME.pack(sec, nanosec, 1)
    buf.append(0)  # header.frame_id's NUL
    _string(buf, trip_id)
    _align(buf, 8)
    buf += _U64_BOOL.pack(int(decision_id), bool(decision_open))
    _string(buf, other_id)
    buf.append(int(rec.action))
    _align(buf, 8)
    eu = rec.expected_utility
    buf += _F64X2.pack(float(eu[0]), float(eu[1]))
    _string(buf, rec.objective)
    _align(buf, 8)
    buf += _F64_BOOL.pack(float(rec.yield_cost), bool(rec.intention_known))
    return bytes(buf)
