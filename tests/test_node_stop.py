"""Stopping a ``wbt-node`` process under a 1,000 msg/s stream (issue 28 item 8): SIGTERM,
SIGINT, and SIGINT twice (``ros2 launch``'s Ctrl-C: the terminal's and launch's, a few ms
apart, or the second while the node is releasing) each exit with status 0 and no traceback
(no ``KeyboardInterrupt``, no faulthandler dump).  The 500-stop figure is
``benchmarks/bench_shutdown.py``'s (docs/performance.md)."""

from __future__ import annotations

import signal
import threading
import time

import pytest

pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")

from node_launch import launch, model_files, ros  # noqa: E402,F401
from ros_fixtures import WAIT_S, Probe, node_test_params, unique_namespace, wait_until  # noqa: E402

TOPIC = "interaction/robot_action"
#: (first signal, delay before a second SIGINT or None): the second arrives before the spin
#: loop has seen the first (5 ms) or while the node is releasing (150 ms).
STOPS = [(signal.SIGTERM, None), (signal.SIGINT, None), (signal.SIGINT, 0.005), (signal.SIGINT, 0.15)]
STOP_IDS = ["SIGTERM", "SIGINT", "SIGINT-twice-5ms", "SIGINT-twice-150ms"]


class Stream:
    """``rate`` robot actions per second on the probe's publisher, from a thread."""

    def __init__(self, probe, rate: float = 1000.0):
        self.probe, self.rate, self.sent = probe, rate, 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        start = time.monotonic()
        while not self._stop.is_set():
            while self.sent < int((time.monotonic() - start) * self.rate):
                self.probe.send(TOPIC, ("yield", "unyield")[self.sent % 2])
                self.sent += 1
            time.sleep(0.005)

    def close(self):
        self._stop.set()
        self._thread.join(timeout=5)


@pytest.mark.parametrize(
    "first,second_after", STOPS, ids=["SIGTERM", "SIGINT", "SIGINT-twice-5ms", "SIGINT-twice-150ms"]
)
def test_a_stop_under_a_stream_exits_0_with_no_traceback(first, second_after, model_files, launch):
    ns = unique_namespace("stop")
    node, probe = launch(ns, probe_type=Probe, **node_test_params(model_files, executor="events"))
    stream = Stream(probe)
    try:
        assert wait_until(lambda: stream.sent >= 300, WAIT_S)
        assert probe.wait_diagnostics(lambda d: int(d["values"]["inputs_accepted"]) > 0)  # it is taking them
        node.proc.send_signal(first)
        if second_after is not None:
            time.sleep(second_after)
            node.proc.send_signal(signal.SIGINT)
        status = node.proc.wait(timeout=WAIT_S)
    finally:
        stream.close()
    log = node.log()
    assert status == 0, log[-3000:]
    assert "Traceback" not in log and "KeyboardInterrupt" not in log and "Fatal Python error" not in log, log[-3000:]
