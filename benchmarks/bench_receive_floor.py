#!/usr/bin/env python3
"""The CPU floor of receiving ``bench_node.py --scene multi-producer`` in Python/rclpy: what a
subscriber process that does nothing with the messages costs per message.

    .venv/bin/python benchmarks/bench_receive_floor.py            # events, raw, single; 20 s each
    .venv/bin/python benchmarks/bench_receive_floor.py --modes events --duration 60

The same three producer processes as the node's scene (``tests/event_producer.py``: planner,
perception and HMI roles, 1,000 typed ``InteractionEvent``/s combined, each sent 0-50 ms after
its stamp) publish to one subscriber process with an empty callback, on the node's input QoS:
``events`` (rclpy's EventsExecutor, the node's default), ``raw`` (the same with ``raw=True``:
the serialized bytes, no Python message built; both spun by ``spin_once`` in a Python loop, as
the node was until session 13), ``raw_until`` (``raw`` spun by the executor's own loop,
``spin_until_future_complete``, back in Python every 0.05 s: how the node spins now), ``single``
(SingleThreadedExecutor) or ``poll``
(no callback per message: the raw subscription is on a node no executor spins, and a timer of
``--poll-s`` on the EventsExecutor takes whatever has queued, with ``take_message`` as the node's
drain does: what receiving would cost if the node were not woken per message).
Prints the subscriber process's CPU time (user + system, /proc) per message sent, split by
thread (the Python thread; FastDDS's ``dds.*`` receive threads), and the load average before
and after.  The node's own figure (``bench_node.py``) minus this one is what the node does
with a message beyond receiving it.  Not a test: figures depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from node_contention import cpu_seconds, load_average, thread_cpu_seconds
from node_multi_producer import _run_producers, _start_producers, multi_producer_plans
from node_setup import REPO_ROOT, private_ros_environment

#: The subscriber process: prints "ready", then spins until terminated.
_SUBSCRIBER = r"""
import sys
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from wbt_msgs.msg import InteractionEvent
from wbt_ros import contract

mode, topic = sys.argv[1], sys.argv[2]
rclpy.init()
node = rclpy.create_node("receive_floor")
qos = contract.qos_profile(contract.input_qos(contract.INPUT_DEPTH))
if mode == "poll":  # the subscription on a node the executor never sees; a timer takes what queued
    polled = rclpy.create_node("receive_floor_polled")
    sub = polled.create_subscription(InteractionEvent, topic, lambda msg: None, qos, raw=True)

    def take_all():
        with sub.handle:
            while sub.handle.take_message(InteractionEvent, True) is not None:
                pass

    node.create_timer(float(sys.argv[3]), take_all)
else:
    node.create_subscription(InteractionEvent, topic, lambda msg: None, qos, raw=mode in ("raw", "raw_until"))
executor = SingleThreadedExecutor() if mode == "single" else EventsExecutor()
executor.add_node(node)
print("ready", flush=True)
try:
    if mode == "raw_until":  # the executor's own loop, as wbt-node spins: Python every 0.05 s, not per callback
        from rclpy.task import Future

        while rclpy.ok():
            executor.spin_until_future_complete(Future(), timeout_sec=0.05)
    else:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.25)
except BaseException:
    pass
"""


def measure(
    mode: str, duration: float, work: Path, poll_s: float = 0.002, rate: float = 1000.0, jitter_ms: float = 50.0
) -> dict:
    """One run of ``mode``: the subscriber's CPU per message sent (``us_per_message``), by thread
    (``threads_us``), the messages sent and the load averages before and after."""
    from wbt_ros import contract

    namespace = f"/receive_floor{os.getpid()}_{mode}"
    sub = subprocess.Popen(
        [sys.executable, "-c", _SUBSCRIBER, mode, f"{namespace}/{contract.EVENTS}", str(poll_s)],
        stdout=subprocess.PIPE,
        text=True,
        cwd=REPO_ROOT,
    )
    try:
        if sub.stdout is None or sub.stdout.readline().strip() != "ready":
            raise SystemExit(f"bench_receive_floor: the {mode} subscriber did not start")
        plans, _, n = multi_producer_plans(rate, duration, jitter_ms)
        load_before = load_average()
        producers = _start_producers(plans, namespace, False, work)
        cpu0, threads0 = cpu_seconds(sub.pid), thread_cpu_seconds(sub.pid)
        _run_producers(producers, sub.pid, duration)
        cpu, threads = cpu_seconds(sub.pid) - cpu0, thread_cpu_seconds(sub.pid)
    finally:
        sub.terminate()
        sub.wait(timeout=10)
    split = sorted(((v - threads0.get(k, 0.0), k) for k, v in threads.items()), reverse=True)
    return {
        "mode": mode,
        "messages": n,
        "duration": duration,
        "cpu_s": cpu,
        "us_per_message": cpu / max(1, n) * 1e6,
        "threads_us": {name: s / max(1, n) * 1e6 for s, name in split if s > 0},
        "load_before": load_before,
        "load_after": load_average(),
    }


def describe(m: dict) -> str:
    """:func:`measure`'s result as one line."""
    shown = ", ".join(f"{name} {us:.0f}" for name, us in m["threads_us"].items())
    return (
        f"{m['mode']}: {m['messages']} messages in {m['duration']:g} s, subscriber CPU {m['cpu_s']:.2f} s = "
        f"{m['us_per_message']:.0f} us per message (by thread, us per message: {shown}); "
        f"load average before {m['load_before']}, after {m['load_after']}"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--modes", default="events,raw,single", help="comma-separated: events, raw, raw_until, single, poll"
    )
    parser.add_argument("--poll-s", type=float, default=0.002, help="poll: the timer's period (default 0.002 s)")
    parser.add_argument("--duration", type=float, default=20.0, help="seconds of sending per mode (default 20)")
    args = parser.parse_args()
    modes = args.modes.split(",")
    unknown = set(modes) - {"events", "raw", "raw_until", "single", "poll"}
    if unknown:
        parser.error(f"unknown mode(s) {sorted(unknown)}")
    private_ros_environment()
    work = Path(tempfile.mkdtemp(prefix="bench_receive_floor_"))
    print(
        f"receive floor: 3 producer processes, 1000 typed events/s, jitter 0..50 ms, empty callback; "
        f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}",
        flush=True,
    )
    for mode in modes:
        print(describe(measure(mode, args.duration, work, args.poll_s)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
