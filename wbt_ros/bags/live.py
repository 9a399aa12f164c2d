"""Live replay: publish a bag's input messages onto the ROS graph to drive a running node.

Messages are republished as recorded (their CDR bytes, like ``ros2 bag play``), on the bag's
topics or, with ``namespace``, on the same relative topics under ``/NAMESPACE``.  Timing
follows the recorded log times, scaled by ``rate`` (2 = twice as fast).  Publishers are
reliable and volatile like the node's subscriptions; replay waits until every input topic in
the bag has a matched subscriber before the first message, and until every message is
acknowledged before returning, so nothing is lost at either end.

With ``--clock`` (:mod:`.playback_clock`) the recorded stamps are kept and the bag's time is
published on ``/clock`` for a node with ``use_sim_time:=true``, as ``ros2 bag play --clock`` does;
without it typed stamps are re-stamped onto the replay's own clock (:class:`ReplayClock`: the
recorded stamp's offset from the first message, divided by ``rate``, after the wall time the
replay started), so at any rate a message is as early or late against the node's clock as it
was when recorded, scaled by the rate.  Afterwards :mod:`.rejection_watch` reports what the node
rejected, and ``wbt replay`` exits non-zero if anything was.

Only input topics are published (the policy of :func:`.replay.input_messages`); recorded
outputs are never replayed into a live graph.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.srv import GetParameters
from rclpy.duration import Duration
from rclpy.serialization import deserialize_message

from msg_adapters.ros_types import TRIGGER_TYPE, interface_class

from .. import contract
from .mcap_io import Bag
from .playback_clock import CLOCK_TOPIC, PlaybackClock, check_clock_hz
from .rejection_watch import Rejections, RejectionWatch
from .replay import InputMessage, input_messages
from .ros_session import RosSession, RosSessionError, ros_session

INPUT_QOS_DEPTH = 100


class LiveReplayError(Exception):
    """Live replay could not run (no subscriber, ROS failure); one line."""


def target_topic(item: InputMessage, namespace: str | None) -> str:
    if namespace is None:
        return item.message.topic
    ns = namespace.strip("/")
    return f"/{ns}/{item.relative_topic}" if ns else f"/{item.relative_topic}"


class ReplayClock:
    """The replay's own time: recorded time ``t`` maps to ``wall_start + (t - log_start) / rate``.

    A recorded stamp is moved with it, so its distance from its publication time (its lateness
    or lead against the node's clock) is the recorded one divided by ``rate``; shifting stamps
    by a constant instead kept the recorded spacing while publishing faster, and at rate 2 the
    stamps ran beyond the node's ``max_future_s`` (rejected as too new).  Nanoseconds.
    """

    def __init__(self, log_start_ns: int, rate: float, wall_start_ns: int | None = None):
        self.log_start_ns, self.rate = log_start_ns, rate
        self.wall_start_ns = time.time_ns() if wall_start_ns is None else wall_start_ns

    def restamp(self, recorded_ns: int) -> int:
        return self.wall_start_ns + round((recorded_ns - self.log_start_ns) / self.rate)


class InputPublisher:
    """One raw publisher per input topic of the bag."""

    def __init__(self, session: RosSession, inputs: list[InputMessage], namespace: str | None = None):
        qos = contract.qos_profile(contract.input_qos(INPUT_QOS_DEPTH))
        self.session, self.namespace = session, namespace
        self.publishers: dict[str, Any] = {}  # topic -> rclpy Publisher
        for item in inputs:
            topic = target_topic(item, namespace)
            if topic not in self.publishers:
                self.publishers[topic] = session.node.create_publisher(
                    interface_class(item.message.type_name), topic, qos
                )

    def unmatched(self, min_subscribers: int = 1) -> list[str]:
        return [t for t, p in self.publishers.items() if p.get_subscription_count() < min_subscribers]

    def wait_for_subscribers(self, timeout_s: float, min_subscribers: int = 1) -> None:
        """Until every topic has ``min_subscribers`` (e.g. 2: the node and a recorder, so the
        recorder does not miss the first messages)."""
        if not self.session.spin_until(lambda: not self.unmatched(min_subscribers), timeout_s):
            missing = self.unmatched(min_subscribers)
            if min_subscribers == 1:
                raise LiveReplayError(
                    f"no subscriber on {', '.join(missing)} after {timeout_s:g} s: is wbt-node "
                    "running with the same ROS_DOMAIN_ID and namespace?"
                )
            counts = ", ".join(f"{t} ({self.publishers[t].get_subscription_count()})" for t in missing)
            raise LiveReplayError(
                f"fewer than {min_subscribers} subscribers on {counts} after {timeout_s:g} s: "
                "are the node and the recorder running with the same ROS_DOMAIN_ID and "
                "namespace?"
            )

    def publish(self, item: InputMessage, clock: ReplayClock | None = None) -> None:
        """Typed events are re-stamped onto ``clock`` (recorded stamps would be too old for the
        node's reorder window now), keeping their order exactly."""
        pub = self.publishers[target_topic(item, self.namespace)]
        if item.relative_topic != contract.EVENTS or clock is None:
            pub.publish(item.message.data)
            return

        msg = deserialize_message(bytes(item.message.data), interface_class(item.message.type_name))
        ns = clock.restamp(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        pub.publish(msg)

    def wait_all_acked(self, timeout_s: float = 5.0) -> bool:
        return all(p.wait_for_all_acked(Duration(seconds=timeout_s)) for p in self.publishers.values())


def publish_timed(
    session: RosSession,
    publisher: InputPublisher,
    inputs: list[InputMessage],
    rate: float,
    on_published: Callable[[int, InputMessage], None] | None = None,
    clock: PlaybackClock | None = None,
) -> int:
    """Publish ``inputs`` with their recorded relative timing divided by ``rate``.

    Without ``clock`` typed stamps are put on the replay's :class:`ReplayClock`: recorded at
    log time L, published at wall time start + (L - start_log) / rate, a stamp S becomes
    start + (S - start_log) / rate.  With ``clock`` (``--clock``) every message is published as
    recorded and the bag's time goes out on ``/clock``.
    """
    if not inputs:
        return 0
    start_log = inputs[0].message.log_time
    start = time.monotonic()
    replay_clock = None if clock is not None else ReplayClock(start_log, rate)
    if clock is not None:
        clock.restart()
    for n, item in enumerate(inputs, 1):
        log_time = item.message.log_time
        due = start + (log_time - start_log) / 1e9 / rate
        while (wait := due - time.monotonic()) > 0:
            if clock is not None:
                clock.tick(log_time)
                wait = min(wait, clock.seconds_to_tick())
            session.spin_once(min(wait, 0.05))
        if clock is not None:
            clock.publish(log_time)  # the node's clock reaches the message's time first
        publisher.publish(item, replay_clock)
        if on_published is not None:
            on_published(n, item)
    return len(inputs)


@dataclass
class LiveReplay:
    """What ``publish_bag`` did: ``sent`` messages; what the node rejected meanwhile."""

    sent: int
    rejections: Rejections


def node_namespace(inputs: list[InputMessage], namespace: str | None) -> str:
    """The namespace of the node the replay drives: ``namespace``, else the bag's own."""
    if namespace is not None:
        return namespace.strip("/")
    topic, rel = inputs[0].message.topic, inputs[0].relative_topic
    return topic[: -len(rel)].strip("/") if topic.endswith(rel) else ""


def publish_bag(
    bag: Bag,
    rate: float = 1.0,
    namespace: str | None = None,
    wait_s: float = 10.0,
    log: Callable[[str], None] = lambda line: None,
    min_subscribers: int = 1,
    clock_hz: float | None = None,
) -> LiveReplay:
    """``wbt replay --live``: publish the bag's input messages; how many were sent, and what the
    node (``wbt_decision_support`` under the target namespace) rejected meanwhile.

    ``clock_hz`` (``--clock``): keep the recorded stamps and publish the bag's time on
    ``/clock`` at that rate (:mod:`.playback_clock`), for a node with ``use_sim_time:=true``.
    """
    inputs, warnings = input_messages(bag)
    for w in warnings:
        log(f"wbt replay: warning: {w}")
    if not inputs:
        raise LiveReplayError(f"{bag.path}: no messages on the node's input topics")
    if clock_hz is not None:
        try:
            check_clock_hz(clock_hz)
        except ValueError as exc:
            raise LiveReplayError(str(exc)) from None
    try:
        with ros_session("wbt_replay") as session:
            publisher = InputPublisher(session, inputs, namespace)
            clock = None
            if clock_hz is not None:
                clock = PlaybackClock(session.node, inputs[0].message.log_time, rate, clock_hz)
            publisher.wait_for_subscribers(wait_s, min_subscribers)
            if clock is not None and not clock.wait_for_subscriber(session, wait_s):
                raise LiveReplayError(
                    f"no subscriber on {CLOCK_TOPIC} after {wait_s:g} s: is the node running with "
                    "use_sim_time:=true? (without it the recorded stamps are too old for its reorder window)"
                )
            ns = node_namespace(inputs, namespace)
            watch = RejectionWatch(session, ns)
            if not watch.start(wait_s):
                log(f"wbt replay: warning: no /diagnostics from {contract.node_path(ns)} within {wait_s:g} s")
            duration = (inputs[-1].message.log_time - inputs[0].message.log_time) / 1e9 / rate
            log(
                f"publishing {len(inputs)} message(s) on {len(publisher.publishers)} topic(s) over {duration:.1f} s"
                + (f", /clock at {clock_hz:g} Hz from the bag's time (recorded stamps kept)" if clock else "")
            )
            sent = publish_timed(session, publisher, inputs, rate, clock=clock)
            if not publisher.wait_all_acked():
                raise LiveReplayError("not every message was acknowledged by the subscribers within 5 s")
            return LiveReplay(sent, watch.finish(max(wait_s, 15.0)))
    except KeyboardInterrupt:
        raise
    except LiveReplayError:
        raise
    except RosSessionError as exc:
        raise LiveReplayError(str(exc)) from None
    except Exception as exc:  # rclpy's RCLError and friends
        raise LiveReplayError(f"ROS error: {type(exc).__name__}: {exc}") from None


NODE_NAME = contract.NODE_NAME
node_path = contract.node_path


class NodeBarrier:
    """Round trip through the node's executor: when ``sync()`` returns, the node has processed
    every input message that was acknowledged before the call.

    It asks the node for a parameter (its standard ``get_parameters`` service).  The node's
    single-threaded executor takes ready subscriptions before ready services, so an input
    that reached it before the request is handled before the request is answered (on one
    host the input, published first, arrives first; waiting for DDS acknowledgements instead
    costs a heartbeat period, ~3 s, per message).  Used after inputs that make the node
    publish nothing (``contributor: robot``, rejected messages).
    """

    def __init__(self, session: RosSession, namespace: str | None = None):
        self.session = session
        self.request = GetParameters.Request(names=["objective"])
        self.client = session.node.create_client(GetParameters, node_path(namespace) + "/get_parameters")

    def ready(self, timeout_s: float) -> bool:
        return self.session.spin_until(self.client.service_is_ready, timeout_s)

    def sync(self, timeout_s: float, retry_s: float = 1.0) -> bool:
        """Ask (again every ``retry_s``: a reply can be lost while DDS discovery of the reply
        path is still completing, a known ROS 2 service race) until the node answers."""
        deadline = time.monotonic() + timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            future = self.client.call_async(self.request)
            if self.session.spin_until(future.done, min(retry_s, remaining)):
                return True
            self.client.remove_pending_request(future)
        return False


def reset_node(
    session: RosSession, namespace: str | None, timeout_s: float = 10.0, watcher=None, retry_s: float = 2.0
) -> str:
    """Call the node's ``~/reset`` (std_srvs/Trigger): belief back to the prior, outputs republished.

    A reply can be lost right after discovery (see :meth:`NodeBarrier.sync`); with a
    ``watcher``, the republished outputs prove the reset happened, so the request is only sent
    again when neither a reply nor the outputs arrived.
    """
    trigger: Any = interface_class(TRIGGER_TYPE)  # a generated service class
    client = session.node.create_client(trigger, node_path(namespace) + "/" + contract.RESET_SERVICE_NAME)
    deadline = time.monotonic() + timeout_s
    try:
        if not session.spin_until(client.service_is_ready, timeout_s):
            raise LiveReplayError(f"service {node_path(namespace)}/reset not available after {timeout_s:g} s")
        while (remaining := deadline - time.monotonic()) > 0:
            before = len(watcher.outputs.expected_utility) if watcher is not None else None
            future = client.call_async(trigger.Request())

            def republished(before: int | None = before) -> bool:
                return watcher is not None and before is not None and len(watcher.outputs.expected_utility) > before

            def answered(future: Any = future, republished: Callable[[], bool] = republished) -> bool:
                return bool(future.done()) or republished()

            session.spin_until(answered, min(retry_s, remaining))
            if future.done():
                return future.result().message
            if republished():
                client.remove_pending_request(future)
                return "belief reset to the prior (reply lost; outputs republished)"
            client.remove_pending_request(future)
        raise LiveReplayError(f"{node_path(namespace)}/reset did not answer within {timeout_s:g} s")
    finally:
        session.node.destroy_client(client)


def publish_lockstep(
    session: RosSession,
    publisher: InputPublisher,
    watcher,
    barrier: NodeBarrier,
    inputs: list[InputMessage],
    rows,
    rate: float | None = None,
    timeout_s: float = 10.0,
    on_row: Callable | None = None,
) -> None:
    """Publish each input, then wait until the node has handled it before the next one.

    ``rows`` are the offline replay rows of the same inputs (row 0 = prior): each says what the
    node publishes for its message (``recommendation_due`` -> expected_utility,
    ``belief_changed`` -> belief + summary), which is what we wait for; inputs the node answers
    with nothing are synchronised with :class:`NodeBarrier`.  With ``rate``, messages also keep
    their recorded timing (scaled), as ``publish_timed`` does.
    """
    if len(rows) != len(inputs) + 1:
        raise ValueError("rows must be the offline replay of exactly these inputs (plus the prior row)")
    start_log = inputs[0].message.log_time if inputs else 0
    start = time.monotonic()
    out = watcher.outputs
    for row, item in zip(rows[1:], inputs):
        if rate is not None:
            due = start + (item.message.log_time - start_log) / 1e9 / rate
            while (wait := due - time.monotonic()) > 0:
                session.spin_once(min(wait, 0.05))
        eu_target = len(out.expected_utility) + int(row.recommendation_due)
        summary_target = len(out.summary) + int(row.belief_changed)
        action_target = len(out.recommended_action) + int(row.recommendation_due)
        publisher.publish(item)
        if row.recommendation_due or row.belief_changed:
            ok = watcher.wait_counts(eu_target, summary_target, timeout_s, action_target)
        else:
            ok = barrier.sync(timeout_s)
        if not ok:
            raise LiveReplayError(f"the node did not handle message {row.index} ({row.event}) within {timeout_s:g} s")
        if on_row is not None:
            on_row(row, item)
