"""The timeline's state beyond the tracker's (trip, decisions, timeouts, who was seen when),
bounded whatever the number of trips and road users ever seen.

* ``ended_trips``: the last :data:`ENDED_TRIPS_KEPT` ended trip ids (a straggler from one of
  them, stamped after its end, is rejected).  A straggler stamped *before* its trip ended is
  put in its place inside that trip; one stamped before the reorder horizon is too old: so only
  ids of trips that ended recently are needed.  Trip ids are assumed never reused.
* ``last_seen``: an :class:`~..engine.agent_table.AgentTable` of the road users tracked (at most
  ``max_other_agents``), changed in place and rewound, never copied per event.
* ``evictions``: a count and the last :data:`RECENT_EVICTIONS_KEPT` (agent, stamp) pairs,
  not every eviction ever.
* ``rider_id``: the current trip's rider, fixed by the trip's first event (None: no event of
  this trip applied yet; "": no rider); ``trip_model``: what the trip's model was built from
  (an opaque JSON document of the node's :class:`~.fold_rules.TripModels`, None = the
  population model), so a rewind or a restart re-applies the trip on the same model.

Treated as immutable once stored in a snapshot, except ``last_seen`` (journaled): the
timeline copies it (:meth:`FoldState.copy`, O(1)) before changing a scalar.
"""

from __future__ import annotations

from typing import Any

from ..engine.agent_table import AgentTable
from ..engine.json_checks import count, identity
from ..engine.text_bounds import MAX_LINE_CHARS

#: Ended trips remembered to reject their stragglers.
ENDED_TRIPS_KEPT = 64
#: Evictions kept for the node's log (the count is kept in full).
RECENT_EVICTIONS_KEPT = 16
#: Most road users a checkpoint may hold (the upper end of ``max_other_agents``' range: a
#: checkpoint written before the parameter was lowered still restores; eviction follows).
MAX_TRACKED_AGENTS = 1000


class FoldState:
    __slots__ = (
        "trip_id",
        "ended_trips",
        "decisions",
        "open_ns",
        "last_seen",
        "timeouts",
        "last_timeout",
        "trips",
        "evictions",
        "recent_evictions",
        "rider_id",
        "trip_model",
    )

    def __init__(self) -> None:
        self.trip_id = ""
        self.ended_trips: tuple[str, ...] = ()  # oldest first, at most ENDED_TRIPS_KEPT
        self.decisions = 0  # decision ids are 1, 2, ... over the node's life
        self.open_ns: int | None = None
        self.last_seen: AgentTable = AgentTable()
        self.timeouts = 0
        self.last_timeout = ""
        self.trips = 0
        self.evictions = 0
        self.recent_evictions: tuple[tuple[str, int], ...] = ()  # (agent, stamp_ns), oldest first
        self.rider_id: str | None = None
        self.trip_model: Any = None

    def copy(self) -> FoldState:
        f = FoldState.__new__(FoldState)  # one field a line: no tuple built and unpacked (per decision edge)
        f.trip_id = self.trip_id
        f.ended_trips = self.ended_trips
        f.decisions = self.decisions
        f.open_ns = self.open_ns
        f.last_seen = self.last_seen
        f.timeouts = self.timeouts
        f.last_timeout = self.last_timeout
        f.trips = self.trips
        f.evictions = self.evictions
        f.recent_evictions = self.recent_evictions
        f.rider_id = self.rider_id
        f.trip_model = self.trip_model
        return f

    def next_trip(self, trip_id: str, rider_id: str = "", trip_model: Any = None) -> FoldState:
        """The state at the start of trip ``trip_id``: what spans trips is carried over."""
        f = FoldState()
        ended = self.ended_trips + (self.trip_id,) if self.trip_id else self.ended_trips
        f.ended_trips = ended[-ENDED_TRIPS_KEPT:]
        f.trip_id, f.decisions, f.trips = trip_id, self.decisions, self.trips + 1
        f.timeouts, f.last_timeout = self.timeouts, self.last_timeout
        f.evictions, f.recent_evictions = self.evictions, self.recent_evictions
        f.rider_id, f.trip_model = rider_id, trip_model
        return f

    def evicted(self, agent: str, stamp_ns: int) -> None:
        self.evictions += 1
        self.recent_evictions = (self.recent_evictions + ((agent, stamp_ns),))[-RECENT_EVICTIONS_KEPT:]

    def to_dict(self, last_seen_mark: int | None = None) -> dict[str, Any]:
        seen = self.last_seen if last_seen_mark is None else self.last_seen.as_of(last_seen_mark)
        out = {
            "trip_id": self.trip_id,
            "ended_trips": list(self.ended_trips),
            "decisions": self.decisions,
            "open_ns": self.open_ns,
            "last_seen": dict(sorted(seen.items())),
            "timeouts": self.timeouts,
            "last_timeout": self.last_timeout,
            "trips": self.trips,
            "evictions": self.evictions,
            "recent_evictions": [list(x) for x in self.recent_evictions],
        }
        # written only when there is a rider (or none fixed yet): checkpoints without riders keep their form
        if self.rider_id != "":
            out["rider_id"] = self.rider_id
        if self.trip_model is not None:
            out["trip_model"] = self.trip_model
        return out

    @classmethod
    def from_dict(cls, d: Any, max_agents: int) -> FoldState:
        """Every field checked (types, ranges, identities, bounds); ValueError (one line) if not valid."""
        if not isinstance(d, dict):
            raise ValueError("fold is not a mapping")
        f = cls()
        f.trip_id = identity(d.get("trip_id"), "fold.trip_id")
        ended = d.get("ended_trips")
        if not isinstance(ended, list) or len(ended) > ENDED_TRIPS_KEPT:
            raise ValueError(f"fold.ended_trips is not a list of at most {ENDED_TRIPS_KEPT} trip ids")
        f.ended_trips = tuple(identity(t, "fold.ended_trips entry") for t in ended)
        f.decisions, f.timeouts, f.trips, f.evictions = (
            count(d.get(k), f"fold.{k}") for k in ("decisions", "timeouts", "trips", "evictions")
        )
        f.open_ns = None if d.get("open_ns") is None else count(d.get("open_ns"), "fold.open_ns")
        seen = d.get("last_seen")
        if not isinstance(seen, dict) or len(seen) > max_agents:
            raise ValueError(f"fold.last_seen is not a mapping of at most {max_agents} road users")
        f.last_seen = AgentTable(
            {identity(k, "fold.last_seen key"): count(v, "fold.last_seen") for k, v in seen.items()}
        )
        last = d.get("last_timeout")
        if not isinstance(last, str) or len(last) > MAX_LINE_CHARS:
            raise ValueError(f"fold.last_timeout is not a string of at most {MAX_LINE_CHARS} characters")
        f.last_timeout = last
        recent = d.get("recent_evictions")
        if not isinstance(recent, list) or len(recent) > RECENT_EVICTIONS_KEPT:
            raise ValueError(f"fold.recent_evictions is not a list of at most {RECENT_EVICTIONS_KEPT} entries")
        pairs = []
        for pair in recent:
            if not isinstance(pair, list) or len(pair) != 2:
                raise ValueError("fold.recent_evictions entry is not [agent, stamp_ns]")
            pairs.append((identity(pair[0], "evicted agent"), count(pair[1], "eviction stamp")))
        f.recent_evictions = tuple(pairs)
        if f.evictions < len(pairs):
            raise ValueError("fold.evictions is smaller than the evictions listed")
        rider = d.get("rider_id", "")  # absent: a checkpoint from before riders, or no rider
        f.rider_id = None if rider is None else identity(rider, "fold.rider_id")
        f.trip_model = d.get("trip_model")
        if f.trip_model is not None and not (isinstance(f.trip_model, dict) and f.rider_id):
            raise ValueError("fold.trip_model is not a mapping of a trip with a rider")
        return f
