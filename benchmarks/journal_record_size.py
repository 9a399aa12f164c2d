#!/usr/bin/env python3
"""How large one journalled input is, and how many fit one journal record: the figures in
``wbt_ros/durable/timeline_log.py``'s docstring ("A batch in records") come from here.

    .venv/bin/python benchmarks/journal_record_size.py

The input is the largest ordinary one: a typed ``interaction/events`` RiderReport with both
scores, its trip, rider, other and producer ids at the 64-character bound, read from a real
``wbt_msgs/InteractionEvent`` the way the node's input path reads it
(``typed.stamped_event_from_message(msg, "interaction/events")``), journalled as
``[event dict, receive time]`` in compact JSON (``timeline_log.insert_batch_records``).  Prints
its bytes, a full wake-up's batch (``MAX_BATCH_INPUTS``) in bytes and in records, the inputs of
the first record, and the same with 10-character ids.  Deterministic (no timing); needs wbt_msgs.
"""

from __future__ import annotations

import json

from msg_adapters import typed
from wbt_ros.contract import EVENTS
from wbt_ros.durable.records import MAX_RECORD_BYTES
from wbt_ros.durable.timeline_log import insert_batch_records
from wbt_ros.engine import RiderReport
from wbt_ros.engine.text_bounds import MAX_ID_CHARS
from wbt_ros.timeline import MAX_BATCH_INPUTS, StampedEvent

NOW_NS = 1_767_225_600_123_456_789  # 2026-01-01, a receive time with every digit


def journalled_input(id_chars: int) -> StampedEvent:
    """The stamped event the node journals for the largest RiderReport with ids of ``id_chars``."""
    ids = "x" * id_chars
    built = StampedEvent(NOW_NS, RiderReport(3.3333333333333335, 6.666666666666667), ids, ids, ids, "", ids)
    return typed.stamped_event_from_message(typed.interaction_event_msg(built), EVENTS)


def main() -> None:
    for chars in (MAX_ID_CHARS, 10):
        se = journalled_input(chars)
        one = len(json.dumps([se.to_dict(), NOW_NS], separators=(",", ":")).encode("utf-8"))
        records = insert_batch_records([(se, NOW_NS)] * MAX_BATCH_INPUTS)
        print(
            f"ids of {chars} characters: one input {one} bytes; a batch of {MAX_BATCH_INPUTS}: "
            f"{one * MAX_BATCH_INPUTS / 1000:.0f} kB in {len(records)} records of at most "
            f"{MAX_RECORD_BYTES} bytes, {len(records[0]['items'])} inputs in the first"
        )


if __name__ == "__main__":
    main()
