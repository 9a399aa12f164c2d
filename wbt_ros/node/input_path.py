"""The node's input path: message -> adapter -> the wake-up's queue -> ``timeline.insert_batch``
-> journal -> publish, once per wake-up.

An input callback only adapts the message (a malformed one is rejected at once) and queues it
(at most :data:`MAX_PENDING_INPUTS`: beyond, a flood holds the wake-up back, and the
callback inserts a batch itself before queuing it); the first input of a wake-up arms the
wake-up timer, which fires ``batch_period_s`` later (:meth:`InputPath._arm_wake`) and inserts
everything queued then, at most ``MAX_BATCH_INPUTS`` at once; a burst that queued a decision
opening (contributor ``scooter``) inserts at its end, so a decision's recommendation is not
held back.  Why wait: fewer, larger batches (one rewind and one publish for several inputs, one
timer dispatch instead of a task per wake-up) cost less CPU per input (docs/performance.md,
"Wake-up timer").  Each input callback also takes the messages already queued behind its own on
that subscription (``take_message``, up to :data:`MAX_DRAINED`), so a burst costs one dispatch,
not one each, and then runs the node's
timers a flood holds back (:mod:`.overdue_timers`).
Every timeline call is journalled (``wbt_ros.durable``) before its outputs are published.

A component of :class:`~.tracking.Tracking` (so of both node classes): it owns the input
subscriptions, the queue and the wake-up timer; its lines and counts are :mod:`.input_report`'s,
the journal-then-publish step :class:`~.output_path.OutputPath`'s; the timeline, store and
riders are read from :class:`~.node_state.NodeState` at each wake-up.  While ``active`` is
false (the lifecycle node, inactive) inputs are dropped, counted and said once, not queued.

Clock: ``now`` is the node's ROS clock (system time, or ``/clock`` with ``use_sim_time``).
With ``use_sim_time`` and no ``/clock`` received yet (:mod:`.node_clock`) the node has no time
to order or bound stamps against: every input is rejected with that reason (a std_msgs input
would otherwise be stamped 0, which the typed topic rejects as "header.stamp is zero"), and no
time passes.

Arrival: an input's arrival time (what the reorder window and the std_msgs stamps are measured
against) is when the middleware received it, on the node's clock: ``now`` minus how long the
message waited in the node (rclpy's MessageInfo ``received_timestamp``, system clock), that
wait counted at most :data:`.arrival.MAX_RECEIVE_WAIT_NS` (and never below 0), so the node's own
scheduling delay (a busy CPU, a long wake-up) does not make its producers' messages too old,
and a bogus timestamp cannot move an arrival by more than that bound.  The executor's own
message comes without MessageInfo (:meth:`InputPath._take_burst`): its arrival is the receive
time of the message queued behind it, or ``now`` when none is.  Each clock tick first takes
what the middleware has received, so the tick's ``now`` does not age it.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

from rclpy.node import Node
from rclpy.subscription import Subscription

from msg_adapters import typed
from msg_adapters.inputs import INPUT_TOPICS, InvalidMessage, event_from_message, shown_value
from msg_adapters.ros_types import interface_class

from .. import contract
from ..durable.timeline_log import advance_record
from ..engine.tracker import EventRejected
from ..timeline import MAX_BATCH_INPUTS, Committed, InsertResult, OutputRequest, Outputs, StampedEvent
from .arrival import after_previous, arrival_ns
from .batch_cuts import batches, opens_decision
from .input_drops import MiddlewareDrops
from .input_report import InputReport, shown_of
from .node_clock import NO_CLOCK, clock_problem
from .node_state import NodeState
from .output_path import OutputPath
from .overdue_timers import OverdueTimers
from .startup import input_qos
from .typed_input import TypedInput
from .wake_timer import WakeTimer

__all__ = ["NO_CLOCK", "InputPath", "clock_problem"]

#: Inputs waiting for the next wake-up, at most; beyond, the callback inserts a batch itself.
MAX_PENDING_INPUTS = 4096
#: Messages taken from a subscription's queue in one callback, at most (besides its own).
MAX_DRAINED = 256

Queued = tuple[StampedEvent, int, str]  # (the event, its arrival on the node's clock, its topic)
#: The clocks read once for the messages taken together (a burst): the node's clock (ns), the
#: system clock (ns, what MessageInfo's receive times are measured on), the clock's problem or None.
Reading = tuple[int, int, str | None]


class InputPath:
    """The input subscriptions, queue and wake-up of a configured node (see the module docstring)."""

    def __init__(
        self,
        host: Node,
        state: NodeState,
        outputs: OutputPath,
        values: dict[str, Any],
        state_label: Callable[[], str] = lambda: "active",
    ):
        self.host = host
        self.state = state
        self.outputs = outputs
        self.clock = host.get_clock()
        self.logger = host.get_logger()
        self.report = InputReport(self.logger, state.counters, values["warn_throttle_s"], state.timeline.trip_id)
        #: The rider of an input naming none (parameter ``rider_id``; "" = none).
        self.default_rider: str = values["rider_id"]
        #: False while the lifecycle node is inactive: inputs are dropped (``state_label`` says why).
        self.active = True
        self.dropped_inactive = 0
        self._dropped_logged = False
        self._state_label = state_label
        self.pending: list[Queued] = []  # waiting for the wake-up timer
        self._last_stamp: dict[str, int] = {}  # per std_msgs topic: the last input's stamp (ns)
        self.wake_armed = False
        self.wake = WakeTimer(host, values["batch_period_s"], self.on_wake)  # armed by _arm_wake
        self._opening = False  # a decision opening was queued by this burst: insert at its end
        self.drain_events = True  # _drain: measured with both executors
        self.subscriptions: dict[str, Subscription] = {}
        #: What the middleware lost before the node could take it (``input_drops.py``).
        self.drops = MiddlewareDrops()
        self.overdue = OverdueTimers(host)
        depth = values["input_queue_depth"]
        create = host.create_subscription
        for topic, type_name in INPUT_TOPICS.items():
            self.subscriptions[topic] = self.drops.subscribe(
                create, topic, interface_class(type_name), topic, partial(self.on_input, topic), input_qos(depth)
            )
        if outputs.typed:  # raw: the callback gets the serialized message (typed_input.py)
            event_type = interface_class(typed.INTERACTION_EVENT_TYPE)
            self.subscriptions[contract.EVENTS] = self.drops.subscribe(
                partial(create, raw=True), contract.EVENTS, event_type, contract.EVENTS, self.on_event, input_qos(depth)
            )
            self.typed_input = TypedInput(self.report, event_type)
        self.report.resolved = {topic: sub.topic_name for topic, sub in self.subscriptions.items()}

    def set_active(self, active: bool) -> None:
        self.active = active
        self._dropped_logged = False

    # -- callbacks ----------------------------------------------------------------------------
    def on_input(self, topic: str, msg: Any) -> None:
        """std_msgs compatibility input (stamped with its arrival time, producer = the topic)."""
        if not self.active:
            self._drop(topic)
            return
        self._take_burst(topic, msg, partial(self._take_input, topic))

    def on_event(self, msg: Any) -> None:
        """Typed input: stamped by its producer."""
        if not self.active:
            self._drop(contract.EVENTS)
            return
        self._take_burst(contract.EVENTS, msg, self._take_event)

    def _take_burst(self, topic: str, msg: Any, take: Callable[[Any, Any, Reading], None]) -> None:
        """Take ``msg``, then the messages already queued behind it on its subscription (one
        executor dispatch for a burst, not one each), the clocks read once for them all (each
        arrival is ``now`` minus that message's own wait, :func:`arrival_ns`; a std_msgs input
        reads its own).  The executor
        gives no MessageInfo (rclpy 7.1's EventsExecutor fails on a callback that asks for it):
        ``msg`` was received no later than the first message queued behind it, whose receive
        time is its arrival bound; alone, it arrives ``now``."""
        behind = self._drain(topic) if self.drain_events else []
        clocks = self._reading()
        take(msg, behind[0][1] if behind else None, clocks)
        for got in behind:
            take(got[0], got[1], clocks)
        wake = self.wake
        if wake.armed_ns is not None and (self._opening or wake.late()):
            self.on_wake()  # a decision opening, or due (a flood holds the timer's event back)
        self.overdue.run()  # a flood holds the EventsExecutor's timer events back (overdue_timers.py)

    def _reading(self) -> Reading:
        now = self.clock.now().nanoseconds
        return now, time.time_ns(), clock_problem(self.clock, now)

    def _take_input(self, topic: str, msg: Any, info: Any, clocks: Reading) -> None:
        """A std_msgs input, stamped with its arrival: its clocks are read for it alone, as
        before the burst's reading (``clocks``, unused here), so that the messages of one burst
        keep the stamps and therefore the order they had (equal stamps would be put in order by
        their content)."""
        now = self.clock.now().nanoseconds
        try:
            event = event_from_message(topic, msg)
        except InvalidMessage as exc:
            self.report.reject(topic, str(exc))
            return
        except Exception as exc:  # noqa: BLE001 -- the node must outlive any single message
            self.report.reject(topic, f"value {_shown(msg)}: internal error {exc.__class__.__name__}: {exc}")
            return
        shown = f"value {_shown(msg)}"
        problem = clock_problem(self.clock, now)
        if problem:
            self.report.reject(topic, f"{shown}: {problem}")
            return
        stamp = self._last_stamp[topic] = after_previous(arrival_ns(now, info), self._last_stamp.get(topic, -1), now)
        self._enqueue(StampedEvent(stamp, event, producer=topic, source=f"{topic}\0{shown}"), stamp, topic)

    def _take_event(self, data: Any, info: Any, clocks: Reading) -> None:
        """Adapt (:class:`.typed_input.TypedInput`: the raw subscription's bytes, or a message
        given in the process) and queue one typed input."""
        now, system_ns, problem = clocks
        se = self.typed_input.read(data, problem)
        if se is not None:
            self._enqueue(se, arrival_ns(now, info, system_ns), contract.EVENTS)

    def _drain(self, topic: str) -> list[tuple[Any, Any]]:
        """Up to :data:`MAX_DRAINED` more (message, MessageInfo) already queued on ``topic``'s
        subscription (rclpy's own ``take_message``, as the executor does), while the node's
        queue has room."""
        sub = self.subscriptions.get(topic)
        taken: list[tuple[Any, Any]] = []
        if sub is None:
            return taken
        room = min(MAX_DRAINED, MAX_PENDING_INPUTS - len(self.pending))
        handle, msg_type, raw = sub.handle, sub.msg_type, sub.raw
        with handle:
            while len(taken) < room:
                try:
                    got = handle.take_message(msg_type, raw)
                except Exception:  # noqa: BLE001 -- e.g. the context shutting down: the executor takes the rest
                    break
                if got is None:
                    break
                taken.append(got)
        return taken

    def _enqueue(self, se: StampedEvent, now: int, topic: str) -> None:
        """Queue a well-formed input for this wake-up's batch (with the ``rider_id`` parameter
        when it names no rider); the first one arms the wake-up timer (:meth:`_arm_wake`)."""
        if len(self.pending) >= MAX_PENDING_INPUTS:  # the wake-up is held back (a flood): a batch now
            self.on_wake()
        if self.default_rider and not se.rider_id:
            se = dataclasses.replace(se, rider_id=self.default_rider)
        self.pending.append((se, now, topic))
        if opens_decision(se.event):  # inserted at the end of its burst, not batch_period_s later
            self._opening = True
        if not self.wake_armed:
            self._arm_wake()

    def _arm_wake(self) -> None:
        """Run :meth:`on_wake` ``batch_period_s`` from now, on the wake-up timer
        (:mod:`.wake_timer`); an input callback runs it itself when the timer is late."""
        self.wake_armed = True
        if self.host.executor is None:  # not spun (yet): insert now
            self.on_wake()
            return
        self.wake.arm()

    def on_wake(self) -> None:
        """The wake-up's batch: at most MAX_BATCH_INPUTS inputs into the timeline at once,
        reported and journalled, the outputs published once (the wake-up timer's, or an
        input callback's when a flood holds the timer back or the queue is full), cut into batches
        before each decision opening and scooter action (:mod:`.batch_cuts`: a recommendation is
        published after every opening); the timer is armed again for the rest, so a burst never
        starves the executor (timers, services, parameters)."""
        if not self.active:  # queued before 'deactivate': dropped like the rest
            for _, _, topic in self.pending:
                self._drop(topic)
            self.pending.clear()
            self.wake_armed = False
            self.wake.disarm()
            return
        self.wake_armed, self._opening = False, False
        self.wake.disarm()
        items = self.pending[:MAX_BATCH_INPUTS]
        del self.pending[: len(items)]
        if self.pending:
            self._arm_wake()
        if not items:
            return
        request = self.outputs.request()  # who listens: read once a wake-up, for all its batches
        for batch in batches(items):
            self._insert_items(batch, request)

    def _insert_items(self, items: Sequence[Queued], request: OutputRequest) -> None:
        counters, store = self.state.counters, self.state.store
        counters.batches += 1
        counters.largest_batch = max(counters.largest_batch, len(items))
        pairs = [(se, now) for se, now, _ in items]
        try:
            batch = self.state.timeline.insert_batch(pairs, request)
        except Exception as exc:  # noqa: BLE001 -- the node must outlive any single message
            for se, _, topic in items:
                self.report.reject(topic, f"{shown_of(se)}: internal error {exc.__class__.__name__}: {exc}")
            store.needs_snapshot = True  # the journal cannot replay what happened: snapshot it
            self.outputs.publish_after([], True, True)
            return
        self._committed(batch.merged.committed)  # before the journal records are taken
        for (se, _, topic), part in zip(items, batch.items):
            if isinstance(part, EventRejected):  # too old, too new (max_future_s), too many scheduled
                self.report.reject(topic, f"{shown_of(se)}: {part}")
            elif part.duplicate:
                counters.duplicates += 1
            else:
                counters.accepted += 1
        self._handle(batch.merged, self._rider_records() if store.enabled else [], batch.outputs, pairs)

    def on_advance(self) -> None:
        """The advance timer (steady clock): commit held inputs, apply scheduled ones, fire
        decision timeouts while no input arrives (paused while inactive)."""
        if not self.active:
            return
        now = self.clock.now().nanoseconds
        if clock_problem(self.clock, now):
            return  # no time passes before the first /clock
        if self.drain_events:  # what the middleware received before this tick: advancing would age it
            for topic in self.subscriptions:
                take = self._take_event if topic == contract.EVENTS else partial(self._take_input, topic)
                behind = self._drain(topic)
                clocks = self._reading() if behind else (now, 0, None)
                for got in behind:
                    take(got[0], got[1], clocks)
        if self.pending:  # inputs taken before this tick go first, as when each was inserted on arrival
            self.on_wake()  # (advancing first would move the horizon past their arrival time)
            if self.pending:
                return  # the rest of a burst first; time passes at the next tick
        tl, store = self.state.timeline, self.state.store
        held = bool(tl.entries or tl.scheduled)
        result = tl.advance(now)
        self._committed(result.committed)
        records: list[dict[str, Any]] = []
        if store.enabled:
            if held or tl.entries or tl.scheduled or result.timeouts:
                records.extend([*self._rider_records(), advance_record(now)])
            else:  # only the horizon moved: journalled with the next records (the latest is enough)
                self.outputs.hold_advance(now)
        if (
            records
            or result.rejected
            or result.timeouts
            or result.evicted
            or result.outcome.belief_changed
            or result.outcome.recommendation_due
            or result.trip_id != self.report.logged_trip
        ):
            self._handle(result, records)
        else:
            store.snapshot_if_due(tl)

    def _handle(
        self,
        result: InsertResult,
        records: list[dict[str, Any]],
        values: Outputs | None = None,
        items: list[tuple[StampedEvent, int]] | None = None,
    ) -> None:
        """Report what the timeline committed; journal ``records`` and the ``insert_batch`` of
        ``items`` (when the call was one; the journal makes its records: ``BeliefStore.journal``,
        which journals rejected inputs too, and says when an input is too large for a record),
        then publish, once (from ``values``, the outputs the timeline call read, when it did)."""
        self.report.outcome(result, self.state.timeline)
        changed, due = result.outcome.belief_changed, result.outcome.recommendation_due
        self.outputs.publish_after(records, changed, due, values, items or ())

    def _committed(self, committed: tuple[Committed, ...]) -> None:
        """What a timeline call made final, to the riders (they record the trip from it and
        queue its end): right after the call, before its journal records are taken, so a trip
        end it queues is journalled with that call.  Nothing without ``rider_store``."""
        riders = self.state.riders
        if riders is not None and committed:
            riders.record_committed(committed)

    def _rider_records(self) -> list[dict[str, Any]]:
        """The riders' records of the timeline call just made (models it built for trips, trip
        ends it queued): journalled before it.  None without ``rider_store``."""
        riders = self.state.riders
        return [] if riders is None else riders.take_journal()

    def _drop(self, topic: str) -> None:
        """An input while inactive: counted, and said once per inactive period."""
        self.dropped_inactive += 1
        if not self._dropped_logged:
            self._dropped_logged = True
            self.logger.info(
                f"{self.report.resolved.get(topic, topic)}: input dropped (node is "
                f"{self._state_label()}; inputs are not queued while inactive)"
            )

    def release(self) -> None:
        """Destroy the subscriptions and forget what is queued (the lifecycle's cleanup)."""
        self.active = False
        self.pending = []
        self.wake.destroy()
        for sub in self.subscriptions.values():
            self.host.destroy_subscription(sub)
        self.subscriptions = {}


def _shown(msg: Any) -> str:
    """The message's value for a rejection reason, bounded (a 1 MB string is not logged in full)."""
    return shown_value(getattr(msg, "data", msg))
