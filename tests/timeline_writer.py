"""A node-like writer for the kill -9 test of ``wbt_ros.durable.timeline_log`` (no ROS).

    python tests/timeline_writer.py STATE_FILE [insert|insert_batch]

Drives a ``Timeline`` with :func:`stream` (a reordered stream: stamps 1 ms apart, arrival up
to 50 ms late, the receive clock = arrival), as the node would: per wake-up of 1-20 inputs,
insert each and journal each call (``insert``, the default) or insert them with one
``insert_batch`` journalled as :func:`insert_batch_records` cut at :data:`BATCH_RECORD_BYTES`
(``insert_batch``: several records a wake-up, so a kill can tear a batch), one commit (paced
at ~1,000 inputs/s); a snapshot every 150 inputs.  On start it
restores snapshot + journal and continues with the next input.  Prints ``committed N`` (inputs
0..N-1 durable) after every commit and ``done`` at the end of the stream.
"""

from __future__ import annotations

import random
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from wbt_ros.durable import DurableState, Limits  # noqa: E402
from wbt_ros.durable.timeline_log import insert_batch_records, insert_record, restore, snapshot_document  # noqa: E402
from wbt_ros.engine import BeliefTracker, CompiledModel  # noqa: E402
from wbt_ros.engine.events import Contributor, RiderIntention, RobotAction, ScooterAction  # noqa: E402
from wbt_ros.model import random_model  # noqa: E402
from wbt_ros.timeline import StampedEvent, Timeline  # noqa: E402

N_INPUTS = 2000
#: Record size the batch mode cuts at (bytes): small, so that most wake-ups take several records.
BATCH_RECORD_BYTES = 2048


def fresh_timeline() -> Timeline:
    import numpy as np

    model = random_model(np.random.default_rng(3))
    return Timeline(BeliefTracker(CompiledModel.from_model(model), "tradeoff", 0.3), reorder_window_s=0.25)


def stream(n: int = N_INPUTS, seed: int = 18) -> list[tuple[StampedEvent, int]]:
    """(event, receive time ns) in arrival order: full cycles, each message up to 50 ms late."""
    rng = random.Random(seed)
    t0 = 10**18
    out = []
    for k in range(n):
        cycle = k % 5
        event = [
            Contributor("robot"),
            RobotAction(rng.randrange(2)),
            Contributor("scooter"),
            RiderIntention(rng.randrange(2)),
            ScooterAction(rng.randrange(2)),
        ][cycle]
        producer = ["planner", "perception", "planner", "hmi", "planner"][cycle]
        stamp = t0 + k * 1_000_000
        out.append((StampedEvent(stamp, event, "trip", "bot", producer), stamp + rng.randrange(50_000_000)))
    out.sort(key=lambda x: (x[1], x[0].stamp_ns))
    return out


def journal_batch(timeline: Timeline, group: list[tuple[StampedEvent, int]], first: int) -> list[dict]:
    """``group`` inserted with one insert_batch; its records, each naming its last input ``i``."""
    timeline.insert_batch(group)
    records, k = [], first
    for record in insert_batch_records(group, BATCH_RECORD_BYTES - 16):  # room for the "i" field
        k += len(record["items"])
        records.append({**record, "i": k - 1})
    return records


def main(path: str, mode: str = "insert") -> int:
    store = DurableState(path, Limits(snapshot_every_bytes=1 << 30))
    got = store.recover()
    timeline = fresh_timeline()
    restore(timeline, got, path)
    done = got.records[-1]["i"] + 1 if got.records else (got.snapshot or {}).get("test_inputs", 0)
    print(f"recovered {done}", flush=True)
    rng, inputs = random.Random(done), stream()
    while done < len(inputs):
        group = inputs[done : done + rng.randrange(1, 21)]
        time.sleep(len(group) / 1000)  # the inputs of one wake-up arrive at ~1,000/s
        records = []
        if mode == "insert_batch":
            records = journal_batch(timeline, group, done)
        for k, (se, now_ns) in enumerate(group if mode == "insert" else []):
            try:
                timeline.insert(se, now_ns)
            except Exception:  # noqa: BLE001 -- too old: journalled all the same (it counts)
                pass
            records.append({**insert_record(se, now_ns), "i": done + k})
        store.append(*records)
        store.commit()
        done += len(group)
        print(f"committed {done}", flush=True)  # the node would publish the group's outputs here
        if done // 150 != (done - len(group)) // 150:  # every 150 inputs, whichever process
            store.snapshot({**snapshot_document(timeline), "test_inputs": done})
    print("done", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
