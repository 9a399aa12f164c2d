"""An engine event with when it happened and whom it concerns; its checked JSON form.

The timeline orders these by :meth:`StampedEvent.key`; checkpoints hold them as
:meth:`StampedEvent.to_dict` and read them back with :meth:`StampedEvent.from_dict`, which
checks every field (kind, types, ranges, identities, stamp) and raises ``ValueError`` with
one bounded line: a checkpoint's history is input like any other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from ..engine.events import (
    CONTRIBUTORS,
    Contributor,
    DecisionTimeout,
    Event,
    RiderIntention,
    RiderReport,
    RobotAction,
    ScooterAction,
)
from ..engine.json_checks import is_int
from ..engine.text_bounds import MAX_LINE_CHARS, identity_problem, shown_value
from ..engine.tracker import DEFAULT_AGENT

#: Tie-break between events with the same stamp: the protocol's natural order.
KIND_RANK = {Contributor: 0, RiderIntention: 1, RobotAction: 2, ScooterAction: 3, RiderReport: 4, DecisionTimeout: 5}
KINDS = {k.__name__: k for k in KIND_RANK}
#: Producer name of the synthetic timeout entries.
TIMEOUT_PRODUCER = "wbt/decision_timeout"
#: Largest stamp a checkpoint may hold (ns): ``builtin_interfaces/Time`` with sec = 2^31 - 1.
MAX_STAMP_NS = (2**31 - 1) * 1_000_000_000 + 999_999_999
_COMMON_FIELDS = {"stamp_ns", "kind", "trip_id", "agent_id", "producer", "source", "rider_id"}


@dataclass(frozen=True)
class StampedEvent:
    """An engine event with when it happened and whom it concerns.

    ``source`` (where it came from, for messages) is not part of its identity.  ``rider_id``
    (opaque, the identity bounds; "" = the current trip's rider) is read when the event starts
    a trip: a trip's rider is fixed by its first event (:mod:`.fold_rules`).
    """

    stamp_ns: int
    event: Event | DecisionTimeout
    trip_id: str = ""
    agent_id: str = DEFAULT_AGENT
    producer: str = ""
    source: str = field(default="", compare=False)
    rider_id: str = ""

    def key(self) -> tuple:
        """Total order independent of arrival; equal keys = the same event (a duplicate)."""
        return (
            self.stamp_ns,
            KIND_RANK[type(self.event)],
            self.producer,
            self.agent_id,
            self.trip_id,
            self.rider_id,
            repr(self.event),
        )

    def to_dict(self) -> dict[str, Any]:
        e = self.event
        d = {
            "stamp_ns": self.stamp_ns,
            "kind": type(e).__name__,
            "trip_id": self.trip_id,
            "agent_id": self.agent_id,
            "producer": self.producer,
            "source": self.source,
        }
        if self.rider_id:  # written only when set: checkpoints without riders keep their form
            d["rider_id"] = self.rider_id
        d.update(e.__dict__)
        return d

    @classmethod
    def from_dict(cls, d: Any) -> StampedEvent:
        """The event of :meth:`to_dict`, every field checked; ValueError (one line) if not valid."""
        if not isinstance(d, dict):
            raise ValueError(f"history entry is {type(d).__name__}, not a mapping")
        name = d.get("kind")
        kind = KINDS.get(name) if isinstance(name, str) else None
        if kind is None:
            raise ValueError(f"history entry of unknown kind {shown_value(d.get('kind'))}")
        extra = set(d) - _COMMON_FIELDS - {f.name for f in fields(kind)}
        if extra:
            raise ValueError(f"{kind.__name__} entry: unknown field(s) {shown_value(sorted(map(str, extra)))}")
        stamp = d.get("stamp_ns")
        if not is_int(stamp) or not 0 < stamp <= MAX_STAMP_NS:
            raise ValueError(f"{kind.__name__} entry: stamp_ns {shown_value(stamp)} is not a valid stamp")
        for name in ("trip_id", "agent_id", "producer", "rider_id"):
            problem = identity_problem(d.get(name, ""), name)
            if problem:
                raise ValueError(f"{kind.__name__} entry: {problem}")
        source = d.get("source", "")
        if not isinstance(source, str) or len(source) > MAX_LINE_CHARS:
            raise ValueError(f"{kind.__name__} entry: source is not a string of at most {MAX_LINE_CHARS} characters")
        return cls(stamp, _event_of(kind, d), d["trip_id"], d["agent_id"], d["producer"], source, d.get("rider_id", ""))


def _event_of(kind: type, d: dict) -> Event | DecisionTimeout:
    """The engine event of a history entry, its fields checked as the adapters check messages."""
    where = f"{kind.__name__} entry"
    if kind is Contributor:
        if d.get("who") not in CONTRIBUTORS:
            raise ValueError(f"{where}: who {shown_value(d.get('who'))} is not one of {CONTRIBUTORS}")
        return Contributor(d["who"])
    if kind is DecisionTimeout:
        opened = d.get("opened_ns")
        if not is_int(opened) or not 0 < opened <= MAX_STAMP_NS:
            raise ValueError(f"{where}: opened_ns {shown_value(opened)} is not a valid stamp")
        return DecisionTimeout(opened)
    if kind is RiderReport:
        values = [d.get("wellbeing"), d.get("trust")]
        for name, v in zip(("wellbeing", "trust"), values):
            if v is not None and (
                isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not 1 <= v <= 7
            ):
                raise ValueError(f"{where}: {name} {shown_value(v)} is not None or a number in [1, 7]")
        if values == [None, None]:
            raise ValueError(f"{where}: reports neither well-being nor trust")
        return RiderReport(*values)
    name = "intention" if kind is RiderIntention else "action"
    value = d.get(name)
    if not is_int(value) or value not in (0, 1):
        raise ValueError(f"{where}: {name} {shown_value(value)} is not 0 (unyield) or 1 (yield)")
    return kind(value)
