"""The node's input path: message -> adapter -> the wake-up's queue -> ``timeline.insert_batch``
-> journal -> publish, once per wake-up.

An input callback only adapts the message (a malformed one is rejected at once) and queues it
(at most :data:`MAX_PENDING_INPUTS`; beyond, rejected with "node input queue full"); the
first input of a wake-up schedules an executor task that runs after the callbacks already
due (:meth:`InputPath._arm_wake`) and inserts
everything queued, at most ``MAX_BATCH_INPUTS`` at once.  Each input callback also takes the
messages already queued behind its own on that subscription (``take_message``, up to
:data:`MAX_DRAINED`), so a burst costs one dispatch, not one each.
Every timeline call is journalled (``wbt_ros.durable``) before its outputs are published.

A mixin of :class:`~.decision_node.DecisionNode` (the lifecycle node borrows its methods).
Everything here is bounded: every line logged from input goes through
``engine.text_bounds.bounded``; rejections, evictions and trip changes are throttled to one
line per ``warn_throttle_s`` per kind (the next line says how many were not logged).

Clock: ``now`` is the node's ROS clock (system time, or ``/clock`` with ``use_sim_time``).
With ``use_sim_time`` and no ``/clock`` received yet the node has no time to order or bound
stamps against: every input is rejected with that reason (a std_msgs input would otherwise be
stamped 0, which the typed topic rejects as "header.stamp is zero"), and no time passes.

Arrival: an input's arrival time (what the reorder window and the std_msgs stamps are measured
against) is when the middleware received it, on the node's clock: ``now`` minus how long the
message waited in the node (rclpy's MessageInfo ``received_timestamp``, system clock), that
wait counted at most :data:`MAX_RECEIVE_WAIT_NS` (and never below 0), so the node's own
scheduling delay (a busy CPU, a long wake-up) does not make its producers' messages too old,
and a bogus timestamp cannot move an arrival by more than that bound.  The executor's own
message comes without MessageInfo (:meth:`InputPath._take_burst`): its arrival is the receive
time of the message queued behind it, or ``now`` when none is.  Each clock tick first takes
what the middleware has received, so the tick's ``now`` does not age it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial
from typing import Any

from msg_adapters import typed
from msg_adapters.inputs import InvalidMessage, event_from_message, shown_value

from .. import contract
from ..durable.timeline_log import advance_record, insert_batch_records
from ..engine.events import Contributor, ScooterAction
from ..engine.text_bounds import bounded
from ..engine.tracker import BeliefTracker, EventRejected
from ..timeline import MAX_BATCH_INPUTS, InsertResult, StampedEvent
from . import rider_path

#: Inputs waiting for the next wake-up, at most; beyond, an input is rejected with QUEUE_FULL.
MAX_PENDING_INPUTS = 4096
QUEUE_FULL = "node input queue full"
#: Inputs a batch is cut before (input_path._on_wake): they open and close decisions.
DECISION_EDGES = (Contributor, ScooterAction)
#: Messages taken from a subscription's queue in one callback, at most (besides its own).
MAX_DRAINED = 256

#: How long an input's wait in the node (DDS receive -> its callback) may move its arrival
#: time back from ``now``, at most (ns); a longer wait counts as this long.
MAX_RECEIVE_WAIT_NS = 1_000_000_000

#: Reason given for every input while ``use_sim_time`` is true and no /clock has arrived.
NO_CLOCK = "no /clock received (use_sim_time is true): the node has no time to order stamps against"


class LogThrottle:
    """At most one line per ``period_s()`` seconds per key; counts what it held back.

    ``period_s`` is read at each call (``warn_throttle_s`` can change at run time); the keys
    are the node's own (a topic, "evictions", "trip"), never input, so the table is bounded."""

    def __init__(self, period_s: Callable[[], float]):
        self.period_s = period_s
        self._last: dict[str, float] = {}
        self._held: dict[str, int] = {}

    def admit(self, key: str, count: int = 1) -> int | None:
        """None: hold this line back (``count`` things counted); else how many were held back
        since the last line."""
        now = time.monotonic()
        last = self._last.get(key)
        if last is not None and now - last < self.period_s():
            self._held[key] = self._held.get(key, 0) + count
            return None
        self._last[key] = now
        return self._held.pop(key, 0)


def clock_problem(node: Any, now_ns: int) -> str | None:
    """NO_CLOCK while the node runs on sim time and no /clock has been received, else None."""
    if now_ns == 0 and getattr(node.get_clock(), "ros_time_is_active", False):
        return NO_CLOCK
    return None


def arrival_ns(now_ns: int, info: Any) -> int:
    """The input's arrival on the node's clock: ``now_ns`` minus its wait since the middleware
    received it (``info``: rclpy's MessageInfo dict, or None when unknown), that wait bounded
    to [0, min(MAX_RECEIVE_WAIT_NS, now_ns)] (the wait is measured on the system clock and
    counted the same on sim time)."""
    received = info.get("received_timestamp", 0) if info else 0
    if not received:
        return now_ns
    return now_ns - min(max(time.time_ns() - received, 0), MAX_RECEIVE_WAIT_NS, now_ns)


class InputPath:
    """Input callbacks of the decision node (see the module docstring)."""

    timeline: Any
    counters: Any
    store: Any
    _resolved: dict[str, str]
    _throttle: LogThrottle
    _logged_trip: str
    _timeouts_since_report: int
    _save_failures_logged: float
    _warn_throttle_s: float
    _pending: list[tuple[StampedEvent, int, str]]
    _wake_armed: bool
    _drain_events: bool
    _idle_advance_ns: int | None

    @property
    def tracker(self) -> BeliefTracker:
        return self.timeline.tracker

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds  # type: ignore[attr-defined]

    def _on_input(self, topic: str, msg: Any) -> None:
        """std_msgs compatibility input (stamped with its arrival time, producer = the topic)."""
        self._take_burst(topic, msg, partial(self._take_input, topic))

    def _on_event(self, msg: Any) -> None:
        """Typed input: stamped by its producer."""
        self._take_burst(contract.EVENTS, msg, self._take_event)

    def _take_burst(self, topic: str, msg: Any, take: Callable[[Any, Any], None]) -> None:
        """Take ``msg``, then the messages already queued behind it on its subscription (one
        executor dispatch for a burst, not one each).  The executor gives no MessageInfo (rclpy
        7.1's EventsExecutor fails on a callback that asks for it): ``msg`` was received no
        later than the first message queued behind it, whose receive time is its arrival
        bound; alone, it arrives ``now``."""
        behind = self._drain(topic) if self._drain_events else []
        take(msg, behind[0][1] if behind else None)
        for got in behind:
            take(got[0], got[1])

    def _take_input(self, topic: str, msg: Any, info: Any) -> None:
        now = self._now_ns()
        try:
            event = event_from_message(topic, msg)
        except InvalidMessage as exc:
            self._reject(topic, str(exc))
            return
        except Exception as exc:  # noqa: BLE001 -- the node must outlive any single message
            self._reject(topic, f"value {_shown(msg)}: internal error {exc.__class__.__name__}: {exc}")
            return
        shown = f"value {_shown(msg)}"
        problem = clock_problem(self, now)
        if problem:
            self._reject(topic, f"{shown}: {problem}")
            return
        now = arrival_ns(now, info)
        self._enqueue(StampedEvent(now, event, producer=topic, source=f"{topic}\0{shown}"), now, topic)

    def _take_event(self, msg: Any, info: Any) -> None:
        """Adapt and queue one typed message.  Its readable form (``typed.describe``) is made
        only for a rejection line: from the message when it is malformed, else later from
        the engine value (:func:`shown_of`), so an accepted input never pays for it."""
        now = self._now_ns()
        topic = contract.EVENTS
        try:
            se = typed.stamped_event_from_message(msg, topic)
        except InvalidMessage as exc:
            self._reject(topic, f"{typed.describe(msg)}: {exc}")
            return
        except Exception as exc:  # noqa: BLE001
            self._reject(topic, f"{typed.describe(msg)}: internal error {exc.__class__.__name__}: {exc}")
            return
        problem = clock_problem(self, now)
        if problem:
            self._reject(topic, f"{typed.describe(msg)}: {problem}")
            return
        self._enqueue(se, arrival_ns(now, info), topic)

    def _drain(self, topic: str) -> list[tuple[Any, Any]]:
        """Up to :data:`MAX_DRAINED` more (message, MessageInfo) already queued on ``topic``'s
        subscription (rclpy's own ``take_message``, as the executor does), while the node's
        queue has room."""
        sub = self._subscriptions_by_topic.get(topic)  # type: ignore[attr-defined]
        taken: list[tuple[Any, Any]] = []
        if sub is None:
            return taken
        room = min(MAX_DRAINED, MAX_PENDING_INPUTS - len(self._pending))
        with sub.handle:
            while len(taken) < room:
                try:
                    got = sub.handle.take_message(sub.msg_type, sub.raw)
                except Exception:  # noqa: BLE001 -- e.g. the context shutting down: the executor takes the rest
                    break
                if got is None:
                    break
                taken.append(got)
        return taken

    def _enqueue(self, se: StampedEvent, now: int, topic: str) -> None:
        """Queue a well-formed input for this wake-up's batch; the first one triggers the
        wake-up task (:meth:`_arm_wake`), which runs after the messages ready now."""
        if len(self._pending) >= MAX_PENDING_INPUTS:
            self.counters.queue_full += 1
            self._reject(topic, f"{shown_of(se)}: {QUEUE_FULL} ({MAX_PENDING_INPUTS} inputs waiting)")
            return
        self._pending.append((rider_path.with_rider(self, se), now, topic))  # rider_id parameter if none
        if not self._wake_armed:
            self._arm_wake()

    def _arm_wake(self) -> None:
        """Run :meth:`_on_wake` once the executor has dispatched what is ready now: a task,
        which both executors run after the callbacks already due (the SingleThreadedExecutor
        before its next wait, the EventsExecutor after the events queued before it; rclpy's
        GuardCondition would do the same, but the EventsExecutor does not support it)."""
        self._wake_armed = True
        executor = self.executor  # type: ignore[attr-defined]
        if executor is None:  # not spun (yet): insert now
            self._on_wake()
        else:
            executor.create_task(self._on_wake)

    def _on_wake(self) -> None:
        """The wake-up's batch: at most MAX_BATCH_INPUTS inputs into the timeline at once,
        reported and journalled, the outputs published once.  A batch is cut before each
        contributor and scooter action (they open and close a decision), so a recommendation
        is published after every decision opening, as when each input was published on its
        own (a planner sees every decision's id); a new task is scheduled for
        the rest, so a burst never starves the executor (timers, services, parameters)."""
        self._wake_armed = False
        items = self._pending[:MAX_BATCH_INPUTS]
        del self._pending[: len(items)]
        if self._pending:
            self._arm_wake()
        start = 0
        for i in range(1, len(items)):
            if isinstance(items[i][0].event, DECISION_EDGES):
                self._insert_items(items[start:i])
                start = i
        if items:
            self._insert_items(items[start:])

    def _insert_items(self, items: list[tuple[StampedEvent, int, str]]) -> None:
        self.counters.batches += 1
        self.counters.largest_batch = max(self.counters.largest_batch, len(items))
        try:
            batch = self.timeline.insert_batch([(se, now) for se, now, _ in items])
        except Exception as exc:  # noqa: BLE001 -- the node must outlive any single message
            for se, _, topic in items:
                self._reject(topic, f"{shown_of(se)}: internal error {exc.__class__.__name__}: {exc}")
            self.store.needs_snapshot = True  # the journal cannot replay what happened: snapshot it
            self._publish_after([], True, True)  # type: ignore[attr-defined]
            return
        rider_path.committed(self, batch.merged.committed)  # before the journal records are taken
        for (se, _, topic), part in zip(items, batch.items):
            if isinstance(part, EventRejected):  # too old, too new (max_future_s), too many scheduled
                self._reject(topic, f"{shown_of(se)}: {part}")
            elif part.duplicate:
                self.counters.duplicates += 1
            else:
                self.counters.accepted += 1
        self._handle(batch.merged, _journal_records(self, items) if self.store.enabled else [])

    def _on_advance(self) -> None:
        now = self._now_ns()
        if clock_problem(self, now):
            return  # no time passes before the first /clock
        if self._drain_events:  # what the middleware received before this tick: advancing would age it
            for topic in self._subscriptions_by_topic:  # type: ignore[attr-defined]
                take = self._take_event if topic == contract.EVENTS else partial(self._take_input, topic)
                for got in self._drain(topic):
                    take(got[0], got[1])
        if self._pending:  # inputs taken before this tick go first, as when each was inserted on arrival
            self._on_wake()  # (advancing first would move the horizon past their arrival time)
            if self._pending:
                return  # the rest of a burst first; time passes at the next tick
        tl = self.timeline
        held = bool(tl.entries or tl.scheduled)
        result = tl.advance(now)
        rider_path.committed(self, result.committed)
        records = []
        if self.store.enabled:
            if held or tl.entries or tl.scheduled or result.timeouts:
                records.extend([*rider_path.journal_records(self), advance_record(now)])
            else:  # only the horizon moved: journalled with the next records (the latest is enough)
                self._idle_advance_ns = now if self._idle_advance_ns is None else max(self._idle_advance_ns, now)
        if (
            records
            or result.rejected
            or result.timeouts
            or result.evicted
            or result.outcome.belief_changed
            or result.outcome.recommendation_due
            or tl.trip_id != self._logged_trip
        ):
            self._handle(result, records)
        else:
            self.store.snapshot_if_due(tl)

    def _handle(self, result: InsertResult, records: list) -> None:
        """Report what the timeline committed; journal ``records``, then publish, once."""
        for se, reason in result.rejected:
            topic = se.source.partition("\0")[0]
            topic = topic if topic in self._resolved else contract.EVENTS
            self._reject(topic, f"{shown_of(se)}: {reason}")
        # counted when they arrived (in this process); events restored from a checkpoint were not
        self.counters.accepted -= len(result.rejected) - result.rejected_restored
        if result.evictions:
            self._log_evictions(result)
        if self.timeline.trip_id != self._logged_trip:
            held = self._throttle.admit("trip")
            if held is not None:
                more = f" ({held} more trip changes since the last such line)" if held else ""
                self.get_logger().info(  # type: ignore[attr-defined]
                    bounded(f"trip {self.timeline.trip_id!r} started (trip {self._logged_trip!r} ended){more}")
                )
            self._logged_trip = self.timeline.trip_id
        if result.timeouts:
            self._timeouts_since_report += result.timeouts
            self.get_logger().warning(bounded(f"decision timeout: {self.timeline.fold.last_timeout}"))  # type: ignore[attr-defined]
        self._publish_after(records, result.outcome.belief_changed, result.outcome.recommendation_due)  # type: ignore[attr-defined]

    def _log_evictions(self, result: InsertResult) -> None:
        held = self._throttle.admit("evictions", result.evictions)
        if held is None:
            return
        agent, stamp = result.evicted[-1]
        others = held + result.evictions - 1
        more = f"; {others} more forgotten since the last such line" if others else ""
        self.get_logger().info(  # type: ignore[attr-defined]
            bounded(
                f"other road user {agent!r} forgotten (max_other_agents = {self.timeline.max_agents}; "
                f"least recently seen) at stamp {stamp / 1e9:.3f} s{more}"
            )
        )

    def _reject(self, topic: str, reason: str) -> None:
        name = self._resolved.get(topic, topic)
        reason = bounded(reason)
        self.counters.reject(name, reason)
        held = self._throttle.admit(f"reject:{topic}")
        if held is None:
            return
        more = f" ({held} more rejected on this topic since the last warning)" if held else ""
        self.get_logger().warning(f"{name}: rejected {reason}; belief unchanged{more}")  # type: ignore[attr-defined]

    def _save(self) -> None:
        """Snapshot the timeline as soon as the committer can (``~/reset``, a new model)."""
        if self.store.enabled:
            self.store.needs_snapshot = True
            self.store.snapshot_if_due(self.timeline)


def _journal_records(node: Any, items: list[tuple[StampedEvent, int, str]]) -> list[dict[str, Any]]:
    """The journal records of one ``insert_batch`` call (``timeline_log.insert_batch_records``:
    replayed, one ``insert_batch`` each, they give the same state).  An input too large for a
    record (bounded fields make it unlikely) leaves the journal short: a snapshot follows."""
    try:
        return [*rider_path.journal_records(node), *insert_batch_records([(se, now) for se, now, _ in items])]
    except ValueError as exc:
        node.store.last_error = f"journal: {exc}"
        node.store.needs_snapshot = True
        return []


def shown_of(se: StampedEvent) -> str:
    """An input's readable form for a rejection line: what its ``source`` holds after the NUL
    (a std_msgs input: ``value ...``; typed inputs journalled before this form), else, for a
    typed input (``source`` = its topic), ``typed.describe`` of its message rebuilt from the
    engine value, else (an event restored without a source) the event itself."""
    topic, sep, shown = se.source.partition("\0")
    if sep and shown:
        return shown
    if topic == contract.EVENTS:
        return typed.describe_stamped(se)
    return str(se.event)


def _shown(msg: Any) -> str:
    """The message's value for a rejection reason, bounded (a 1 MB string is not logged in full)."""
    return shown_value(getattr(msg, "data", msg))
