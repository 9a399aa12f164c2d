"""What the multi-producer scene measures about the machine and the node process: CPU hogs
(``--cpu-hog N``: N busy-loop processes for the whole run), the node's CPU time (from
``/proc/<pid>/stat``, user + system, in seconds) and the load average."""

from __future__ import annotations

import os
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

#: A busy loop in a process of its own: one core's worth of contention each.
_HOG = "while True:\n    pass\n"


@contextmanager
def cpu_hogs(n: int):
    """Start ``n`` busy-loop processes; kill them (by their own pids) when the block ends."""
    hogs = [subprocess.Popen([sys.executable, "-c", _HOG]) for _ in range(max(0, n))]
    try:
        yield hogs
    finally:
        for h in hogs:
            h.kill()
        for h in hogs:
            h.wait(timeout=10)


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far (its threads included), in seconds."""
    stat = Path(f"/proc/{pid}/stat").read_text()
    fields = stat[stat.rindex(")") + 2 :].split()  # after "pid (comm) "; comm may hold spaces
    utime, stime = int(fields[11]), int(fields[12])  # fields 14 and 15 of proc(5)
    return (utime + stime) / os.sysconf("SC_CLK_TCK")


def thread_cpu_seconds(pid: int) -> dict[str, float]:
    """User + system CPU time so far of each of process ``pid``'s threads, summed by thread name
    (``comm``, e.g. the executor's and the middleware's own threads), in seconds; a thread that
    ended in between is not listed (its time is in :func:`cpu_seconds` only)."""
    out: dict[str, float] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            stat = (task / "stat").read_text()
        except OSError:  # ended meanwhile
            continue
        name = stat[stat.index("(") + 1 : stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2 :].split()
        out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return out


def load_average() -> str:
    """The 1, 5 and 15 minute load averages, as ``uptime`` prints them."""
    return " ".join(f"{x:.2f}" for x in os.getloadavg())
