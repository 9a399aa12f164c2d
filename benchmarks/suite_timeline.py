"""Which xdist worker ran what, and when: the suite's critical path.

Run the suite with ``WBT_TEST_TIMELINE=/tmp/tl`` set (tests/conftest.py then appends every
test's start and end, wall clock in seconds, to ``/tmp/tl.<worker>``), then::

    .venv/bin/python benchmarks/suite_timeline.py /tmp/tl

It prints, per worker, each run of consecutive tests of one xdist group (tests/conftest.py
``XDIST_GROUPS``; else the module) with its start offset and length in seconds, the worker's
busy and idle time, then the longest groups.  The wall time of a run on N workers is the last
worker's end: a long group handed out last is what to move (conftest ``FIRST_GROUPS``) or split.
"""

from __future__ import annotations

import argparse
import glob
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from conftest import XDIST_GROUPS  # noqa: E402


def group_of(nodeid: str) -> str:
    module = nodeid.split("::", 1)[0].rsplit("/", 1)[-1].removesuffix(".py")
    return XDIST_GROUPS.get(module, module)


def read(prefix: str) -> dict[str, list[tuple[float, float, str]]]:
    """worker -> [(start, end, nodeid)] in start order."""
    runs: dict[str, list[tuple[float, float, str]]] = {}
    for path in sorted(glob.glob(f"{glob.escape(prefix)}.*")):
        worker = path.rsplit(".", 1)[-1]
        if not (worker == "main" or worker.startswith("gw")):
            continue  # not a timeline file (e.g. a summary saved beside them)
        rows = []
        for line in Path(path).read_text().splitlines():
            start, end, nodeid = line.split(" ", 2)
            rows.append((float(start), float(end), nodeid))
        kept, reach = [], 0.0  # a test inside another's span is a nested pytest run (colcon test): not the worker's
        for row in sorted(rows):
            if row[0] >= reach:
                kept.append(row)
            reach = max(reach, row[1])
        runs[worker] = kept
    return runs


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("prefix", help="the WBT_TEST_TIMELINE value of the run")
    parser.add_argument("--top", type=int, default=15, help="longest groups listed (default 15)")
    args = parser.parse_args()
    runs = read(args.prefix)
    if not runs:
        print(f"no {args.prefix}.* files", file=sys.stderr)
        return 1
    t0 = min(rows[0][0] for rows in runs.values())
    t_end = max(rows[-1][1] for rows in runs.values())
    totals: dict[str, float] = defaultdict(float)
    for worker, rows in runs.items():
        busy = sum(end - start for start, end, _ in rows)
        print(f"{worker}: {len(rows)} tests, busy {busy:.0f} s, ends at {rows[-1][1] - t0:.0f} s "
              f"(idle {t_end - rows[-1][1]:.0f} s at the end)")  # fmt: skip
        spans: list[list] = []  # [group, start, end, tests]
        for start, end, nodeid in rows:
            group = group_of(nodeid)
            totals[group] += end - start
            if spans and spans[-1][0] == group:
                spans[-1][2], spans[-1][3] = end, spans[-1][3] + 1
            else:
                spans.append([group, start, end, 1])
        for group, start, end, n in spans:
            if end - start >= 5:
                print(f"  {start - t0:6.0f} s +{end - start:5.0f} s  {group} ({n} tests)")
    print(f"wall {t_end - t0:.0f} s; longest groups (summed test time):")
    for group, seconds in sorted(totals.items(), key=lambda kv: -kv[1])[: args.top]:
        print(f"  {seconds:6.0f} s  {group}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
