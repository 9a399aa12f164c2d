"""The producer and listener of the node-level kill -9 test (tests/test_node_crash.py): a
reordered stream of typed events at 1,000 messages/s on sim time, paced by what the node has
published, and every output of the node tagged with the wall time its writer sent it.

Time: the node runs with ``use_sim_time``; this feeder publishes ``/clock`` (every
:data:`STEP_NS`, :data:`CLOCK_LEAD_NS` ahead of its own clock) and is the only clock, so it
can stand still while the node is dead (as ``ros2 bag play --clock`` pauses): a restart then
finds the same "now" as the kill, and an event the dead process had not made durable can be
sent again without being too old.

Flow control: the clock only moves on while it is at most :data:`LAG_NS` ahead of the latest
stamp the node has published a belief for (``BeliefState.header.stamp``, the newest event
inserted, published only after the input was made durable).  All events come from one
writer, so the node takes them in send order: once it has published the belief of the event
stamped ``s`` (sent at ``s`` or later), every event sent before that one is durable.  What a
kill can lose is therefore sent after ``clock - LAG_NS - STEP_NS``, and
:meth:`Feeder.resend_after` sends it again (the node drops what it has by key).  The DDS
queues (depth 1000) never fill.  :attr:`Feeder.sent` logs every message sent, with the clock
the node had then, for the test's shadow of the node's states.

Outputs are tagged with the ``source_timestamp`` of their sample (the writer's wall clock), so
what a dead process published is told apart from what its successor publishes without any
sleep.
"""

from __future__ import annotations

import random
import threading
import time
from dataclasses import dataclass

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from wbt_msgs.msg import BeliefState, InteractionEvent, Recommendation

from msg_adapters.diagnostics import status_from_message
from msg_adapters.ros_types import DIAGNOSTIC_ARRAY_TYPE, interface_class
from wbt_ros import contract

#: Sim-time step of the feeder's clock: /clock is published once per step, then the events due.
STEP_NS = 10_000_000
#: How far the clock may run ahead of the newest stamp the node has published a belief for.
LAG_NS = 50_000_000
#: How far /clock is published ahead of the feeder's own clock: an event is never stamped ahead
#: of the node's clock even when the node takes it before the /clock messages sent before it
#: (it drains its input queue in one callback), so none is "scheduled" and the node's states
#: are those of tests/test_node_crash.py's shadow.  The node's reorder window must exceed
#: LEAD + 2 LAG + STEP + jitter so that no event is too old either.
CLOCK_LEAD_NS = 300_000_000
#: Start of the stream on the sim clock (2027-01-15, a plausible wall time).
T0_NS = 1_800_000_000 * 10**9

#: One full interaction cycle (contributor robot, other's action, contributor scooter, rider
#: intention, scooter action), as the multi-producer bench sends it: (role, kind, contributor).
CYCLE = (
    ("planner", InteractionEvent.KIND_CONTRIBUTOR, 0),
    ("perception", InteractionEvent.KIND_OTHER_ACTION, 0),
    ("planner", InteractionEvent.KIND_CONTRIBUTOR, 1),
    ("hmi", InteractionEvent.KIND_RIDER_INTENTION, 0),
    ("planner", InteractionEvent.KIND_SCOOTER_ACTION, 0),
)


@dataclass(frozen=True)
class Item:
    """One event of the stream: its stamp, when it is sent (stamp + jitter), its fields."""

    stamp_ns: int
    send_ns: int
    producer: str
    kind: int
    contributor: int
    action: int

    def message(self) -> InteractionEvent:
        m = InteractionEvent(producer=self.producer, kind=self.kind, contributor=self.contributor, action=self.action)
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(self.stamp_ns, 1_000_000_000)
        return m


def reordered_stream(n: int, rate: float = 1000.0, jitter_ms: float = 50.0, seed: int = 18) -> list[Item]:
    """``n`` events of full cycles stamped ``1/rate`` apart, each sent a random 0..``jitter_ms``
    after its stamp; in send order (ties by stamp)."""
    rng = random.Random(seed)
    spacing, jitter = int(1e9 / rate), int(jitter_ms * 1e6)
    items = []
    for k in range(n):
        producer, kind, contributor = CYCLE[k % len(CYCLE)]
        stamp = T0_NS + k * spacing
        action = rng.randrange(2) if kind != InteractionEvent.KIND_CONTRIBUTOR else 0
        items.append(Item(stamp, stamp + rng.randrange(jitter + 1), producer, kind, contributor, action))
    return sorted(items, key=lambda it: (it.send_ns, it.stamp_ns))


@dataclass(frozen=True)
class Output:
    """A node output as received: the wall time its writer sent it and what it says."""

    sent_ns: int
    stamp_ns: int
    events_applied: int = 0
    p_wellbeing: bytes = b""
    p_trust: bytes = b""


class Feeder:
    """A ROS node of its own (own Context, executor thread) on one decision node's namespace."""

    def __init__(self, namespace: str, items: list[Item]):
        self.items, self.namespace = items, namespace
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(f"crash_feeder_{time.monotonic_ns() % 10**9}", context=self.context)
        self.lock = threading.Lock()
        self.beliefs: list[Output] = []
        self.recommendations: list[Output] = []
        self.diagnostics: list[tuple[int, dict]] = []
        self.matched = 0  # cumulative count of subscriptions the event publisher matched
        qos = contract.qos_profile(contract.input_qos(contract.INPUT_DEPTH))
        self.pub = self.node.create_publisher(
            InteractionEvent,
            f"{namespace}/{contract.EVENTS}",
            qos,
            event_callbacks=PublisherEventCallbacks(matched=self._on_matched),
        )
        self.clock_pub = self.node.create_publisher(Clock, "/clock", 10)
        stream = contract.qos_profile(contract.stream_qos(contract.OUTPUT_DEPTH))
        latched = contract.qos_profile(contract.latched_qos(contract.OUTPUT_DEPTH))
        self.node.create_subscription(BeliefState, f"{namespace}/{contract.BELIEF_STATE}", self._on_belief, stream)
        self.node.create_subscription(
            Recommendation, f"{namespace}/{contract.RECOMMENDATION}", self._on_recommendation, latched
        )
        self.node.create_subscription(
            interface_class(DIAGNOSTIC_ARRAY_TYPE), contract.DIAGNOSTICS, self._on_diagnostics, 100
        )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        self.now_ns = T0_NS  # the sim clock
        self.next = 0  # index of the next item to send
        self.acked_ns = T0_NS  # newest stamp the node process is known to hold durably (none yet)
        #: (item, the node's clock when it was sent) for every message sent, resent ones too
        self.sent: list[tuple[Item, int]] = []
        self.last_stamp_ns = max((it.stamp_ns for it in items), default=T0_NS)

    # -- callbacks (executor thread) ------------------------------------------------------
    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def _on_matched(self, info) -> None:
        with self.lock:
            self.matched = max(self.matched, int(info.total_count))

    def _on_belief(self, msg, info) -> None:
        out = Output(
            int(info["source_timestamp"]),
            _stamp_ns(msg),
            int(msg.events_applied),
            np.asarray(msg.p_wellbeing, dtype=np.float64).tobytes(),
            np.asarray(msg.p_trust, dtype=np.float64).tobytes(),
        )
        with self.lock:
            self.beliefs.append(out)
            self.acked_ns = max(self.acked_ns, out.stamp_ns)

    def _on_recommendation(self, msg, info) -> None:
        with self.lock:
            self.recommendations.append(Output(int(info["source_timestamp"]), _stamp_ns(msg)))

    def _on_diagnostics(self, msg, info) -> None:
        if not msg.status:
            return
        status = status_from_message(msg)
        if status["hardware_id"] == contract.node_path(self.namespace):
            with self.lock:
                self.diagnostics.append((int(info["source_timestamp"]), status["values"]))

    # -- queries --------------------------------------------------------------------------
    def sent_between(self, kind: str, after_ns: int, before_ns: int) -> list:
        """Outputs of ``kind`` (beliefs, recommendations, diagnostics) sent in that wall interval."""
        with self.lock:
            got = list(getattr(self, kind))
        return [o for o in got if after_ns <= (o[0] if isinstance(o, tuple) else o.sent_ns) < before_ns]

    def wait_for(self, predicate, timeout: float, what: str):
        """Publish the (standing) clock every 20 ms until ``predicate()`` is true; its value."""
        deadline = time.monotonic() + timeout
        while True:
            value = predicate()
            if value:
                return value
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
            self._publish_clock()
            time.sleep(0.02)

    # -- sending (test thread) ------------------------------------------------------------
    def _publish_clock(self) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(self.now_ns + CLOCK_LEAD_NS, 1_000_000_000)
        self.clock_pub.publish(msg)

    def play(self, until_ns: int, timeout: float) -> None:
        """Move the clock on in real time to ``until_ns``, sending each item when due, never
        more than LAG_NS ahead of what the node has acknowledged (until it acknowledged the
        stream's last stamp: a clock running ahead of the node's queue makes its events too old)."""
        wall = time.monotonic()
        while self.now_ns < until_ns:
            with self.lock:
                acked = self.acked_ns
            if acked < self.last_stamp_ns and self.now_ns - acked > LAG_NS:
                self.wait_for(
                    lambda: self.now_ns - self.acked_ns <= LAG_NS or self.acked_ns >= self.last_stamp_ns,
                    timeout,
                    "the node's belief_state",
                )
                wall = time.monotonic()
            self.now_ns += STEP_NS
            self._publish_clock()
            while self.next < len(self.items) and self.items[self.next].send_ns <= self.now_ns:
                self._send(self.items[self.next])
                self.next += 1
            wall += STEP_NS / 1e9
            delay = wall - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -0.02:
                wall = time.monotonic()  # fell behind (a loaded machine): no catch-up burst

    def resend_after(self, send_ns: int) -> int:
        """Send again every item already sent whose send time is at or after ``send_ns``."""
        again = [it for it in self.items[: self.next] if it.send_ns >= send_ns]
        for it in again:
            self._send(it)
        return len(again)

    def _send(self, item: Item) -> None:
        self.sent.append((item, self.now_ns + CLOCK_LEAD_NS))
        self.pub.publish(item.message())

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.executor.shutdown(timeout_sec=5)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _stamp_ns(msg) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
