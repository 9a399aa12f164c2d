"""A serialized ``wbt_msgs/msg/InteractionEvent`` -> ``StampedEvent``, without rclpy's message.

Why: the node's typed subscription is raw (rclpy hands its callback the CDR bytes), because
building the generated message costs an ``InteractionEvent``, a ``Header`` and three ``Time``
objects per input (their constructors were ~5 % of the node's callback time), and reading it
back through properties costs as much again.  :func:`stamped_event_from_cdr` reads the common
case straight from the bytes -- XCDR1 little-endian, as Fast DDS sends it in Jazzy, a valid
stamp, known identities, a contributor or an action -- and gives the very ``StampedEvent``
:func:`.typed.stamped_event_from_message` gives for the message rclpy would have built from the
same bytes.  Anything else (another encapsulation, a string rclpy would cut at an embedded NUL
or decode with replacement characters, an id not seen before, a rider report, any field out of
range) returns None: the caller then deserializes with rclpy and takes the message path, so
every rejection keeps its text and every new id its check.

Layout (the encapsulation header's 4 bytes, then the fields, each aligned to its size counted
from the end of that header): ``header.stamp`` (int32 sec, uint32 nanosec), five strings
(uint32 length with the NUL, the bytes, NUL: ``header.frame_id``, ``trip_id``, ``rider_id``,
``other_id``, ``producer``), then ``kind``, ``contributor``, ``action`` (uint8), then
``wellbeing`` and ``trust`` (float64, not read here: a rider report takes the message path).
"""

from __future__ import annotations

import struct

from wbt_ros.engine.events import Event
from wbt_ros.engine.text_bounds import KNOWN_IDS
from wbt_ros.timeline import StampedEvent

from .typed import ACTION_EVENTS, CONTRIBUTOR_EVENTS, KIND_CONTRIBUTOR

#: The encapsulation header of XCDR1 little-endian (CDR_LE) with no options.
CDR_LE = b"\x00\x01\x00\x00"
_STAMP = struct.Struct("<iI")
_LENGTH = struct.Struct("<I")
_ENUMS = struct.Struct("<BBB")


def stamped_event_from_cdr(data: bytes, source: str = "") -> StampedEvent | None:
    """The stamped event of a serialized InteractionEvent in the common case (module
    docstring), or None: deserialize with rclpy and read the message instead."""
    if data[:4] != CDR_LE:
        return None
    try:
        sec, nanosec = _STAMP.unpack_from(data, 4)
        pos = 12
        texts = []
        for _ in range(5):  # frame_id, trip_id, rider_id, other_id, producer
            pos += -(pos - 4) % 4
            (length,) = _LENGTH.unpack_from(data, pos)
            end = pos + 3 + length  # the NUL
            raw = data[pos + 4 : end]
            if length < 1 or len(raw) != length - 1 or data[end : end + 1] != b"\x00" or b"\x00" in raw:
                return None
            texts.append(raw.decode("utf-8"))  # strict: rclpy would replace what does not decode
            pos = end + 1
        kind, who, action = _ENUMS.unpack_from(data, pos)
    except (struct.error, UnicodeDecodeError):
        return None
    if not (0 < sec or (sec == 0 and nanosec)) or nanosec >= 1_000_000_000:
        return None
    _, trip, rider, other, producer = texts
    known = KNOWN_IDS
    if not (trip in known and other in known and producer in known and rider in known):
        return None
    event: Event
    if kind == KIND_CONTRIBUTOR:
        if who not in CONTRIBUTOR_EVENTS:
            return None
        event = CONTRIBUTOR_EVENTS[who]
    elif kind in ACTION_EVENTS and action in (0, 1):
        event = ACTION_EVENTS[kind][action]
    else:
        return None
    return StampedEvent(sec * 1_000_000_000 + nanosec, event, trip, other, producer, source, rider_id=rider)
