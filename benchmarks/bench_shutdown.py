"""Consecutive stops of ``wbt-node`` under a 1,000 msg/s stream (issue 28 item 8).

    .venv/bin/python benchmarks/bench_shutdown.py --stops 500 [--executor events] [--state-file] [--out stops.json]

Each round starts the node (its own process, ``python -X faulthandler``: a segfault prints the
Python stack of every thread), waits for its ``ready:`` line, lets it take the stream for
0.2-1.0 s, then stops it the next way of the cycle SIGTERM, SIGINT, SIGINT twice (1-50 ms
apart, as ``ros2 launch``'s Ctrl-C sends the terminal's and launch's).  A stop is clean when the
exit status is 0 and the log holds no ``Traceback``.  The stream is ``interaction/robot_action``
(std_msgs/String, reliable, depth 1000) from this process, on for the whole run: the node is
stopped with its queue busy.  Prints one JSON line per unclean stop (its log's tail), the counts
so far every 25 stops, then the counts: stops, exits by status, tracebacks; ``--out`` writes the
same as JSON.  The node's
start-up (1-5 s, DDS discovery) dominates: 500 stops take about 20-40 minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import collections
import json
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from node_setup import REPO_ROOT, model_file, node_command, private_ros_environment

#: How long a node may take to print ``ready:`` / to exit after the signal (s), loaded machine.
START_S, EXIT_S = 60.0, 30.0
CYCLE = ("SIGTERM", "SIGINT", "SIGINT twice")


class Stream:
    """``rate`` robot actions per second on ``namespace``'s input topic, from a thread."""

    def __init__(self, namespace: str, rate: float):
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions

        from msg_adapters.inputs import INPUT_TOPICS
        from msg_adapters.ros_types import interface_class

        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)  # SIGINT/SIGTERM end the run: main()
        self.node = rclpy.create_node("bench_shutdown_stream", namespace=namespace)
        topic = "interaction/robot_action"
        self.msg_type = interface_class(INPUT_TOPICS[topic])
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.node.create_publisher(self.msg_type, topic, qos)
        self.rate, self.sent, self.running = rate, 0, True
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        msgs = [self.msg_type(data="yield"), self.msg_type(data="unyield")]
        start = time.monotonic()
        while self.running:
            due = int((time.monotonic() - start) * self.rate)
            while self.sent < due:
                self.pub.publish(msgs[self.sent % 2])
                self.sent += 1
            time.sleep(0.005)

    def close(self) -> None:
        import rclpy

        self.running = False
        self.thread.join()
        self.node.destroy_node()
        rclpy.try_shutdown()


def one_stop(command: list[str], log: Path, how: str, rng: random.Random) -> tuple[int | None, str]:
    """Start, wait for ready, stop ``how``; (exit status or None when it never got ready, log)."""
    with open(log, "wb") as out:
        proc = subprocess.Popen(command, cwd=REPO_ROOT, stdout=out, stderr=subprocess.STDOUT)
    try:
        return _stop(proc, log, how, rng)
    except BaseException:  # the run itself interrupted: no node left behind
        proc.kill()
        proc.wait()
        raise


def _stop(proc: subprocess.Popen, log: Path, how: str, rng: random.Random) -> tuple[int | None, str]:
    deadline = time.monotonic() + START_S
    while "ready:" not in log.read_text(errors="replace"):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            proc.wait()
            return None, log.read_text(errors="replace")
        time.sleep(0.05)
    time.sleep(rng.uniform(0.2, 1.0))
    proc.send_signal(signal.SIGTERM if how == "SIGTERM" else signal.SIGINT)
    if how == "SIGINT twice":
        time.sleep(rng.uniform(0.001, 0.05))
        proc.send_signal(signal.SIGINT)
    try:
        status = proc.wait(timeout=EXIT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        status = -999  # hung
    return status, log.read_text(errors="replace")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stops", type=int, default=500)
    parser.add_argument("--executor", default="events", choices=("events", "single_threaded"))
    parser.add_argument("--rate", type=float, default=1000.0, help="stream messages/s (default 1000)")
    parser.add_argument("--model", help="model file (default: the shipped one)")
    parser.add_argument("--state-file", action="store_true", help="with checkpoints (one state file, every round)")
    parser.add_argument("--out", help="write the counts and the unclean stops as JSON")
    parser.add_argument("--seed", type=int, default=28)
    args = parser.parse_args()
    private_ros_environment()
    work = Path(tempfile.mkdtemp(prefix="bench_shutdown_"))
    namespace = f"/stop{random.randrange(1 << 30)}"
    params = [f"state_file:={work / 'belief.json'}"] if args.state_file else []
    command = node_command(namespace, model_file(args.model, work), args.executor, *params)
    command[1:1] = ["-X", "faulthandler"]
    rng = random.Random(args.seed)
    signal.signal(signal.SIGTERM, signal.default_int_handler)  # SIGTERM, like Ctrl-C, ends the run with its counts
    stream = Stream(namespace, args.rate)
    exits: collections.Counter[str] = collections.Counter()
    unclean, tracebacks = [], 0
    started = time.monotonic()
    try:
        for k in range(args.stops):
            how = CYCLE[k % len(CYCLE)]
            status, text = one_stop(command, work / "node.log", how, rng)
            exits[str(status)] += 1
            traceback = "Traceback" in text or "Fatal Python error" in text
            tracebacks += traceback
            if status != 0 or traceback:
                unclean.append({"stop": k, "how": how, "status": status, "log_tail": text[-3000:]})
                print(json.dumps(unclean[-1]), flush=True)
            if (k + 1) % 25 == 0:  # progress: a run cut short still tells its figure
                print(json.dumps({"after": k + 1, "exits": dict(exits), "tracebacks": tracebacks}), flush=True)
    except KeyboardInterrupt:
        pass  # the counts so far
    finally:
        stream.close()
    result = {
        "stops": sum(exits.values()),
        "executor": args.executor,
        "state_file": args.state_file,
        "rate": args.rate,
        "exits": dict(exits),
        "tracebacks": tracebacks,
        "seconds": round(time.monotonic() - started, 1),
        "sent": stream.sent,
    }
    print(json.dumps(result), flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps({**result, "unclean": unclean}, indent=1))
    return 0 if not unclean else 1


if __name__ == "__main__":
    sys.exit(main())
