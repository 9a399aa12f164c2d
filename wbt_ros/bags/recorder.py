"""``wbt record``: capture the node's input topics (and optionally its outputs) into a bag.

Like ``ros2 bag record``: raw (CDR) subscriptions, one channel per fully-qualified topic, each
message stamped with its receive time (``log_time``) and the publisher's source time
(``publish_time``).  The bag is a rosbag2 bag folder (``NAME/NAME_0.mcap`` + ``metadata.yaml``),
or a bare MCAP file when the name ends in ``.mcap``.  It is written to a temporary file or
folder and moved into place only when recording stops cleanly -- after ``duration_s``, on
SIGINT (Ctrl-C) or on SIGTERM -- so the named bag is always complete and indexed; an existing
one is never overwritten.

Each topic's ``offered_qos_profiles`` are what its publishers offer, as rosbag2 records them:
one profile per publisher the ROS graph shows when the topic's first message arrives (or, for
a topic that got none, when recording stops; none seen: an empty list).  Discovery does not
carry a publisher's history or depth, so those are ``unknown`` and 0, as in rosbag2's bags.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from msg_adapters.inputs import ALL_INPUT_TOPICS
from msg_adapters.outputs import OUTPUT_TOPICS
from msg_adapters.query import QUERY_TYPE
from msg_adapters.ros_types import DIAGNOSTIC_ARRAY_TYPE, interface_class
from msg_adapters.typed import BELIEF_STATE_TYPE, RECOMMENDATION_TYPE, available

from .. import contract
from ..contract import DIAGNOSTICS
from ..ros_session import RosSession, ros_session
from .bag_writer import BagFolderWriter, BagWriter, open_writer

#: History depth of the recorder's subscriptions (what it can queue between spins).
RECORD_DEPTH = 100


@dataclass
class RecordingResult:
    path: Path
    message_count: int
    duration_s: float
    stopped_by: str  # "duration" | "SIGINT" | "SIGTERM" | "stop()"


def recorded_topics(with_outputs: bool) -> dict[str, tuple[str, bool]]:
    """Relative (or absolute) topic -> (ROS type, transient local)."""
    topics = {t: (ty, False) for t, ty in ALL_INPUT_TOPICS.items() if available() or not ty.startswith("wbt_msgs/")}
    if with_outputs:
        topics.update({t: (ty, contract.is_latched(t)) for t, ty in OUTPUT_TOPICS.items()})
        if available():
            topics[contract.RECOMMENDATION] = (RECOMMENDATION_TYPE, True)
            topics[contract.BELIEF_STATE] = (BELIEF_STATE_TYPE, False)
            topics[contract.QUERY] = (QUERY_TYPE, True)  # only a node with query_costs set publishes it
        topics[DIAGNOSTICS] = (DIAGNOSTIC_ARRAY_TYPE, False)
    return topics


class Recorder:
    """Subscribes and writes; ``run()`` blocks until the duration passes or ``stop()`` is called."""

    def __init__(
        self,
        out: str | Path,
        namespace: str = "",
        with_outputs: bool = False,
        duration_s: float | None = None,
        log: Callable[[str], None] = lambda line: None,
    ):
        self.out, self.namespace, self.with_outputs = Path(out), namespace, with_outputs
        self.duration_s, self.log = duration_s, log
        self._stop = threading.Event()
        self._stopped_by = "duration"
        self.subscribed = threading.Event()  # set once every subscription exists
        self.topic_names: list[str] = []
        #: messages written per fully qualified topic (read by other threads: a harness waiting
        #: for the latched values before it starts publishing)
        self.received: dict[str, int] = {}

    def stop(self, why: str = "stop()") -> None:
        self._stopped_by = why
        self._stop.set()

    def run(self) -> RecordingResult:
        writer = open_writer(self.out, custom_data=self._info())  # refuses an existing bag before anything else
        try:
            with ros_session("wbt_recorder", self.namespace) as session:
                types = self._subscribe(session, writer)
                writer.add_metadata("wbt_recording", self._info())
                self.subscribed.set()
                self.log(
                    f"recording {len(types)} topic(s) to {self.out} "
                    + (f"for {self.duration_s:g} s" if self.duration_s else "until Ctrl-C")
                )
                started = time.monotonic()
                deadline = None if self.duration_s is None else started + self.duration_s
                watch = _NodeWatch(session, types, self.log) if self.with_outputs else None
                while not self._stop.is_set():
                    if deadline is not None and time.monotonic() >= deadline:
                        break
                    session.spin_once(0.05)
                    if watch is not None and watch.check():
                        watch = None
                drain(session, lambda: writer.message_count)
                elapsed = time.monotonic() - started
                for name, type_name in types.items():  # topics that got no message: their publishers now
                    if not writer.has_topic(name):
                        writer.add_topic(name, type_name, offered_qos=offered_qos(session, name))
        except BaseException:
            writer.abort()
            raise
        path = writer.close()
        return RecordingResult(path, writer.message_count, elapsed, self._stopped_by)

    def _info(self) -> dict[str, str]:
        """What the bag is (metadata.yaml's custom_data and the ``wbt_recording`` record)."""
        return {
            "recorder": "wbt record",
            "namespace": self.namespace or "/",
            "outputs": str(self.with_outputs).lower(),
        }

    def _subscribe(self, session: RosSession, writer: BagWriter | BagFolderWriter) -> dict[str, str]:
        """A raw subscription a topic; its channel is added at its first message, with the QoS its
        publishers offer then.  Returns fully qualified topic -> type."""
        types = {}
        for topic, (type_name, latched) in recorded_topics(self.with_outputs).items():
            qos = contract.qos_profile(contract.QosSpec(RECORD_DEPTH, latched))
            sub = session.node.create_subscription(interface_class(type_name), topic, lambda m: None, qos, raw=True)
            name = sub.topic_name  # fully qualified, as rosbag2 records it

            def on_message(data, info, name=name, type_name=type_name):
                if not writer.has_topic(name):
                    writer.add_topic(name, type_name, offered_qos=offered_qos(session, name))
                received = int(info.get("received_timestamp") or 0) or time.time_ns()
                source = int(info.get("source_timestamp") or 0) or received
                writer.write_raw(name, data, received, source, writer.message_count)
                self.received[name] = self.received.get(name, 0) + 1

            sub.callback = on_message
            types[name] = type_name
            self.topic_names.append(name)
        return types


class _NodeWatch:
    """With ``--outputs``: says once when the recorder's ROS graph first shows a publisher of the
    node's ``recommended_action`` (from then on its outputs are recorded; a harness waits for this
    line before it publishes), and once, after ``HINT_S``, that none is seen yet and what to check."""

    HINT_S = 10.0
    PERIOD_S = 0.1

    def __init__(self, session: RosSession, types: dict[str, str], log: Callable[[str], None]):
        self.session, self.log = session, log
        self.topic = next(t for t in types if t.endswith("/" + contract.RECOMMENDED_ACTION))
        self.started = self.last = time.monotonic()
        self.hinted = False

    def check(self) -> bool:
        """True once the publisher is seen (and said); at most one graph query per PERIOD_S."""
        now = time.monotonic()
        if now - self.last < self.PERIOD_S:
            return False
        self.last = now
        if self.session.node.count_publishers(self.topic):
            self.log(f"the node's outputs are seen ({self.topic} has a publisher): recording them")
            return True
        if not self.hinted and now - self.started >= self.HINT_S:
            self.hinted = True
            self.log(
                f"no publisher of {self.topic} after {self.HINT_S:g} s: is wbt-node running with the "
                "same ROS_DOMAIN_ID and namespace? (still recording)"
            )
        return False


def offered_qos(session: RosSession, topic: str) -> list[Any]:
    """The QoS each publisher of ``topic`` offers, as the ROS graph shows them (rosbag2 records these)."""
    return [_qos(info.qos_profile) for info in session.node.get_publishers_info_by_topic(topic)]


def _qos(profile) -> Any:
    """An rclpy QoSProfile as rosbags' Qos (the enums' values are rmw's in both)."""
    # rosbags (the 'bags' extra) on use: without it open_writer has already said what to install
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    def duration(d) -> QosTime:
        return QosTime(*divmod(int(d.nanoseconds), 1_000_000_000))

    return Qos(
        QosHistory(int(profile.history)),
        int(profile.depth),
        QosReliability(int(profile.reliability)),
        QosDurability(int(profile.durability)),
        duration(profile.deadline),
        duration(profile.lifespan),
        QosLiveliness(int(profile.liveliness)),
        duration(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


def drain(session, count: Callable[[], int], idle_spins: int = 5, limit_s: float = 3.0) -> None:
    """Write what already arrived before closing: spin until ``idle_spins`` consecutive spins
    (each waiting up to 20 ms for work) wrote nothing, or ``limit_s`` passed.  Counting spins,
    not seconds, matters on a loaded machine: one scheduling delay can outlast a fixed spin time
    and drop messages that DDS had already acknowledged."""
    deadline = time.monotonic() + limit_s
    idle = 0
    while idle < idle_spins and time.monotonic() < deadline:
        before = count()
        session.spin_once(0.02)
        idle = idle + 1 if count() == before else 0


def record(
    out: str | Path,
    namespace: str = "",
    with_outputs: bool = False,
    duration_s: float | None = None,
    log: Callable[[str], None] = lambda line: None,
) -> RecordingResult:
    """Record until ``duration_s`` or SIGINT/SIGTERM (handlers installed for the duration)."""
    recorder = Recorder(out, namespace, with_outputs, duration_s, log)
    previous = {}

    def handler(signum, frame):
        recorder.stop(signal.Signals(signum).name)

    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, handler)
    try:
        return recorder.run()
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
