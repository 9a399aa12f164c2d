"""Offline replay: a bag's input messages through the engine, in log-time order.

No ROS graph: messages are decoded from the file, turned into stamped engine events by
``msg_adapters`` (the same functions the node uses) and put into a
:class:`~wbt_ros.timeline.Timeline` exactly as the node does, with the message's log
(receive) time as "now": std_msgs inputs are stamped with it, typed ``interaction/events``
carry their own header stamps and are put in time order within ``reorder_window_s``.  One
:class:`ReplayRow` per input message records what the node would hold after it: belief means
and standard deviations (on [0, 1]), P(intention = yield), expected
utilities of [unyield, yield] and the recommendation.

Bad-input policy (mirrors the node, so offline == live):

* a message whose content is invalid (``InvalidMessage``), that is too old for the reorder
  window, or that does not fit the protocol at its place in time is **rejected and replay
  continues** (a duplicate typed event is marked ``duplicate``), exactly as the node rejects it
  and keeps its belief; the row says ``rejected`` and why, and the belief is unchanged;
* an input topic recorded with another message type is an **error** (the bag is not what
  it claims to be);
* topics that are not inputs are **skipped**: the node's own outputs silently (a bag made
  with ``wbt record --outputs`` carries them), anything else with one warning per topic;
* input topics of several namespaces in one bag are an error unless ``namespace`` picks one.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from msg_adapters.inputs import ALL_INPUT_TOPICS, InvalidMessage, event_from_message, input_topic_of
from msg_adapters.typed import describe, stamped_event_from_message

from .. import contract
from ..contract import EVENTS
from ..engine import BeliefTracker, EventRejected, Outcome, ReportLikelihood
from ..model.model_file import WBTModel
from ..node.parameters import SPEC_BY_NAME  # pure table, no rclpy
from ..timeline import EventTooOld, StampedEvent, Timeline
from .mcap_io import Bag, BagError, BagMessage, read_bag

ROW_FIELDS = (
    "index",
    "time_s",
    "topic",
    "value",
    "status",
    "reason",
    "mean_w",
    "sd_w",
    "mean_t",
    "sd_t",
    "mean_wO",
    "sd_wO",
    "p_intention_yield",
    "eu_unyield",
    "eu_yield",
    "recommendation",
    "belief_changed",
    "recommendation_due",
    "p_w",
    "p_t",
    "p_wO",
)


@dataclass(frozen=True)
class ReplayRow:
    """The tracker's state after one input message (row 0: the prior, before any message)."""

    index: int
    time_s: float  # log time since the bag's first input message, seconds
    topic: str  # relative input topic, e.g. "interaction/robot_action"
    value: str  # the message content as text
    status: str  # "prior" | "accepted" | "reordered" | "rejected" | "duplicate" | "held"
    reason: str  # why it was rejected ("" otherwise)
    mean_w: float
    sd_w: float
    mean_t: float
    sd_t: float
    mean_wO: float
    sd_wO: float
    p_intention_yield: float
    eu_unyield: float
    eu_yield: float
    recommendation: str  # "yield" | "unyield"
    # What the node publishes after this message: belief + summary / expected_utility +
    # recommended_action (the engine's Outcome; both False for a rejected message).
    belief_changed: bool = False
    recommendation_due: bool = False
    # Marginals over the 6 bins (values 0.0, 0.2, ..., 1.0): what the belief topic carries.
    p_w: tuple[float, ...] = ()
    p_t: tuple[float, ...] = ()
    p_wO: tuple[float, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        """Plain values (marginals as lists), as in the JSON golden files."""
        return {name: list(v) if isinstance(v := getattr(self, name), tuple) else v for name in ROW_FIELDS}

    @property
    def event(self) -> str:
        """Short label, e.g. ``robot_action: yield``."""
        if self.status == "prior":
            return "(prior)"
        shown = self.value if self.value and self.value.strip() == self.value else repr(self.value)
        return f"{self.topic.rsplit('/', 1)[-1]}: {shown}"


@dataclass
class ReplayResult:
    bag: Path
    namespace: str
    model_fingerprint: str
    objective: str
    yield_cost: float
    report_sd_bins: float
    rows: list[ReplayRow] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    # The input messages behind rows[1:] (not in the golden files; the trip figure reads them).
    inputs: list[InputMessage] = field(default_factory=list)

    @property
    def rejected(self) -> list[ReplayRow]:
        return [r for r in self.rows if r.status == "rejected"]


@dataclass(frozen=True)
class InputMessage:
    """A bag message on one of the node's input topics."""

    message: BagMessage
    relative_topic: str
    namespace: str  # "" for the root namespace, else e.g. "/scooter1"


def read_input_bag(path: str | os.PathLike) -> Bag:
    """:func:`read_bag` decoding only the node's input topics (others may use any schema)."""
    return read_bag(path, decode=lambda topic: input_topic_of(topic) is not None)


def _output_topics() -> set[str]:
    """The node's outputs and ROS's own topics (from the contract: msg_adapters.outputs would
    import std_msgs, and offline replay needs no ROS install)."""
    outputs = (contract.RECOMMENDED_ACTION, contract.EXPECTED_UTILITY, contract.BELIEF, contract.SUMMARY)
    typed = (contract.RECOMMENDATION, contract.BELIEF_STATE, contract.QUERY)
    return set(outputs + typed) | {"diagnostics", "rosout", "parameter_events"}


def _split(name: str, relative: str) -> str:
    return name[: len(name) - len(relative)].rstrip("/")


def input_messages(bag: Bag, namespace: str | None = None) -> tuple[list[InputMessage], list[str]]:
    """The bag's input messages in log-time order, and warnings about what was skipped.

    Raises BagError for an input topic of the wrong type or an ambiguous namespace.
    """
    want_ns = None if namespace is None else ("/" + namespace.strip("/") if namespace.strip("/") else "")
    outputs = _output_topics()
    warnings, selected, namespaces = [], {}, set()
    for name, info in sorted(bag.topics.items()):
        relative = input_topic_of(name)
        if relative is None:
            stripped = name.lstrip("/")
            if not any(stripped == o or stripped.endswith("/" + o) for o in outputs):
                warnings.append(
                    f"{bag.path}: topic {name!r} ({info.type_name or 'no schema'}) is not a node input; skipped"
                )
            continue
        ns = _split(name, relative)
        if want_ns is not None and ns != want_ns:
            continue
        if info.type_name != ALL_INPUT_TOPICS[relative]:
            raise BagError(
                bag.path,
                f"topic {name!r}",
                f"has type {info.type_name or '(none)'!r}, the node expects {ALL_INPUT_TOPICS[relative]}",
            )
        if info.message_encoding != "cdr" or info.schema_encoding != "ros2msg":
            raise BagError(
                bag.path,
                f"topic {name!r}",
                f"encoding {info.message_encoding!r} with schema "
                f"{info.schema_encoding!r}; expected 'cdr' with 'ros2msg'",
            )
        selected[name] = relative
        namespaces.add(ns)
    if len(namespaces) > 1:
        listed = ", ".join(repr(n or "/") for n in sorted(namespaces))
        raise BagError(bag.path, "", f"input topics of several namespaces ({listed}); choose one with --namespace")
    if want_ns is not None and not selected and any(input_topic_of(n) for n in bag.topics):
        raise BagError(bag.path, "", f"no input topics in namespace {namespace!r}")
    out = [
        InputMessage(m, selected[m.topic], _split(m.topic, selected[m.topic]))
        for m in bag.messages
        if m.topic in selected
    ]
    return out, warnings


def message_text(value: Any) -> str:
    """Content of an input message as text: the string, ``[w, t]`` for a report, or a typed
    event's kind, stamp, producer, trip and other road user."""
    if hasattr(value, "header") and hasattr(value, "kind"):
        return describe(value)
    data = getattr(value, "data", value)
    if isinstance(data, str):
        return data
    try:
        return "[" + ", ".join(repr(float(x)) for x in data) + "]"
    except (TypeError, ValueError):
        return repr(data)


def state_row(
    tracker: BeliefTracker,
    index: int,
    time_s: float,
    topic: str,
    value: str,
    status: str,
    reason: str = "",
    outcome: Outcome | None = None,
) -> ReplayRow:
    s, rec, b = tracker.summary(), tracker.recommend(), tracker.belief
    return ReplayRow(
        index,
        time_s,
        topic,
        value,
        status,
        reason,
        s.mean_w,
        s.sd_w,
        s.mean_t,
        s.sd_t,
        s.mean_wo,
        s.sd_wo,
        s.p_intention_yield,
        float(rec.expected_utility[0]),
        float(rec.expected_utility[1]),
        rec.action_name,
        bool(outcome and outcome.belief_changed),
        bool(outcome and outcome.recommendation_due),
        tuple(float(x) for x in b.w),
        tuple(float(x) for x in b.t),
        tuple(float(x) for x in b.wo),
    )


def _defaults() -> dict[str, Any]:
    return {name: SPEC_BY_NAME[name].default for name in ("reorder_window_s", "decision_timeout_s", "max_other_agents")}


def replay_offline(
    bag: Bag | str | os.PathLike,
    model: WBTModel,
    objective: str = "wellbeing",
    yield_cost: float = 0.0,
    report_sd_bins: float | None = None,
    namespace: str | None = None,
    reorder_window_s: float | None = None,
    decision_timeout_s: float | None = None,
    max_other_agents: int | None = None,
) -> ReplayResult:
    """Feed the bag's input events through a fresh timeline; one row per input message.

    Window, timeout and agent bound default to the node's parameter defaults.  Decision
    timeouts fire only when a later message's log time passes them (no timer offline).
    """
    if not isinstance(bag, Bag):
        bag = read_input_bag(bag)
    likelihood = ReportLikelihood() if report_sd_bins is None else ReportLikelihood(report_sd_bins)
    tracker = BeliefTracker(model, objective, yield_cost, likelihood)
    d = _defaults()
    timeline = Timeline(
        tracker,
        d["reorder_window_s"] if reorder_window_s is None else reorder_window_s,
        d["decision_timeout_s"] if decision_timeout_s is None else decision_timeout_s,
        d["max_other_agents"] if max_other_agents is None else max_other_agents,
    )
    inputs, warnings = input_messages(bag, namespace)
    start = inputs[0].message.log_time if inputs else 0  # times count from the first input
    result = ReplayResult(
        bag.path,
        inputs[0].namespace if inputs else "",
        tracker.compiled.fingerprint,
        objective,
        float(yield_cost),
        likelihood.sd_bins,
        warnings=warnings,
        inputs=inputs,
    )
    result.rows.append(state_row(tracker, 0, 0.0, "", "", "prior", outcome=Outcome(True, True)))
    for n, item in enumerate(inputs, 1):
        result.rows.append(_replay_one(timeline, tracker, n, item, (item.message.log_time - start) / 1e9))
    if not inputs:
        result.warnings.append(f"{bag.path}: no messages on the node's input topics")
    return result


def _replay_one(timeline: Timeline, tracker: BeliefTracker, n: int, item: Any, time_s: float) -> ReplayRow:
    """Insert one input message at its log time; the row saying what became of it (s from the first input)."""
    msg = item.message
    text = message_text(msg.value)
    topic = item.relative_topic
    try:
        if topic == EVENTS:
            se = stamped_event_from_message(msg.value)
        else:
            se = StampedEvent(msg.log_time, event_from_message(topic, msg.value), producer=topic)
        inserted = timeline.insert(se, msg.log_time)
    except (InvalidMessage, EventTooOld, EventRejected) as exc:
        return state_row(tracker, n, time_s, topic, text, "rejected", str(exc))
    if inserted.duplicate:
        why = "same stamp, content and producer as an earlier event"
        return state_row(tracker, n, time_s, topic, text, "duplicate", why)
    if inserted.pending is not None:
        # std_msgs inputs are stamped with their log time: nothing later can go before them,
        # so not fitting is final (as before).  Typed ones are held: a late event may fix them.
        status = "held" if topic == EVENTS else "rejected"
        return state_row(tracker, n, time_s, topic, text, status, inserted.pending, outcome=inserted.outcome)
    status = "reordered" if inserted.reordered else "accepted"
    return state_row(tracker, n, time_s, topic, text, status, outcome=inserted.outcome)
