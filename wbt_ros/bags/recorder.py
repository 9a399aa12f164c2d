"""``wbt record``: capture the node's input topics (and optionally its outputs) into a bag.

Like ``ros2 bag record``: raw (CDR) subscriptions, one channel per fully-qualified topic, each
message stamped with its receive time (``log_time``) and the publisher's source time
(``publish_time``).  The bag is a rosbag2 bag folder (``NAME/NAME_0.mcap`` + ``metadata.yaml``),
or a bare MCAP file when the name ends in ``.mcap``.  It is written to a temporary file or
folder and moved into place only when recording stops cleanly -- after ``duration_s``, on
SIGINT (Ctrl-C) or on SIGTERM -- so the named bag is always complete and indexed; an existing
one is never overwritten.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from msg_adapters.inputs import ALL_INPUT_TOPICS
from msg_adapters.outputs import OUTPUT_TOPICS
from msg_adapters.ros_types import DIAGNOSTIC_ARRAY_TYPE, interface_class
from msg_adapters.typed import BELIEF_STATE_TYPE, RECOMMENDATION_TYPE, available

from .. import contract
from ..contract import DIAGNOSTICS
from .mcap_io import open_writer
from .ros_session import ros_session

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

    def stop(self, why: str = "stop()") -> None:
        self._stopped_by = why
        self._stop.set()

    def run(self) -> RecordingResult:
        writer = open_writer(
            self.out,
            custom_data={  # refuses an existing bag before anything else
                "recorder": "wbt record",
                "namespace": self.namespace or "/",
                "outputs": str(self.with_outputs).lower(),
            },
        )
        try:
            with ros_session("wbt_recorder", self.namespace) as session:
                subs = []
                for topic, (type_name, latched) in recorded_topics(self.with_outputs).items():
                    qos = contract.qos_profile(contract.QosSpec(RECORD_DEPTH, latched))
                    sub = session.node.create_subscription(
                        interface_class(type_name), topic, lambda m: None, qos, raw=True
                    )
                    name = sub.topic_name  # fully qualified, as rosbag2 records it
                    writer.add_topic(name, type_name, depth=1 if latched else RECORD_DEPTH, transient_local=latched)

                    def on_message(data, info, name=name):
                        received = int(info.get("received_timestamp") or 0) or time.time_ns()
                        source = int(info.get("source_timestamp") or 0) or received
                        writer.write_raw(name, data, received, source, writer.message_count)

                    sub.callback = on_message
                    subs.append(sub)
                    self.topic_names.append(name)
                writer.add_metadata(
                    "wbt_recording",
                    {
                        "recorder": "wbt record",
                        "namespace": self.namespace or "/",
                        "outputs": str(self.with_outputs).lower(),
                    },
                )
                self.subscribed.set()
                self.log(
                    f"recording {len(subs)} topic(s) to {self.out} "
                    + (f"for {self.duration_s:g} s" if self.duration_s else "until Ctrl-C")
                )
                started = time.monotonic()
                deadline = None if self.duration_s is None else started + self.duration_s
                while not self._stop.is_set():
                    if deadline is not None and time.monotonic() >= deadline:
                        break
                    session.spin_once(0.05)
                drain(session, lambda: writer.message_count)
                elapsed = time.monotonic() - started
        except BaseException:
            writer.abort()
            raise
        path = writer.close()
        return RecordingResult(path, writer.message_count, elapsed, self._stopped_by)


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
