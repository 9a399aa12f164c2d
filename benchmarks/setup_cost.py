"""What `python3 bootstrap.py setup` costs a new user: wall time and the size of `.venv/`.

The README quotes these figures; this script is where they come from (issue 31: the README said
"about 840 MB" when the venv was 1.2 GB).  It clones the checkout's HEAD into a temporary
directory (a fresh clone, as a new user has; `--shared DIR` links DIR as `../shared` beside it,
as on CI, so the set-up also installs the ROS tools from `../shared/ros-src`), times
`python3 bootstrap.py setup` there, then prints the venv's size (`du -sk`) and its largest
site-packages entries, with the date (UTC) and the machine's load.  `--venv PATH` only measures an
existing venv (no set-up, no time).

    python3 benchmarks/setup_cost.py --shared ../shared      # minutes: a full set-up
    python3 benchmarks/setup_cost.py --venv .venv             # seconds: this checkout's venv

Units: seconds; MB = 10**6 bytes of allocated blocks (`du -sk` x 1024).  The time
depends on the pip cache (warm after the first set-up on a machine) and the load (printed).
"""

from __future__ import annotations

import argparse
import datetime
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def du_bytes(path: Path) -> int:
    """Disk usage as ``du -sk`` counts it (allocated blocks), in bytes."""
    out = subprocess.run(["du", "-sk", str(path)], capture_output=True, text=True, check=True).stdout
    return int(out.split()[0]) * 1024


def largest(venv: Path, n: int = 6) -> list[tuple[str, int]]:
    sites = list(venv.glob("lib/python3*/site-packages"))
    if not sites:
        return []
    entries = [(p.name, du_bytes(p)) for p in sites[0].iterdir() if p.is_dir() and not p.name.endswith("-info")]
    return sorted(entries, key=lambda e: -e[1])[:n]


def report(venv: Path, seconds: float | None) -> None:
    now = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    load = os.getloadavg()[0]
    print(f"date: {now}  load average (1 min): {load:.1f} on {os.cpu_count()} cores")
    if seconds is not None:
        print(f"bootstrap.py setup: {seconds:.0f} s ({seconds / 60:.1f} min) wall time")
    print(f"venv: {du_bytes(venv) / 1e6:.0f} MB ({venv}, du -sk)")
    for name, size in largest(venv):
        print(f"  {name:<24} {size / 1e6:6.0f} MB")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--venv", type=Path, help="only measure this existing venv (no set-up)")
    p.add_argument("--shared", type=Path, help="linked as ../shared beside the clone (the ROS tool sources, as on CI)")
    args = p.parse_args()
    if args.venv is not None:
        if not (args.venv / "bin" / "python").exists():
            print(f"setup_cost.py: error: {args.venv}: not a venv", file=sys.stderr)
            return 2
        report(args.venv.resolve(), None)
        return 0
    with tempfile.TemporaryDirectory(prefix="wbt-setup-cost-") as tmp:
        clone = Path(tmp) / "wbt_ros"
        subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True)
        if args.shared is not None:
            os.symlink(args.shared.resolve(), Path(tmp) / "shared")
        started = time.monotonic()
        proc = subprocess.run([sys.executable, "bootstrap.py", "setup"], cwd=clone, capture_output=True, text=True)
        seconds = time.monotonic() - started
        if proc.returncode:
            print(f"setup_cost.py: error: bootstrap.py setup failed:\n{proc.stderr[-2000:]}", file=sys.stderr)
            return 1
        report(clone / ".venv", seconds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
