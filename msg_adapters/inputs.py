"""Input messages -> engine events, with the input string policy.

Policy (strict, documented in docs/node.md, "Input policy"): action, intention and contributor strings must be
exactly ``"yield"`` / ``"unyield"`` (``"robot"`` / ``"scooter"`` on ``interaction/contributor``),
lowercase, with no surrounding whitespace.  ``"Yield"`` or ``"yield\\n"`` is rejected with a
reason that shows the received value (``repr``, at most its first 80 characters and its
length, see :func:`wbt_ros.engine.text_bounds.shown_value`) and what is wrong with it, rather than being
normalised: a publisher that sends them has a bug worth seeing, and a recorded bag then
replays to the same belief whatever tool reads it.

The rider report is ``std_msgs/Float64MultiArray`` with ``data = [wellbeing, trust]`` on the
questionnaire's 1..7 scale; ``0`` means "not reported" for that entry.  Exactly two entries;
each is 0 or a finite number in [1, 7]; at least one must be reported.

Nothing here imports rclpy: a message is anything with a ``data`` attribute of the right kind.
"""

from __future__ import annotations

import math
from typing import Any

from wbt_ros import contract
from wbt_ros.engine.events import Contributor, Event, RiderIntention, RiderReport, RobotAction, ScooterAction
from wbt_ros.engine.text_bounds import (  # noqa: F401 -- re-exported: the one helper that bounds shown input
    SHOWN_ARRAY_ENTRIES,
    SHOWN_VALUE_CHARS,
    shown_value,
)
from wbt_ros.model.definition import ACTION_STATES, LIKERT_MAX, LIKERT_MIN

STRING_TYPE = "std_msgs/msg/String"
FLOAT64_ARRAY_TYPE = "std_msgs/msg/Float64MultiArray"

#: Relative input topic -> ROS 2 type name.
INPUT_TOPICS: dict[str, str] = {
    contract.CONTRIBUTOR: STRING_TYPE,
    contract.ROBOT_ACTION: STRING_TYPE,
    contract.RIDER_INTENTION: STRING_TYPE,
    contract.SCOOTER_ACTION: STRING_TYPE,
    contract.RIDER_REPORT: FLOAT64_ARRAY_TYPE,
}

#: The typed input (wbt_msgs) beside them: every topic a bag replay or recorder treats as input.
INTERACTION_EVENT_TYPE = "wbt_msgs/msg/InteractionEvent"
ALL_INPUT_TOPICS: dict[str, str] = {**INPUT_TOPICS, contract.EVENTS: INTERACTION_EVENT_TYPE}

CONTRIBUTOR_VALUES = ("robot", "scooter")
#: Value of a rider-report entry that means "not reported".
NOT_REPORTED = 0.0


class InvalidMessage(ValueError):
    """A message whose content the node must reject; ``str()`` is one line naming the value."""


class UnknownTopic(ValueError):
    """A topic that is not one of :data:`INPUT_TOPICS` (e.g. an output topic in a bag)."""


def input_topic_of(name: str) -> str | None:
    """Relative input topic for ``name`` (relative, or fully qualified like
    ``/scooter1/interaction/robot_action``), or None when it is not an input."""
    stripped = name.lstrip("/")
    if stripped in ALL_INPUT_TOPICS:
        return stripped
    for topic in ALL_INPUT_TOPICS:
        if stripped.endswith("/" + topic):
            return topic
    return None


def _string_data(msg: Any) -> str:
    try:
        value = msg.data
    except AttributeError:
        raise InvalidMessage(f"message of type {type(msg).__name__} has no 'data' field") from None
    if not isinstance(value, str):
        raise InvalidMessage(f"value {shown_value(value)}: data must be a string, got {type(value).__name__}")
    return value


def parse_choice(value: str, allowed: tuple[str, ...]) -> str:
    """Apply the strict string policy; return ``value`` or raise InvalidMessage saying why."""
    if value in allowed:
        return value
    choices = " or ".join(repr(a) for a in allowed)
    if value.strip() != value and value.strip().lower() in allowed:
        why = f"surrounding whitespace is not accepted (expected exactly {choices})"
    elif value.lower() in allowed:
        why = f"wrong case (expected exactly {choices}, lowercase)"
    elif value == "":
        why = f"empty string (expected {choices})"
    else:
        why = f"not one of {choices}"
    raise InvalidMessage(f"value {shown_value(value)}: {why}")


def parse_action(value: str) -> int:
    """``"unyield"`` -> 0, ``"yield"`` -> 1 (engine action index)."""
    return ACTION_STATES.index(parse_choice(value, ACTION_STATES))


def _report_entry(value: Any, name: str) -> float | None:
    """One report entry: None for 0 (not reported), else a score on [1, 7]; ValueError why not."""
    if isinstance(value, bool):
        raise ValueError(f"{name} is not a number")
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} is not a number") from None
    if math.isnan(value):
        raise ValueError(f"{name} is NaN (send 0 for 'not reported')")
    if value == NOT_REPORTED:
        return None
    if not (LIKERT_MIN <= value <= LIKERT_MAX):
        raise ValueError(f"{name} {value!r} is out of range (1..7, or 0 = not reported)")
    return value


def parse_report(data: Any) -> RiderReport:
    """``[wellbeing, trust]`` on 1..7 (0 = not reported) -> RiderReport."""
    try:
        if len(data) != 2:
            raise InvalidMessage(f"value {shown_value(data)}: expected 2 entries [wellbeing, trust], got {len(data)}")
        values = [float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v for v in data]
    except TypeError:
        raise InvalidMessage(f"value {shown_value(data)}: data must be an array [wellbeing, trust]") from None
    if len(values) != 2:
        raise InvalidMessage(f"value {shown_value(values)}: expected 2 entries [wellbeing, trust], got {len(values)}")
    try:
        wellbeing = _report_entry(values[0], "wellbeing")
        trust = _report_entry(values[1], "trust")
    except ValueError as exc:
        raise InvalidMessage(f"value {shown_value(values)}: {exc}") from None
    if wellbeing is None and trust is None:
        raise InvalidMessage(f"value {shown_value(values)}: reports neither well-being nor trust (both 0)")
    return RiderReport(wellbeing=wellbeing, trust=trust)


def event_from_message(topic: str, msg: Any) -> Event:
    """The engine event carried by ``msg`` on input ``topic``.

    ``topic`` is relative (``interaction/robot_action``) or fully qualified with a namespace.
    Raises :class:`UnknownTopic` for a non-input topic and :class:`InvalidMessage` for bad
    content.  Protocol checks (is a decision open?) belong to the engine's BeliefTracker.
    """
    relative = input_topic_of(topic)
    if relative == contract.EVENTS:
        raise UnknownTopic(f"{topic!r} carries typed events: use msg_adapters.typed.stamped_event_from_message")
    if relative is None:
        raise UnknownTopic(f"{topic!r} is not an input topic (expected one of {sorted(INPUT_TOPICS)})")
    if relative == contract.RIDER_REPORT:
        try:
            data = msg.data
        except AttributeError:
            raise InvalidMessage(f"message of type {type(msg).__name__} has no 'data' field") from None
        return parse_report(data)
    value = _string_data(msg)
    if relative == contract.CONTRIBUTOR:
        return Contributor(parse_choice(value, CONTRIBUTOR_VALUES))
    action = parse_action(value)
    if relative == contract.ROBOT_ACTION:
        return RobotAction(action)
    if relative == contract.RIDER_INTENTION:
        return RiderIntention(action)
    return ScooterAction(action)
