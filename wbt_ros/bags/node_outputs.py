"""Watching what a running ``wbt_decision_support`` node publishes (demo, tests, live checks).

Subscribes to the node's four ``wellbeing_trust/*`` outputs with QoS matching the node's
publishers (``recommended_action`` latched: reliable + transient local, depth 1; the others
reliable, volatile) and keeps every message, decoded to numbers by ``msg_adapters.outputs``,
in arrival order.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from msg_adapters import outputs as out
from msg_adapters.ros_types import interface_class

from .. import contract
from ..contract import BELIEF, EXPECTED_UTILITY, RECOMMENDED_ACTION, SUMMARY
from .ros_session import RosSession

_topic = contract.absolute


@dataclass
class NodeOutputs:
    """Everything received so far, oldest first."""

    expected_utility: list[Any] = field(default_factory=list)  # np.ndarray (2,)
    summary: list[dict[str, float]] = field(default_factory=list)
    belief: list[dict[str, Any]] = field(default_factory=list)
    recommended_action: list[int] = field(default_factory=list)  # 0 unyield, 1 yield
    arrival: list[tuple[float, str]] = field(default_factory=list)

    def counts(self) -> tuple[int, int, int, int]:
        return (len(self.expected_utility), len(self.summary), len(self.belief), len(self.recommended_action))


class OutputWatcher:
    def __init__(self, session: RosSession, namespace: str | None = None, depth: int = 1000):
        self.session = session
        self.outputs = NodeOutputs()
        stream = contract.qos_profile(contract.stream_qos(depth))
        # The node keeps only its last recommendation for late joiners (depth 1); our history
        # is deep so that none of the ones published while we listen is dropped.
        latched = contract.qos_profile(contract.latched_qos(depth))
        readers = {
            EXPECTED_UTILITY: (out.expected_utility_from_message, self.outputs.expected_utility, stream),
            SUMMARY: (out.summary_from_message, self.outputs.summary, stream),
            BELIEF: (out.belief_from_message, self.outputs.belief, stream),
            RECOMMENDED_ACTION: (out.action_from_message, self.outputs.recommended_action, latched),
        }
        self.topics = {rel: _topic(namespace, rel) for rel in readers}
        self._subs = []
        for rel, (reader, sink, qos) in readers.items():

            def callback(msg, reader=reader, sink=sink, rel=rel):
                sink.append(reader(msg))
                self.outputs.arrival.append((time.monotonic(), rel))

            self._subs.append(
                session.node.create_subscription(
                    interface_class(out.OUTPUT_TOPICS[rel]), self.topics[rel], callback, qos
                )
            )

    def connected(self) -> bool:
        """True once every output topic has a publisher (the node) matched."""
        return all(s.get_publisher_count() > 0 for s in self._subs)

    def wait_connected(self, timeout_s: float) -> bool:
        return self.session.spin_until(self.connected, timeout_s)

    def wait_counts(self, eu: int, summary: int, timeout_s: float, actions: int = 0) -> bool:
        """Wait until at least ``eu`` expected_utility (and ``actions`` recommended_action)
        messages and ``summary`` summary *and* belief messages have arrived."""
        o = self.outputs
        return self.session.spin_until(
            lambda: (
                len(o.expected_utility) >= eu
                and len(o.summary) >= summary
                and len(o.belief) >= summary
                and len(o.recommended_action) >= actions
            ),
            timeout_s,
        )
