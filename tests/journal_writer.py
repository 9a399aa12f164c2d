"""A journal writer process for the kill -9 tests of ``wbt_ros.durable``.

    python tests/journal_writer.py STATE_FILE SEED [PREALLOCATE_BYTES]

Recovers ``STATE_FILE`` (snapshot + journal), then for ever: appends a group of 1-20 records
``{"seq": n, "pad": ...}`` continuing from the last recovered seq, commits it, and prints
``committed N`` (the last seq now on disk); every 7th group it takes a snapshot
``{"upto": N, ...}``.  The test kills it with SIGKILL at a random moment and checks that the
reopened state is a prefix of what was written that holds every seq printed as committed.
"""

from __future__ import annotations

import random
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from wbt_ros.durable import DurableState, Limits  # noqa: E402


def last_seq(state: DurableState) -> int:
    got = state.recover()
    upto = -1 if got.snapshot is None else int(got.snapshot["upto"])
    for r in got.records:
        if r["seq"] != upto + 1:
            raise SystemExit(f"journal_writer: seq {r['seq']} after {upto}")
        upto = r["seq"]
    return upto


def main(path: str, seed: int, preallocate: int = 0) -> int:
    rng = random.Random(seed)
    state = DurableState(path, Limits(snapshot_every_bytes=1 << 30, preallocate_bytes=preallocate))
    seq = last_seq(state) + 1
    groups = 0
    print(f"recovered {seq - 1}", flush=True)
    while True:
        group = [{"seq": seq + i, "pad": "x" * rng.randrange(50, 400)} for i in range(rng.randrange(1, 21))]
        state.append(*group)
        state.commit()
        seq += len(group)
        print(f"committed {seq - 1}", flush=True)
        groups += 1
        if groups % 7 == 0:
            state.snapshot({"upto": seq - 1, "pad": "y" * rng.randrange(10, 5000)})


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], int(sys.argv[2]), *map(int, sys.argv[3:4])))
