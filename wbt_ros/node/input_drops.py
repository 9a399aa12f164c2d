"""Inputs the middleware lost before the node could take them (issue 28 item 6).

Why a count and what it covers: the input subscriptions are reliable and **keep-all**
(``startup.input_qos``), so the node's own DDS reader never overwrites a message it has not
taken (a keep-last reader did, uncounted: 86 % of a 20,000 msg/s flood vanished that way).
What can still be lost is what a producer's own keep-last history overwrote before the node's
reader had it (the producer published faster than the node acknowledged), and the reader
beyond its resource limit (Fast DDS: 5000 samples by default) lets it be.  The DDS reader
learns of each such sample (a GAP from the writer) and the RMW reports it as the
``message_lost`` QoS event (rmw_fastrtps in Jazzy, Fast DDS >= 2.6), whose ``total_count``
is cumulative per subscription.  So ``sent = accepted + rejected + dropped`` holds per input
(``benchmarks/node_overload_accounting.py``; figures in docs/performance.md).  One
``MiddlewareDrops`` serves every input subscription; its total goes to ``/diagnostics``
(``inputs_dropped_by_middleware``) beside the node's own rejections.  An RMW without the
event: the count stays unknown (``supported`` False, said in ``/diagnostics``).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Any

from rclpy.event_handler import QoSMessageLostInfo, SubscriptionEventCallbacks, UnsupportedEventTypeError


class MiddlewareDrops:
    """Per input topic, the middleware's count of lost messages (``message_lost`` event)."""

    def __init__(self) -> None:
        self._by_topic: dict[str, int] = {}
        self.supported = True

    def subscribe(self, create: Callable[..., Any], topic: str, *args: Any) -> Any:
        """``create(*args, event_callbacks=...)`` (``Node.create_subscription``) with the lost
        count wired in; without it where the RMW does not report lost messages."""
        try:
            return create(*args, event_callbacks=SubscriptionEventCallbacks(message_lost=partial(self._lost, topic)))
        except UnsupportedEventTypeError:
            self.supported = False
            return create(*args)

    def _lost(self, topic: str, info: QoSMessageLostInfo) -> None:
        """The event's ``total_count`` is the subscription's cumulative count (executor thread)."""
        self._by_topic[topic] = max(self._by_topic.get(topic, 0), int(info.total_count))

    @property
    def total(self) -> int:
        return sum(self._by_topic.values())

    def status(self) -> int | str:
        """The ``inputs_dropped_by_middleware`` diagnostics value."""
        return self.total if self.supported else "not reported by this RMW"
