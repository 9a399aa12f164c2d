"""A process that writes trip ends into a rider store as fast as it can, for the kill -9 test.

    python tests/rider_store_writer.py STORE

Every trip adds counts of all ones to one of three riders (round robin), so a sound row
always holds ``trips x ones``; after each commit it prints the running total of trips it
committed (one line, flushed), which the test compares with what survives the kill.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from wbt_ros.model import load_model  # noqa: E402
from wbt_ros.paths import DEFAULT_MODEL  # noqa: E402
from wbt_ros.riders.counts import RiderCounts, zero_counts  # noqa: E402
from wbt_ros.riders.store import RiderStore  # noqa: E402

RIDERS = ("rider-a", "rider-b", "rider-c")


def main(path: str) -> int:
    model = load_model(DEFAULT_MODEL)
    ones = zero_counts(model)
    trip = RiderCounts(ones.fingerprint, 1, {key: table + 1.0 for key, table in ones.tables.items()})
    store = RiderStore(path)
    done = sum(row.trips for row in store.rows())
    print(f"ready {done}", flush=True)
    while True:
        store.record_trip(RIDERS[done % len(RIDERS)], f"trip-{done}", trip, model)
        done += 1
        print(f"committed {done}", flush=True)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1]))
