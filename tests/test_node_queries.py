"""``wellbeing_trust/query`` on a real node (in-process rclpy): a Query when asking is worth more
than its cost, at most once per decision and not within the minimum interval; none when it is
not worth it; no topic at all when queries are off.  Expected values come from the engine (a
local Timeline fed the same stamped events, engine/query_value.py), never from the node."""

from __future__ import annotations

import threading
import time
from dataclasses import replace

import pytest

pytest.importorskip("wbt_msgs.msg", reason="wbt_msgs is not built here (python3 bootstrap.py setup)")

from rclpy.parameter import Parameter  # noqa: E402
from wbt_msgs.msg import Query  # noqa: E402

from msg_adapters.inputs import event_from_message  # noqa: E402
from msg_adapters.query import KIND_CODES, query_from_message, query_msg  # noqa: E402
from msg_adapters.typed import stamped_event_from_message  # noqa: E402
from node_launch import int_value, launch, model_files, ros  # noqa: E402,F401
from ros_fixtures import WAIT_S, node_factory, probe_factory, unique_namespace, wait_until  # noqa: E402,F401
from test_node_lifecycle import managed  # noqa: E402,F401
from test_node_typed import reference, typed_node  # noqa: E402,F401
from wbt_ros import contract  # noqa: E402
from wbt_ros.bags.replay import input_messages, read_input_bag  # noqa: E402
from wbt_ros.engine import Contributor, RiderIntention, ScooterAction  # noqa: E402
from wbt_ros.engine.query_value import QUERY_KINDS, tracker_query_value  # noqa: E402
from wbt_ros.node.parameters import check_value  # noqa: E402
from wbt_ros.paths import BAG_DIR  # noqa: E402
from wbt_ros.timeline import StampedEvent  # noqa: E402

MS = 1_000_000
KINDS = ("intention", "trust")


class QueryListener:
    """Every Query the node publishes (a deep transient-local history: none is overwritten)."""

    def __init__(self, probe):
        self.lock = threading.Lock()
        self.got: list[dict] = []
        probe.node.create_subscription(Query, contract.QUERY, self._on, contract.qos_profile(contract.latched_qos(100)))

    def _on(self, msg):
        with self.lock:
            self.got.append(query_from_message(msg))


def three_decisions(base_ns: int) -> list[StampedEvent]:
    """Decision 1 (asked about, then answered), decision 2 within the interval, decision 3 after."""
    steps = [
        (0, Contributor("scooter")),
        (100, RiderIntention(1)),
        (200, ScooterAction(1)),
        (300, Contributor("scooter")),
        (400, ScooterAction(1)),
        (1300, Contributor("scooter")),
    ]
    return [StampedEvent(base_ns + ms * MS, ev, producer="planner") for ms, ev in steps]


def values_at(model, events, n: int):
    """The engine's VOI of each kind after the first ``n`` events (objective trust)."""
    tl = reference(model, events[:n], objective="trust")
    return tl, tracker_query_value(tl.tracker, KINDS).by_kind


def run(typed_node, costs: dict[str, float]):
    """A node with ``costs``, the three decisions sent; (probe, listener, events, model)."""
    text = ",".join(f"{k}={v!r}" for k, v in costs.items())
    node, probe, model = typed_node(objective="trust", query_costs=text, query_min_interval_s=0.8, reorder_window_s=3.0)
    listener = QueryListener(probe)
    assert wait_until(lambda: probe.node.count_publishers(f"{probe.namespace}/{contract.QUERY}") == 1, WAIT_S)
    events = three_decisions(time.time_ns() - 2000 * MS)
    for se in events:  # one at a time: the node publishes once per wake-up, after its last input
        seen = len(probe.recs)
        probe.send(se)
        assert wait_until(lambda seen=seen: len(probe.recs) > seen, WAIT_S), f"no recommendation after {se}"
    diag = probe.diagnostics_where(
        lambda d: int_value(d, "interaction_events") == 2 and int_value(d, "inputs_accepted") == 6
    )
    assert diag, probe.diags[-1]["values"] if probe.diags else "no diagnostics"
    return probe, listener, events, model, diag


def test_a_query_goes_out_once_per_decision_when_asking_is_worth_its_cost(typed_node, model_files):
    model = model_files[0][1]
    plan = three_decisions(10**18)
    costs = {"intention": 0.021, "trust": 0.019}
    (_, first), (_, second), (_, third) = (values_at(model, plan, n) for n in (1, 4, 6))
    # what the test model makes of the three decisions (the engine's numbers): decision 1 is worth
    # asking the intention (the larger VOI - cost), decision 2 would be worth asking but comes
    # within query_min_interval_s, decision 3 is worth asking trust only
    assert first["intention"] - costs["intention"] > max(0.0, first["trust"] - costs["trust"])
    assert any(second[k] > costs[k] for k in KINDS)
    assert third["trust"] > costs["trust"] and third["intention"] <= costs["intention"]
    probe, listener, events, model, diag = run(typed_node, costs)
    assert wait_until(lambda: len(listener.got) == 2, WAIT_S), listener.got
    time.sleep(0.3)  # nothing more arrives
    assert len(listener.got) == 2
    asked, later = listener.got
    assert (asked["kind"], asked["decision_id"], asked["objective"]) == ("intention", 1, "trust")
    assert asked["value_of_information"] == values_at(model, events, 1)[1]["intention"]  # the engine's, bit for bit
    assert asked["cost"] == costs["intention"] and asked["stamp_ns"] == events[0].stamp_ns
    assert (later["kind"], later["decision_id"], later["stamp_ns"]) == ("trust", 3, events[5].stamp_ns)
    assert later["value_of_information"] == values_at(model, events, 6)[1]["trust"]
    assert probe.diagnostics_where(lambda d: int_value(d, "queries_published") == 2)
    assert probe.diags[-1]["values"]["last_query"].startswith("trust for decision 3")
    rec = reference(model, events, objective="trust").tracker.recommend()  # the recommendation is unchanged
    assert wait_until(lambda: probe.recs[-1]["expected_utility"] == rec.expected_utility.tolist(), WAIT_S)


def test_no_query_when_no_kind_is_worth_its_cost(typed_node, model_files):
    model = model_files[0][1]
    events = three_decisions(10**18)
    top = max(max(values_at(model, events, n)[1].values()) for n in (1, 4, 6))
    probe, listener, _, _, _ = run(typed_node, {"intention": top + 0.01, "trust": top + 0.01})
    assert probe.diagnostics_where(lambda d: int_value(d, "queries_published") == 0)
    time.sleep(0.3)
    assert listener.got == []
    assert probe.diags[-1]["values"]["last_query"] == "none"


def test_with_query_costs_empty_there_is_no_query_topic_and_no_query_diagnostics(typed_node):
    node, probe, _ = typed_node()
    time.sleep(0.3)
    assert probe.node.count_publishers(f"{probe.namespace}/{contract.QUERY}") == 0
    diag = probe.diagnostics_where(lambda d: "inputs_accepted" in d["values"])
    assert diag and "queries_published" not in diag["values"] and "last_query" not in diag["values"]


def bag_events(name: str, base_ns: int, spacing_ns: int = 60 * MS) -> list[StampedEvent]:
    """A committed bag's input events as typed, stamped events, in order, re-stamped ``spacing_ns``
    apart from ``base_ns`` (std_msgs ones are stamped with their log time by the node too)."""
    inputs, _ = input_messages(read_input_bag(BAG_DIR / name))
    out = []
    for k, item in enumerate(inputs):
        value, topic = item.message.value, item.relative_topic
        se = (
            stamped_event_from_message(value)
            if topic == contract.EVENTS
            else StampedEvent(0, event_from_message(topic, value), producer=topic)
        )
        out.append(replace(se, stamp_ns=base_ns + k * spacing_ns))
    return out


def expected_queries(model, events, costs) -> list[tuple[int, str, float]]:
    """(decision id, kind, VOI) the node must publish, one input per wake-up and no interval: the
    engine after each event, the first time in a decision that some kind beats its cost."""
    out, asked = [], set()
    for n in range(1, len(events) + 1):
        tl = reference(model, events[:n], objective="trust")
        if not tl.tracker.decision_open or (tl.trip_id, tl.decision_id) in asked:
            continue
        best = tracker_query_value(tl.tracker, tuple(costs)).worth_asking(costs)
        if best:
            asked.add((tl.trip_id, tl.decision_id))
            out.append((tl.decision_id, *best[0]))
    return out


@pytest.mark.parametrize("bag", ["study_rY_sYU_iUY", "typed_multi_agent"])
@pytest.mark.parametrize("worth", [True, False], ids=["crosses-the-cost", "never-worth-it"])
def test_a_committed_bag_sent_to_the_node_asks_what_the_engine_says(typed_node, model_files, bag, worth):
    pytest.importorskip("mcap_ros2", reason="the MCAP libraries (optional group 'bags') are not installed")
    model = model_files[0][1]
    plan = bag_events(bag, 10**18)
    top = max(
        max(tracker_query_value(reference(model, plan[:n], objective="trust").tracker, KINDS).by_kind.values())
        for n in range(1, len(plan) + 1)
    )
    costs = {k: (top / 3 if worth else top + 0.01) for k in KINDS}
    want = expected_queries(model, plan, costs)
    assert bool(want) == worth, want  # the scenario does what its name says
    text = ",".join(f"{k}={v!r}" for k, v in costs.items())
    node, probe, _ = typed_node(objective="trust", query_costs=text, query_min_interval_s=0.0, reorder_window_s=5.0)
    listener = QueryListener(probe)
    events = bag_events(bag, time.time_ns() - 3000 * MS)
    for n, se in enumerate(events, 1):  # one at a time: one wake-up each, as the oracle assumes
        probe.send(se)
        assert probe.diagnostics_where(lambda d, n=n: int_value(d, "inputs_accepted") == n), f"input {n} of {bag}"
    assert probe.diagnostics_where(lambda d: int_value(d, "queries_published") == len(want))
    assert wait_until(lambda: len(listener.got) == len(want), WAIT_S), (listener.got, want)
    got = [(q["decision_id"], q["kind"], q["value_of_information"]) for q in listener.got]
    assert got == want  # bit for bit: the node's engine is this one


def test_bad_query_parameters_stop_the_start_with_one_line_and_are_read_only(typed_node, node_factory):
    from wbt_ros.node.startup import StartupError

    for value, reason in (("mood=0.1", "is not kind=cost"), ("trust=13", "must be in [0, 12]")):
        with pytest.raises(StartupError) as err:
            node_factory(unique_namespace("bad"), query_costs=value)
        assert "query_costs" in str(err.value) and reason in str(err.value) and "\n" not in str(err.value)
    assert "query_min_interval_s must be in [0, 3600]" in check_value("query_min_interval_s", -1.0)
    node, probe, _ = typed_node(query_costs="intention=0.1")
    [result] = node.set_parameters([Parameter("query_costs", value="")])
    assert not result.successful and "read-only" in result.reason


def test_the_adapters_kind_codes_are_the_messages_and_a_query_reads_back():
    assert KIND_CODES == {
        "intention": Query.KIND_INTENTION,
        "wellbeing": Query.KIND_WELLBEING,
        "trust": Query.KIND_TRUST,
        "wellbeing_trust": Query.KIND_WELLBEING_TRUST,
    }
    assert tuple(KIND_CODES) == QUERY_KINDS
    msg = query_msg("wellbeing_trust", 0.125, 0.05, "tradeoff", 3 * 10**9 + 7, "trip-1", 42)
    assert query_from_message(msg) == {
        "stamp_ns": 3 * 10**9 + 7,
        "trip_id": "trip-1",
        "decision_id": 42,
        "kind": "wellbeing_trust",
        "value_of_information": 0.125,
        "cost": 0.05,
        "objective": "tradeoff",
    }


def test_a_managed_node_makes_the_query_publisher_on_configure_and_drops_it_on_cleanup(managed):
    from lifecycle_msgs.msg import Transition

    node, manager, probe, ns = managed(query_costs="intention=0.01")
    topic = f"{ns}/{contract.QUERY}"
    assert manager.state() == "unconfigured" and probe.node.count_publishers(topic) == 0
    assert manager.transition(Transition.TRANSITION_CONFIGURE)
    assert wait_until(lambda: probe.node.count_publishers(topic) == 1, WAIT_S)
    assert manager.transition(Transition.TRANSITION_CLEANUP)
    assert wait_until(lambda: probe.node.count_publishers(topic) == 0, WAIT_S)
