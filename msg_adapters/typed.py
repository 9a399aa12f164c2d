"""``wbt_msgs`` messages <-> engine values: the typed, stamped interface.

* ``wbt_msgs/msg/InteractionEvent`` (input ``interaction/events``) <-> ``StampedEvent``
  (:func:`stamped_event_from_message`, :func:`interaction_event_msg`).
* ``Recommendation`` and ``BeliefState`` (outputs) built from engine values
  (:func:`recommendation_msg`, :func:`belief_state_msg`) and read back
  (:func:`recommendation_from_message`, :func:`belief_state_from_message`).

Readers are duck-typed on fields, so messages decoded from an MCAP file work as well as
rclpy ones.  The builders import ``wbt_msgs`` lazily: without the built interface package
the rest of the adapters (std_msgs) still work; :func:`available` says whether it is there.
"""

from __future__ import annotations

import functools
import math
from types import SimpleNamespace
from typing import Any

import numpy as np

from wbt_ros.engine.events import Contributor, Event, RiderIntention, RiderReport, RobotAction, ScooterAction
from wbt_ros.engine.text_bounds import KNOWN_IDS, identities_problem, shown_value
from wbt_ros.model.definition import BIN_VALUES, LIKERT_MAX, LIKERT_MIN
from wbt_ros.timeline import StampedEvent

from .inputs import (
    INTERACTION_EVENT_TYPE,  # noqa: F401 -- re-exported: the node reads typed.INTERACTION_EVENT_TYPE
    InvalidMessage,
)

RECOMMENDATION_TYPE = "wbt_msgs/msg/Recommendation"
BELIEF_STATE_TYPE = "wbt_msgs/msg/BeliefState"

# Constants of InteractionEvent.msg (repeated so that reading needs no generated code; a
# test pins them to the generated class).
KIND_CONTRIBUTOR, KIND_OTHER_ACTION, KIND_RIDER_INTENTION, KIND_SCOOTER_ACTION, KIND_RIDER_REPORT = 1, 2, 3, 4, 5
KIND_NAMES = {1: "contributor", 2: "other_action", 3: "rider_intention", 4: "scooter_action", 5: "rider_report"}
CONTRIBUTOR_OTHER, CONTRIBUTOR_SCOOTER = 0, 1
NOT_REPORTED = 0.0
#: Largest ``sec`` of a builtin_interfaces/Time (int32).
MAX_SEC = 2**31 - 1


def available() -> bool:
    """Whether the generated ``wbt_msgs`` Python package can be imported here."""
    try:
        import wbt_msgs.msg  # noqa: F401
    except ImportError:
        return False
    return True


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def checked_stamp_ns(stamp: Any, what: str = "header.stamp") -> int:
    """A ``builtin_interfaces/Time`` as ns since the epoch; InvalidMessage naming each fault
    (negative ``sec``, ``nanosec`` not below 1e9, zero, not integers)."""
    sec, nanosec = getattr(stamp, "sec", None), getattr(stamp, "nanosec", None)
    if type(sec) is int and type(nanosec) is int and 0 <= sec <= MAX_SEC and 0 <= nanosec < 1_000_000_000:
        if sec or nanosec:  # the valid stamp of every input, in one test: the faults are named below
            return sec * 1_000_000_000 + nanosec
    for name, value in (("sec", sec), ("nanosec", nanosec)):
        if isinstance(value, bool) or not isinstance(value, int):
            raise InvalidMessage(f"{what}.{name} {shown_value(value)} is not an integer")
    assert isinstance(sec, int) and isinstance(nanosec, int)
    if not 0 <= nanosec < 1_000_000_000:
        raise InvalidMessage(f"{what}.nanosec {nanosec} is not in [0, 1e9): not a valid time")
    if sec < 0:
        raise InvalidMessage(f"{what}.sec {sec} is negative (before 1970): stamp the event with when it happened")
    if sec > MAX_SEC:
        raise InvalidMessage(f"{what}.sec {sec} is beyond builtin_interfaces/Time's int32 range")
    if sec == 0 and nanosec == 0:
        raise InvalidMessage(f"{what} is zero: stamp the event with when it happened")
    return sec * 1_000_000_000 + nanosec


@functools.cache
def _classes() -> Any:
    """The generated message classes the builders use, imported once (an import statement in
    a builder cost a few microseconds per message): ``wbt_msgs.msg`` with ``Time`` and ``Header``."""
    import wbt_msgs.msg
    from builtin_interfaces.msg import Time
    from std_msgs.msg import Header

    return SimpleNamespace(Time=Time, Header=Header, **{n: getattr(wbt_msgs.msg, n) for n in _WBT_CLASSES})


_WBT_CLASSES = ("InteractionEvent", "Recommendation", "BeliefState", "OtherBelief")


def _time_msg(ns: int):
    return _classes().Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(ns: int):
    return _classes().Header(stamp=_time_msg(ns), frame_id="")


def _stamped(msg: Any, ns: int) -> Any:
    """``msg`` with its header's stamp set to ``ns`` in place: the generated constructor makes a
    default Header (and Time) even when one is passed, so an output message is stamped in the
    one it made (frame_id stays "") rather than built with a second Header and Time."""
    stamp = msg.header.stamp
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)
    return msg


def _action(value: Any, what: str) -> int:
    value = int(value)
    if value not in (0, 1):
        raise InvalidMessage(f"{what} {value}: must be ACTION_UNYIELD (0) or ACTION_YIELD (1)")
    return value


def _report_value(value: Any, name: str) -> float | None:
    value = float(value)
    if math.isnan(value):
        raise InvalidMessage(f"{name} is NaN (send NOT_REPORTED = 0 for 'not reported')")
    if value == NOT_REPORTED:
        return None
    if not LIKERT_MIN <= value <= LIKERT_MAX:
        raise InvalidMessage(f"{name} {value!r} is out of range (1..7, or NOT_REPORTED = 0)")
    return value


#: The engine events of a contributor and of the actions, one shared instance each (they are
#: frozen values: building one per message cost a dataclass constructor per input).
CONTRIBUTOR_EVENTS = {CONTRIBUTOR_OTHER: Contributor("robot"), CONTRIBUTOR_SCOOTER: Contributor("scooter")}
ACTION_EVENTS: dict[int, tuple[Event, Event]] = {
    KIND_OTHER_ACTION: (RobotAction(0), RobotAction(1)),
    KIND_RIDER_INTENTION: (RiderIntention(0), RiderIntention(1)),
    KIND_SCOOTER_ACTION: (ScooterAction(0), ScooterAction(1)),
}

#: The identity fields of an InteractionEvent, in the order they are checked.
_IDENTITY_FIELDS = ("trip_id", "other_id", "producer", "rider_id")


def stamped_event_from_message(msg: Any, source: str = "") -> StampedEvent:
    """The stamped engine event of an InteractionEvent (with ``source``, where it came from);
    InvalidMessage (one line) if malformed."""
    try:
        header, kind = msg.header, int(msg.kind)
        trip, other, producer, rider = msg.trip_id, msg.other_id, msg.producer, msg.rider_id
    except (AttributeError, TypeError, ValueError) as exc:
        raise InvalidMessage(f"not an InteractionEvent ({shown_value(str(exc))})") from None
    stamp_ns = checked_stamp_ns(getattr(header, "stamp", None))
    known = KNOWN_IDS  # ids seen before are valid: checked only when one is new
    if not (
        type(trip) is str
        and trip in known
        and type(other) is str
        and other in known
        and type(producer) is str
        and producer in known
        and type(rider) is str
        and rider in known
    ):
        problem = identities_problem((trip, other, producer, rider), _IDENTITY_FIELDS)
        if problem:
            raise InvalidMessage(problem)
    event: Event
    if kind == KIND_CONTRIBUTOR:
        who = int(msg.contributor)
        if who not in (CONTRIBUTOR_OTHER, CONTRIBUTOR_SCOOTER):
            raise InvalidMessage(f"contributor {who}: must be CONTRIBUTOR_OTHER (0) or CONTRIBUTOR_SCOOTER (1)")
        event = CONTRIBUTOR_EVENTS[who]
    elif kind in ACTION_EVENTS:
        event = ACTION_EVENTS[kind][_action(msg.action, "action")]
    elif kind == KIND_RIDER_REPORT:
        w, t = _report_value(msg.wellbeing, "wellbeing"), _report_value(msg.trust, "trust")
        if w is None and t is None:
            raise InvalidMessage("rider report with neither wellbeing nor trust (both NOT_REPORTED)")
        event = RiderReport(w, t)
    else:
        raise InvalidMessage(f"kind {kind}: not one of " + ", ".join(f"{k} ({n})" for k, n in KIND_NAMES.items()))
    return StampedEvent(stamp_ns, event, trip, other, producer, source, rider_id=rider)


def describe(msg: Any) -> str:
    """A short readable form of an InteractionEvent for warnings (every field shown bounded)."""
    try:
        kind = KIND_NAMES.get(msg.kind, shown_value(msg.kind)) if isinstance(msg.kind, int) else shown_value(msg.kind)
        stamp = msg.header.stamp
        try:
            when = f"{checked_stamp_ns(stamp) / 1e9:.3f} s"
        except InvalidMessage:
            when = f"stamp ({shown_value(getattr(stamp, 'sec', None))}, {shown_value(getattr(stamp, 'nanosec', None))})"
        return (
            f"{kind} at {when} from {shown_value(msg.producer)} "
            f"(trip {shown_value(msg.trip_id)}, other {shown_value(msg.other_id)})"
        )
    except Exception:  # noqa: BLE001 -- only for a message
        return shown_value(msg)


#: The ``KIND_NAMES`` entry of each engine event type (:func:`describe_stamped`).
EVENT_KIND_NAMES = {
    Contributor: "contributor",
    RobotAction: "other_action",
    RiderIntention: "rider_intention",
    ScooterAction: "scooter_action",
    RiderReport: "rider_report",
}


def describe_stamped(se: StampedEvent) -> str:
    """:func:`describe` of the message ``se`` was read from (:func:`stamped_event_from_message`),
    the same text, made from the engine value: the node computes it only for a rejection line,
    not for every input (it cost ~45 us an input)."""
    kind = EVENT_KIND_NAMES.get(type(se.event), type(se.event).__name__)
    return (
        f"{kind} at {se.stamp_ns / 1e9:.3f} s from {shown_value(se.producer)} "
        f"(trip {shown_value(se.trip_id)}, other {shown_value(se.agent_id)})"
    )


def interaction_event_fields(se: StampedEvent) -> dict[str, Any]:
    """The InteractionEvent of a stamped engine event as plain fields (no generated code needed:
    bag writers encode this dict)."""
    e = se.event
    fields = {
        "header": {
            "stamp": {"sec": se.stamp_ns // 1_000_000_000, "nanosec": se.stamp_ns % 1_000_000_000},
            "frame_id": "",
        },
        "trip_id": se.trip_id,
        "rider_id": se.rider_id,
        "other_id": se.agent_id,
        "producer": se.producer,
        "kind": 0,
        "contributor": 0,
        "action": 0,
        "wellbeing": NOT_REPORTED,
        "trust": NOT_REPORTED,
    }
    if isinstance(e, Contributor):
        fields["kind"] = KIND_CONTRIBUTOR
        fields["contributor"] = CONTRIBUTOR_SCOOTER if e.who == "scooter" else CONTRIBUTOR_OTHER
    elif isinstance(e, RobotAction):
        fields["kind"], fields["action"] = KIND_OTHER_ACTION, e.action
    elif isinstance(e, RiderIntention):
        fields["kind"], fields["action"] = KIND_RIDER_INTENTION, e.intention
    elif isinstance(e, ScooterAction):
        fields["kind"], fields["action"] = KIND_SCOOTER_ACTION, e.action
    elif isinstance(e, RiderReport):
        fields["kind"] = KIND_RIDER_REPORT
        fields["wellbeing"] = NOT_REPORTED if e.wellbeing is None else float(e.wellbeing)
        fields["trust"] = NOT_REPORTED if e.trust is None else float(e.trust)
    else:
        raise ValueError(f"{e!r} has no InteractionEvent form")
    return fields


def interaction_event_msg(se: StampedEvent):
    """InteractionEvent (rclpy) for a stamped engine event (producers, tests)."""
    fields = interaction_event_fields(se)
    del fields["header"]
    return _classes().InteractionEvent(header=_header(se.stamp_ns), **fields)


# --- outputs ---------------------------------------------------------------------------------


def recommendation_msg(rec: Any, stamp_ns: int, trip_id: str, decision_id: int, decision_open: bool, other_id: str):
    """``rec``: an engine Recommendation (action, expected_utility, objective, yield_cost, intention_known)."""
    msg = _classes().Recommendation(
        trip_id=trip_id,
        decision_id=int(decision_id),
        decision_open=bool(decision_open),
        other_id=other_id,
        action=int(rec.action),
        # a float64 copy (the message may be published later, on the journal's thread): the
        # generated setter takes a float64[2] ndarray as it is, a list it checks value by value
        expected_utility=np.array(rec.expected_utility, dtype=np.float64),
        objective=rec.objective,
        yield_cost=float(rec.yield_cost),
        intention_known=bool(rec.intention_known),
    )
    return _stamped(msg, stamp_ns)


def belief_state_msg(
    stamp_ns: int,
    trip_id: str,
    belief: Any,
    summary: Any,
    events_applied: int,
    focused: str,
    others: list[tuple[str, Any, float, float, int]],
):
    """``others``: (other_id, P(wO) (6,), mean, sd, last_seen_ns), the focused one first."""
    c = _classes()
    msg = c.BeliefState(
        trip_id=trip_id,
        bin_values=[float(v) for v in BIN_VALUES],
        p_wellbeing=[float(x) for x in belief.w],
        p_trust=[float(x) for x in belief.t],
        mean_wellbeing=summary.mean_w,
        sd_wellbeing=summary.sd_w,
        mean_trust=summary.mean_t,
        sd_trust=summary.sd_t,
        p_intention_yield=summary.p_intention_yield,
        events_applied=int(events_applied),
        focused_other_id=focused,
        others=[
            _seen(
                c.OtherBelief(
                    other_id=a, p_wellbeing=[float(x) for x in p], mean_wellbeing=float(m), sd_wellbeing=float(s)
                ),
                int(seen),
            )
            for a, p, m, s, seen in others
        ],
    )
    return _stamped(msg, stamp_ns)


def _seen(other: Any, ns: int) -> Any:
    """An OtherBelief with ``last_seen`` set in place (as :func:`_stamped`)."""
    other.last_seen.sec, other.last_seen.nanosec = divmod(ns, 1_000_000_000)
    return other


def recommendation_from_message(msg: Any) -> dict[str, Any]:
    return {
        "stamp_ns": _stamp_ns(msg.header.stamp),
        "trip_id": msg.trip_id,
        "decision_id": int(msg.decision_id),
        "decision_open": bool(msg.decision_open),
        "other_id": msg.other_id,
        "action": int(msg.action),
        "expected_utility": [float(x) for x in msg.expected_utility],
        "objective": msg.objective,
        "yield_cost": float(msg.yield_cost),
        "intention_known": bool(msg.intention_known),
    }


def belief_state_from_message(msg: Any) -> dict[str, Any]:
    return {
        "stamp_ns": _stamp_ns(msg.header.stamp),
        "trip_id": msg.trip_id,
        "p_wellbeing": [float(x) for x in msg.p_wellbeing],
        "p_trust": [float(x) for x in msg.p_trust],
        "mean_wellbeing": float(msg.mean_wellbeing),
        "mean_trust": float(msg.mean_trust),
        "p_intention_yield": float(msg.p_intention_yield),
        "events_applied": int(msg.events_applied),
        "focused_other_id": msg.focused_other_id,
        "others": {o.other_id: [float(x) for x in o.p_wellbeing] for o in msg.others},
    }
