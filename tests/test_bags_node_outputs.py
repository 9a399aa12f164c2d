"""The committed recording of the node's outputs (bag_replays/recorded/trip_mixed_node): made the
ROS way (``use_sim_time`` node, ``wbt replay --live --clock``, ``wbt record --outputs``), checked
against its golden and against the offline replay of its own inputs (floats within
golden_compare's tolerance: it was recorded on another machine; re-recorded live and compared
again in tests/test_bags_live.py, way ``record_outputs``); and the shipped Foxglove layout's
every topic and message path resolved in it.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

pytest.importorskip("mcap_ros2", reason="the MCAP libraries (optional group 'bags') are not installed")

from wbt_ros import contract
from wbt_ros.bags.golden_compare import rows_differ, values_differ
from wbt_ros.bags.mcap_io import read_bag
from wbt_ros.bags.output_recording import (
    NAME,
    QUERIES_NAME,
    QUERY_PARAMS,
    RECORDED_DIR,
    expected_queries,
    golden_path,
    recorded_outputs,
)
from wbt_ros.bags.replay import replay_offline
from wbt_ros.bags.replay_table import read_golden
from wbt_ros.model import load_model
from wbt_ros.paths import BAG_DIR, DEFAULT_MODEL, REPO_ROOT

BAG = RECORDED_DIR / NAME
QUERIES_BAG = RECORDED_DIR / QUERIES_NAME
LAYOUT = REPO_ROOT / "docs" / "foxglove" / "wbt_decision_support.json"
SUMMARY_KEYS = ("mean_w", "sd_w", "mean_t", "sd_t", "mean_wO", "sd_wO", "p_intention_yield")


@pytest.fixture(scope="module")
def rows():
    return replay_offline(BAG, load_model(DEFAULT_MODEL)).rows


def test_the_recording_holds_every_output_type_and_the_diagnostics():
    bag = read_bag(BAG)
    types = {info.type_name for t, info in bag.topics.items() if any(m.topic == t for m in bag.messages)}
    assert {
        "wbt_msgs/msg/Recommendation",
        "wbt_msgs/msg/BeliefState",
        "diagnostic_msgs/msg/DiagnosticArray",
        "std_msgs/msg/String",
        "std_msgs/msg/Float64MultiArray",
    } <= types
    assert bag.metadata["wbt_recording"]["outputs"] == "true"


def test_the_recorded_outputs_equal_their_golden():
    golden = json.loads(golden_path(BAG).read_text(encoding="utf-8"))
    assert values_differ(recorded_outputs(BAG), golden) == []


def test_the_recorded_inputs_replay_to_the_source_bags_golden(rows):
    """The recorder missed nothing and changed nothing (times are its receive times: not compared)."""
    golden = read_golden(BAG_DIR / "trip_mixed.golden.json")["rows"]
    got = [{k: v for k, v in r.as_dict().items() if k != "time_s"} for r in rows]
    assert rows_differ(got, [{k: v for k, v in r.items() if k != "time_s"} for r in golden]) == []


def test_the_recorded_outputs_are_what_offline_replay_says_the_node_publishes(rows):
    topics = recorded_outputs(BAG)["topics"]
    changed = [r for r in rows[1:] if r.belief_changed]
    due = [r for r in rows[1:] if r.recommendation_due]
    want = {
        "/" + contract.SUMMARY: [{k: getattr(r, k) for k in SUMMARY_KEYS} for r in changed],
        "/" + contract.BELIEF: [{"w": list(r.p_w), "t": list(r.p_t), "wO": list(r.p_wO)} for r in changed],
        "/" + contract.EXPECTED_UTILITY: [[r.eu_unyield, r.eu_yield] for r in due],
        "/" + contract.RECOMMENDED_ACTION: [r.recommendation for r in due],
    }
    for topic, values in want.items():
        assert values_differ(topics[topic], values, topic) == []
    typed = topics["/" + contract.BELIEF_STATE]
    assert len(typed) == len(changed)
    for msg, r in zip(typed, changed):
        assert (
            values_differ(
                [
                    msg["mean_wellbeing"],
                    msg["mean_trust"],
                    msg["p_intention_yield"],
                    msg["p_wellbeing"],
                    msg["p_trust"],
                ],
                [r.mean_w, r.mean_t, r.p_intention_yield, list(r.p_w), list(r.p_t)],
            )
            == []
        )
    recs = topics["/" + contract.RECOMMENDATION]
    assert [("unyield", "yield")[m["action"]] for m in recs] == want["/" + contract.RECOMMENDED_ACTION]
    assert values_differ([m["expected_utility"] for m in recs], want["/" + contract.EXPECTED_UTILITY]) == []


def test_the_latched_start_up_recommendation_is_recorded_but_not_in_the_golden(rows):
    """The recorder joined before the first input and got the prior's recommendation (transient
    local); when it joins depends on discovery, so the golden keeps only the answers to inputs."""
    bag = read_bag(BAG)
    first_input = min(m.log_time for m in bag.messages if m.topic.startswith("/interaction/"))
    early = [m for m in bag.messages if m.log_time < first_input and m.topic.startswith("/wellbeing_trust/")]
    assert {m.topic for m in early} <= {"/" + contract.RECOMMENDED_ACTION, "/" + contract.RECOMMENDATION}
    assert all(
        ("unyield", "yield").index(rows[0].recommendation) == m.value.action
        for m in early
        if hasattr(m.value, "action")
    )


def test_the_diagnostics_are_ok_and_count_up_to_the_accepted_inputs(rows):
    from msg_adapters.diagnostics import status_from_message

    bag = read_bag(BAG)
    statuses = [status_from_message(m.value) for m in bag.messages if m.topic == contract.DIAGNOSTICS]
    accepted = [int(s["values"]["inputs_accepted"]) for s in statuses]
    assert len(statuses) >= 2 and {s["level"] for s in statuses} == {"OK"}
    assert accepted == sorted(accepted) and accepted[-1] <= len(rows) - 1 and accepted[-1] > 0


def test_rosbags_reads_the_recording_like_we_do():
    pytest.importorskip("rosbags", reason="rosbags (optional group 'interop') is not installed")
    from bag_readers import assert_rosbags_reads_like_us

    assert assert_rosbags_reads_like_us(BAG) == len(read_bag(BAG).messages)


# --- the Foxglove layout -------------------------------------------------------------------


#: what a panel's path must lead to: a number to plot, a scalar (states: strings too), anything
LEAF_TYPES = {"Plot": (int, float), "StateTransitions": (int, float, str), "RawMessages": (object,)}


def layout_paths(layout: dict) -> list[tuple[str, str, tuple]]:
    """(panel id, message path, the types its value may have) for every panel of the layout."""
    out = []
    for panel, cfg in layout["configById"].items():
        kind = panel.split("!")[0]
        if kind in ("Plot", "StateTransitions"):
            out += [(panel, p["value"], LEAF_TYPES[kind]) for p in cfg["paths"]]
        elif kind == "RawMessages":
            out.append((panel, cfg["topicPath"], LEAF_TYPES[kind]))
        elif kind == "DiagnosticSummary":
            out.append((panel, cfg["topicToRender"], (object,)))
        else:
            raise AssertionError(f"{panel}: a panel type this test does not check")
    return out


#: Foxglove message-path parts: ``.field``, ``[3]``, a slice ``[:]`` and a filter ``{name=="x"}``
_PART = re.compile(r'\.([A-Za-z_]\w*)|\[(\d+)\]|(\[:\])|\{([A-Za-z_]\w*)=="([^"]*)"\}')


def _field(value, name: str):
    if isinstance(value, dict):
        if name not in value:
            raise AttributeError(f"no field {name!r}")
        return value[name]
    return getattr(value, name)


def resolve(value, fields: str):
    """Follow ``.a[0].b`` or ``.a[:]{name=="x"}.b`` on a decoded message (attributes, or the
    dicts Foxglove's decoder gives); AttributeError/IndexError if absent.  A slice with a filter
    must select exactly one element (the node's status among every node's on /diagnostics)."""
    fields = "." + fields if fields and not fields.startswith(".") else fields
    pos, sliced = 0, False
    while pos < len(fields):
        m = _PART.match(fields, pos)
        assert m, f"not a message path part at {fields[pos:]!r}"
        pos = m.end()
        if m.group(1):
            value = _field(value, m.group(1))
        elif m.group(2):
            value = value[int(m.group(2))]
        elif m.group(3):
            value, sliced = list(value), True
        else:
            assert sliced, f"a filter needs a slice before it: {fields!r}"
            matches = [v for v in value if str(_field(v, m.group(4))) == m.group(5)]
            if len(matches) != 1:
                raise IndexError(f"{m.group(0)} selects {len(matches)} elements, not one")
            value, sliced = matches[0], False
    return value


def _leaves(node):
    """Panel ids of a mosaic layout tree (``{"first", "second", "direction", ...}`` or a panel id)."""
    if isinstance(node, dict):
        assert node["direction"] in ("row", "column") and 0 < node["splitPercentage"] < 100, node
        yield from (leaf for key in ("first", "second") for leaf in _leaves(node[key]))
    else:
        yield node


def test_the_foxglove_layout_is_one_well_formed_layout():
    layout = json.loads(LAYOUT.read_text(encoding="utf-8"))
    assert set(layout) >= {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"}
    leaves = list(_leaves(layout["layout"]))
    assert sorted(leaves) == sorted(layout["configById"]), "every panel placed once, and only those"
    assert all(re.fullmatch(r"[A-Za-z ]+![a-z0-9]+", p) for p in leaves)


def _layout_messages(bag, queries, topic: str) -> list:
    """The recorded bag's messages on ``topic``; the query topic's from the recording with queries
    on (the first recording's node runs with them off, so its outputs stay its golden's)."""
    source = queries if topic == "/" + contract.QUERY else bag
    return [m.value for m in source.messages if m.topic == topic]


def test_the_queries_recording_equals_its_golden_and_asks_what_the_engine_says():
    """bag_replays/recorded/trip_mixed_queries_node: the same inputs, the node with query_costs set."""
    doc = recorded_outputs(QUERIES_BAG)
    golden = json.loads(golden_path(QUERIES_BAG).read_text(encoding="utf-8"))
    assert values_differ(doc, golden) == []
    asked = doc["topics"]["/" + contract.QUERY]
    assert values_differ(asked, expected_queries(BAG_DIR / "trip_mixed", QUERY_PARAMS["query_costs"])) == []
    assert [q["kind"] for q in asked] == ["intention", "wellbeing_trust", "intention"]
    first = recorded_outputs(BAG)["topics"]
    assert values_differ({t: v for t, v in doc["topics"].items() if t != "/" + contract.QUERY}, first) == []
    assert {"queries_published", "last_query"} <= set(doc["diagnostics"]["keys"])
    assert "queries_published" not in recorded_outputs(BAG)["diagnostics"]["keys"]


def test_every_topic_and_field_path_of_the_foxglove_layout_exists_in_the_recorded_bag():
    layout = json.loads(LAYOUT.read_text(encoding="utf-8"))
    bag, queries = read_bag(BAG), read_bag(QUERIES_BAG)
    paths = layout_paths(layout)
    assert len(paths) >= 10
    for panel, path, leaf_types in paths:
        topic, _, fields = path.partition(".")
        messages = _layout_messages(bag, queries, topic)
        assert messages, f"{panel}: topic {topic} has no message in {BAG.name}"
        for value in messages:
            try:
                leaf = resolve(value, fields)
            except (AttributeError, IndexError) as exc:
                raise AssertionError(f"{panel}: {path} does not resolve in {topic}: {exc}") from None
            # a plot needs a number (bool and int included), not a message or an array
            assert isinstance(leaf, leaf_types), (panel, path, leaf)


def test_every_layout_path_resolves_in_what_foxglove_libraries_decode():
    """The same paths on the messages as Foxglove's own decoder (@foxglove/rosmsg2-serialization)
    gives them to its panels (skipped without node/npm); the query panel's in the queries' recording."""
    from bag_readers import foxglove_read

    mcap = (BAG / f"{NAME}_0.mcap").resolve()
    with_queries = (QUERIES_BAG / f"{QUERIES_NAME}_0.mcap").resolve()
    both = foxglove_read([mcap, with_queries])
    decoded = both[str(mcap)]["messages"]
    decoded += [m for m in both[str(with_queries)]["messages"] if m[0] == "/" + contract.QUERY]
    for panel, path, leaf_types in layout_paths(json.loads(LAYOUT.read_text(encoding="utf-8"))):
        topic, _, fields = path.partition(".")
        values = [value for t, _, value in decoded if t == topic]
        assert values, f"{panel}: Foxglove finds no message on {topic}"
        for value in values:
            assert isinstance(resolve(value, fields), leaf_types), (panel, path)


def test_the_layout_check_catches_a_wrong_field_and_a_wrong_topic():
    bag = read_bag(BAG)
    belief = next(m.value for m in bag.messages if m.topic == "/" + contract.BELIEF_STATE)
    assert isinstance(resolve(belief, "mean_wellbeing"), float)
    with pytest.raises(AttributeError):
        resolve(belief, "mean_wellbeeing")
    summary = next(m.value for m in bag.messages if m.topic == "/" + contract.SUMMARY)
    with pytest.raises(IndexError):
        resolve(summary, "data[7]")
    assert not [m for m in bag.messages if m.topic == "/wellbeing_trust/beliefstate"]


def test_the_layout_selects_the_nodes_status_by_name_not_by_position():
    """Issue 31: ``status[0]`` showed whichever node's status came first when several run."""
    pytest.importorskip("diagnostic_msgs", reason="ROS 2 messages (optional group 'ros') are not installed")
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    layout = json.loads(LAYOUT.read_text(encoding="utf-8"))
    path = layout["configById"]["RawMessages!wbtdiagvalues"]["topicPath"]
    assert "[0]" not in path
    ours = DiagnosticStatus(name="wbt_decision_support: belief and decision", values=[KeyValue(key="k", value="v")])
    other = DiagnosticStatus(name="battery", values=[])
    for statuses in ([other, ours], [ours, other]):
        values = resolve(DiagnosticArray(status=statuses), path.partition(".")[2])
        assert [kv.key for kv in values] == ["k"]
    with pytest.raises(IndexError):
        resolve(DiagnosticArray(status=[other]), path.partition(".")[2])


def test_the_layout_is_shipped_beside_the_docs():
    assert LAYOUT.is_file() and Path(LAYOUT).stat().st_size < 64_000
