"""The node's query output: tell the HMI when asking the rider is worth its cost.

A component of :class:`~.output_path.OutputPath` built only when ``query_costs`` is set
(:func:`query_path_from`); with it empty (the default) it does not exist, no publisher is made,
nothing runs per input and every output stays what it was.  When a recommendation is due and a
decision is open, it computes the online value of information of each kind in ``query_costs``
(:func:`wbt_ros.engine.query_value.tracker_query_value`: the tracker's objective, yield cost,
planning and report likelihood) and, when one exceeds its cost, adds one ``wbt_msgs/Query`` to
the wake-up's outputs (the kind with the largest VOI - cost), so it goes out behind the journal
with the recommendation it belongs to.  At most one query per decision (trip id, decision id)
and none within ``query_min_interval_s`` of the previous one, measured on event stamps (the
timeline's latest stamp, the Query's header stamp: a replay asks what the live node asked).
Once a decision is asked about, nothing more is computed for it.
The once-per-decision memory is this process's: after a restart an open decision may be asked
about again.  The recommendation is never changed by this component.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rclpy.publisher import Publisher

from msg_adapters.query import QUERY_TYPE, query_msg
from msg_adapters.ros_types import interface_class

from .. import contract
from ..engine.query_value import parse_query_costs, tracker_query_value
from .node_state import NodeState
from .startup import latched_qos


@dataclass(frozen=True)
class QuerySettings:
    """``costs``: kind -> cost of asking it (utility units); ``min_interval_ns``: between queries."""

    costs: dict[str, float]
    min_interval_ns: int


class QueryPath:
    """The ``wellbeing_trust/query`` publisher and when to use it (see the module docstring)."""

    def __init__(self, state: NodeState, create_publisher: Callable[..., Publisher], settings: QuerySettings):
        self.state = state
        self.settings = settings
        self.kinds = tuple(settings.costs)
        self.publisher = create_publisher(interface_class(QUERY_TYPE), contract.QUERY, latched_qos())
        #: (trip id, decision id) of the last decision asked about, and that query's stamp (ns).
        self.last_decision: tuple[str, int] | None = None
        self.last_query_ns: int | None = None
        self.published = 0
        self.last_query = "none"

    def publishers(self) -> list[Publisher]:
        return [self.publisher]

    def add_outputs(self, outputs: list[tuple[Publisher, Any]]) -> None:
        """Append the query of the open decision to ``outputs`` when one is due (see above)."""
        tl = self.state.timeline
        tr = tl.tracker
        if not tr.decision_open:
            return
        decision = (tl.trip_id, tl.decision_id)
        if decision == self.last_decision:
            return
        stamp = tl.latest_stamp_ns
        last = self.last_query_ns
        if last is not None and 0 <= stamp - last < self.settings.min_interval_ns:
            return  # too soon after the previous query: a later input of this decision may ask
        best = tracker_query_value(tr, self.kinds).worth_asking(self.settings.costs)
        if not best:
            return  # not worth it yet: a later input of this decision may change that
        kind, value = best[0]
        cost = self.settings.costs[kind]
        outputs.append((self.publisher, query_msg(kind, value, cost, tr.objective, stamp, tl.trip_id, tl.decision_id)))
        self.last_decision, self.last_query_ns = decision, stamp
        self.published += 1
        self.last_query = f"{kind} for decision {tl.decision_id} (VOI {value:.4g} > cost {cost:g})"

    def status(self) -> dict[str, Any]:
        """The /diagnostics values (present only with queries on: the default key set is unchanged)."""
        return {"queries_published": self.published, "last_query": self.last_query}


def query_path_from(
    values: dict[str, Any], state: NodeState, create_publisher: Callable[..., Publisher]
) -> QueryPath | None:
    """The component ``values`` (the node's validated parameters) ask for, or None (queries off)."""
    costs = parse_query_costs(values["query_costs"])
    if not costs:
        return None
    settings = QuerySettings(costs, round(values["query_min_interval_s"] * 1e9))
    return QueryPath(state, create_publisher, settings)
