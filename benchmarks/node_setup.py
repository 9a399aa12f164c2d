"""What the node benchmarks share: the node's command line, the ROS environment (a private
domain on localhost), the model (shipped, or a random one), spawning ``bench_node.py``'s role
processes, and the measurements (monotonic ns, percentiles, the node's RSS)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
BENCH_NODE = Path(__file__).resolve().parent / "bench_node.py"
sys.path.insert(0, str(REPO_ROOT))


def now_ns() -> int:
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


def private_ros_environment() -> None:
    """A ROS_DOMAIN_ID of this run's own (unless set) and localhost discovery."""
    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def model_file(path: str | None, work: Path) -> str:
    """``path``, else the shipped default model, else a random test model saved into ``work``."""
    if path is not None:
        return path
    from wbt_ros.paths import DEFAULT_MODEL

    if DEFAULT_MODEL.exists():
        return str(DEFAULT_MODEL)
    import numpy as np

    from wbt_ros.model import random_model, save_model

    return str(save_model(random_model(np.random.default_rng(0)), work / "random_model.yaml"))


def node_command(namespace: str, model: str, executor: str, *params: str) -> list[str]:
    """``python -m wbt_ros.node`` in ``namespace`` with ``model``, ``executor`` and ``-p`` ``params``."""
    command = [sys.executable, "-m", "wbt_ros.node", "--ros-args", "-r", f"__ns:={namespace}"]
    for param in (f"model_file:={model}", f"executor:={executor}", *params):
        command += ["-p", param]
    return command


def spawn_role(role: str, namespace: str, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(BENCH_NODE), "--role", role, "--namespace", namespace, *extra],
        stdout=subprocess.PIPE,
        text=True,
        cwd=REPO_ROOT,
    )


def wait_ready(proc: subprocess.Popen) -> dict:
    line = proc.stdout.readline()
    if not line:
        raise SystemExit(f"bench_node: {proc.args[3]} process ended before it was ready")
    return json.loads(line)


def percentile_ms(values_ns, q) -> float:
    import numpy as np

    return float(np.percentile(np.asarray(values_ns, dtype=float), q)) / 1e6


def rss_mb(pid: int) -> tuple[float, float]:
    fields = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, value = line.partition(":")
        fields[key] = value.strip()
    return int(fields["VmRSS"].split()[0]) / 1024, int(fields["VmHWM"].split()[0]) / 1024
