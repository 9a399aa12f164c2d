"""What the decision node publishes after an input: journal first, then the outputs, once.

A component of :class:`~.tracking.Tracking` (so of both node classes): it owns the output
publishers (made with the factory it is given: the lifecycle node passes its lifecycle
publisher factory) and reads the timeline and the store from :class:`~.node_state.NodeState`
at each call.  Header stamps of the typed outputs are ``timeline.latest_stamp_ns``: the latest
event applied, never one stamped ahead of the clock (those wait, see ``wbt_ros/timeline/``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol

from rclpy.publisher import Publisher

from msg_adapters import outputs as out
from msg_adapters import typed
from msg_adapters.output_set import output_messages
from msg_adapters.ros_types import interface_class

from .. import contract
from ..contract import BELIEF, EXPECTED_UTILITY, RECOMMENDED_ACTION, SUMMARY
from ..durable.timeline_log import advance_record
from ..timeline import OutputRequest, Outputs, StampedEvent
from .decision_ids import DecisionIds
from .node_state import NodeState
from .startup import latched_qos, stream_qos

#: A publisher factory: ``Node.create_publisher`` or ``LifecycleNode.create_lifecycle_publisher``.
PublisherFactory = Callable[..., Publisher]


class OutputExtra(Protocol):
    """An optional output component (``query_path.QueryPath``), present only when switched on."""

    def add_outputs(self, outputs: list[tuple[Publisher, Any]]) -> None:
        """Append its messages to a wake-up's outputs when a recommendation is due."""

    def publishers(self) -> list[Publisher]:
        """What it publishes on (released with the node's own publishers)."""


class OutputPath:
    """The output publishers and the journal-then-publish step (see the module docstring)."""

    def __init__(self, state: NodeState, create_publisher: PublisherFactory, depth: int, typed_available: bool):
        self.state = state
        self.typed = typed_available
        #: The latest clock reading whose advance moved only the horizon: journalled in front of
        #: the next records (the latest is enough), see ``input_path.InputPath.on_advance``.
        self.idle_advance_ns: int | None = None
        self.action = create_publisher(
            interface_class(out.OUTPUT_TOPICS[RECOMMENDED_ACTION]), RECOMMENDED_ACTION, latched_qos()
        )
        self.eu = create_publisher(
            interface_class(out.OUTPUT_TOPICS[EXPECTED_UTILITY]), EXPECTED_UTILITY, stream_qos(depth)
        )
        self.belief = create_publisher(interface_class(out.OUTPUT_TOPICS[BELIEF]), BELIEF, stream_qos(depth))
        self.summary = create_publisher(interface_class(out.OUTPUT_TOPICS[SUMMARY]), SUMMARY, stream_qos(depth))
        #: Optional output components (``query_path.QueryPath``): each adds its messages when a
        #: recommendation is due; empty unless one is switched on (nothing is walked then).
        self.extras: list[OutputExtra] = []
        self.rec: Publisher | None = None
        self.belief_state: Publisher | None = None
        if typed_available:
            self.rec = create_publisher(
                interface_class(typed.RECOMMENDATION_TYPE), contract.RECOMMENDATION, latched_qos()
            )
            self.belief_state = create_publisher(
                interface_class(typed.BELIEF_STATE_TYPE), contract.BELIEF_STATE, stream_qos(depth)
            )
        #: Subscriber counts (> 0) of expected_utility, belief, summary, BeliefState at the last :meth:`request`.
        self.listening = (False, False, False, False)
        #: The decision ids the recommendations published carried (skips counted: :mod:`.decision_ids`).
        self.decision_ids = DecisionIds()
        #: The publishers in the order :func:`msg_adapters.output_set.output_messages` builds for.
        self.in_order = (self.eu, self.action, self.rec, self.belief, self.summary, self.belief_state)

    def publishers(self) -> list[Publisher]:
        mine = [p for p in (self.action, self.eu, self.belief, self.summary, self.rec, self.belief_state) if p]
        return mine + [p for extra in self.extras for p in extra.publishers()]

    def hold_advance(self, now_ns: int) -> None:
        """An advance that moved only the horizon: journalled with the next records."""
        self.idle_advance_ns = now_ns if self.idle_advance_ns is None else max(self.idle_advance_ns, now_ns)

    def publish(self, belief_changed: bool, recommendation_due: bool) -> None:
        """Publish the current outputs (start-up, activate, a parameter change): behind the
        journal's queue when it is on, so they never overtake the outputs of earlier inputs."""
        self.publish_after([], belief_changed, recommendation_due)

    def publish_after(
        self,
        records: list[dict[str, Any]],
        belief_changed: bool,
        recommendation_due: bool,
        values: Outputs | None = None,
        items: Sequence[tuple[StampedEvent, int]] = (),
    ) -> None:
        """Journal ``records`` then the ``insert_batch`` of ``items`` (one wake-up's timeline
        calls), then publish what they changed, once (from ``values`` when the timeline call
        read them: ``request``).  The messages are built here, on the executor; with the journal
        on they are published by the committer's thread once the calls are durable (or their
        commit failed: published anyway, diagnostics ERROR), all of it one call to the store
        (``BeliefStore.journal``).  A full commit queue publishes at once."""
        outputs = self._outputs(belief_changed, recommendation_due, values)
        store = self.state.store
        if not store.enabled:
            _send(outputs)
            return
        if self.idle_advance_ns is not None and (records or items):
            records.insert(0, advance_record(self.idle_advance_ns))
            self.idle_advance_ns = None
        if records or items or outputs:
            if not store.journal(records, items, [(p.publish, m) for p, m in outputs], self.state.timeline):
                _send(outputs)
        else:
            store.snapshot_if_due(self.state.timeline)

    def request(self) -> OutputRequest:
        """Which of the belief's outputs someone listens to now (``Timeline.insert_batch`` reads
        them with the batch: no second call).  The subscriber counts are kept for the
        :meth:`publish_after` of the wake-up's batches (``values`` given): rclpy's count is a
        call into rcl each, so the input path asks once per wake-up, not once per batch."""
        self.listening = self._listening()
        _, belief, summary, belief_state = self.listening
        return OutputRequest(summary or belief_state, belief or belief_state, belief_state)

    def _listening(self) -> tuple[bool, bool, bool, bool]:
        """Whether anyone listens to expected_utility, belief, summary, BeliefState."""
        state_pub = self.belief_state
        return (
            self.eu.get_subscription_count() > 0,
            self.belief.get_subscription_count() > 0,
            self.summary.get_subscription_count() > 0,
            state_pub is not None and state_pub.get_subscription_count() > 0,
        )

    def _outputs(
        self, belief_changed: bool, recommendation_due: bool, values: Outputs | None = None
    ) -> list[tuple[Publisher, Any]]:
        """(publisher, message) pairs of what changed.  Latched topics are always published (a
        late joiner must get the current value); the volatile streams only when someone
        listens (nobody could receive them otherwise), so their messages are not even built.
        The values come from the timeline in one call (``values``, read with the batch, with
        the subscriber counts of its :meth:`request`) and the messages from the adapters in one."""
        if not (recommendation_due or belief_changed):
            return []
        eu, belief, summary, belief_state = self._listening() if values is None else self.listening
        eu = recommendation_due and eu
        belief, summary, belief_state = (
            belief_changed and belief,
            belief_changed and summary,
            belief_changed and belief_state,
        )
        if not (recommendation_due or belief or summary or belief_state):
            return []
        if values is None:
            values = self.state.timeline.outputs(
                recommendation_due, summary or belief_state, belief or belief_state, belief_state
            )
        if recommendation_due:
            self.decision_ids.published(values.decision_id)
        msgs = output_messages(
            values, eu, recommendation_due, recommendation_due and self.rec is not None, belief, summary, belief_state
        )
        pairs = [(p, m) for p, m in zip(self.in_order, msgs) if m is not None and p is not None]
        if recommendation_due and self.extras:
            # the extras' messages (a query) follow the recommendation's, before the belief's
            first_belief = sum(1 for p, _ in pairs if p is self.eu or p is self.action or p is self.rec)
            added: list[tuple[Publisher, Any]] = []
            for extra in self.extras:
                extra.add_outputs(added)
            pairs[first_belief:first_belief] = added
        return pairs


def _send(outputs: list[tuple[Publisher, Any]]) -> None:
    """Publish pre-built messages (on the executor, or on the journal committer's thread)."""
    for publisher, msg in outputs:
        publisher.publish(msg)
