"""The node-level kill -9 test with 20 kills (the suite runs it with 3): run it when you change
wbt_ros/durable/, the node's state file or its restart path (docs/contributing.md).

    .venv/bin/python benchmarks/node_crash_kills.py [KILLS]    # default 20, 1 to 100

It is tests/test_node_crash.py itself, with ``$WBT_NODE_CRASH_KILLS`` set: every kill checks that
what the dead node published is on the in-order path and that its state file restores a state no
earlier than its last published belief; the end checks the uninterrupted run's belief bit for bit.
About 1.5 minutes for 20 kills on a shared 2-core machine (one node start-up per kill).  Prints the
wall time; the exit status is pytest's.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str]) -> int:
    kills = argv[0] if argv else "20"
    if not kills.isdigit() or not 1 <= int(kills) <= 100:
        print(f"node_crash_kills: KILLS={kills!r}: expected 1 to 100", file=sys.stderr)
        return 2
    env = {**os.environ, "WBT_NODE_CRASH_KILLS": kills}
    started = time.monotonic()
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests/test_node_crash.py"]
    status = subprocess.call(command, cwd=REPO_ROOT, env=env)
    print(f"node_crash_kills: {kills} kills, {time.monotonic() - started:.0f} s, pytest exit {status}")
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
