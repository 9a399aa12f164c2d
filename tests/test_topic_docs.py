"""The README's topics table against the code: every topic the node declares is in the table and
every row is a topic the node declares, with the same type, direction and QoS (reliability,
durability, depth).  Checked twice: against the declarations (``wbt_ros/contract.py`` for names
and QoS, ``msg_adapters`` for types; no ROS needed), and against a real ``DecisionNode`` started
in-process, whose publishers and subscriptions and the ROS graph's view of them are read back.
The code is the reference; fix the table a test names.
"""

from __future__ import annotations

import re
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import pytest

from msg_adapters.inputs import ALL_INPUT_TOPICS
from msg_adapters.outputs import OUTPUT_TOPICS
from msg_adapters.ros_types import DIAGNOSTIC_ARRAY_TYPE
from msg_adapters.typed import BELIEF_STATE_TYPE, RECOMMENDATION_TYPE
from wbt_ros import contract
from wbt_ros.node.parameters import SPEC_BY_NAME

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
TABLE_HEADER = "| topic (relative) | type | dir | QoS | meaning |"
#: Topics every rclpy node has; not part of this node's contract.
STANDARD_TOPICS = {"/rosout", "/parameter_events"}


@dataclass(frozen=True)
class Row:
    """One documented topic: ROS type ``pkg/msg/Name``, ``in``/``out``, reliable?, latched?, depth."""

    type_name: str
    direction: str
    reliable: bool
    transient_local: bool
    depth: int


def _qos(text: str) -> tuple[bool, bool, int]:
    """(reliable, transient local, depth) from a QoS cell such as 'reliable, volatile, keep last 1000'."""
    flat = text.replace("*", "").lower()
    durable = "transient local" in flat
    assert durable != ("volatile" in flat), f"QoS cell {text!r}: say either 'volatile' or 'transient local'"
    depth = re.search(r"(?:keep last|depth)\s+(\d+)", flat)
    assert depth, f"QoS cell {text!r}: no 'keep last N' or 'depth N'"
    return "reliable" in flat and "best effort" not in flat, durable, int(depth.group(1))


def readme_topics() -> dict[str, Row]:
    lines = README.read_text(encoding="utf-8").splitlines()
    assert TABLE_HEADER in lines, f"README.md: the topics table (header {TABLE_HEADER!r}) is gone"
    rows: dict[str, Row] = {}
    previous_qos = None
    for line in lines[lines.index(TABLE_HEADER) + 2 :]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        assert len(cells) == 5, f"README.md topics table: cannot read row {line!r}"
        topic, type_cell, direction, qos_cell, _meaning = cells
        name = re.fullmatch(r"`([\w/]+)`", topic)
        short_type = re.fullmatch(r"`(\w+)/(\w+)`", type_cell)
        assert name and short_type and direction in ("in", "out"), f"README.md topics table: row {line!r}"
        qos = previous_qos if qos_cell == "same" else _qos(qos_cell)
        assert qos is not None, f"README.md topics table: 'same' QoS on the first row {line!r}"
        previous_qos = qos
        assert name.group(1) not in rows, f"README.md topics table: {name.group(1)} twice"
        rows[name.group(1)] = Row(f"{short_type.group(1)}/msg/{short_type.group(2)}", direction, *qos)
    return rows


def declared_topics() -> dict[str, Row]:
    """What the code declares, with the depth parameters at their defaults."""
    depth_in = SPEC_BY_NAME["input_queue_depth"].default
    depth_out = SPEC_BY_NAME["output_queue_depth"].default
    outputs = {**OUTPUT_TOPICS, contract.RECOMMENDATION: RECOMMENDATION_TYPE, contract.BELIEF_STATE: BELIEF_STATE_TYPE}
    rows = {t: Row(ty, "in", True, *_spec(contract.input_qos(depth_in))) for t, ty in ALL_INPUT_TOPICS.items()}
    for topic, type_name in outputs.items():
        spec = contract.latched_qos() if contract.is_latched(topic) else contract.stream_qos(depth_out)
        rows[topic] = Row(type_name, "out", True, *_spec(spec))
    rows[contract.DIAGNOSTICS] = Row(DIAGNOSTIC_ARRAY_TYPE, "out", True, False, contract.DIAGNOSTICS_DEPTH)
    return rows


def _spec(spec: contract.QosSpec) -> tuple[bool, int]:
    return spec.transient_local, spec.depth


def _differences(documented: dict[str, Row], actual: dict[str, Row], what: str) -> list[str]:
    problems = [f"{t}: {what} has it, the README table does not" for t in sorted(set(actual) - set(documented))]
    problems += [f"{t}: in the README table, not in {what}" for t in sorted(set(documented) - set(actual))]
    problems += [
        f"{t}: README says {documented[t]}, {what} has {actual[t]}"
        for t in sorted(set(documented) & set(actual))
        if documented[t] != actual[t]
    ]
    return problems


def test_the_qos_cell_reader_tells_volatile_latched_and_depth_apart():
    assert _qos("reliable, volatile, keep last 1000") == (True, False, 1000)
    assert _qos("reliable, **transient local, depth 1** (latched)") == (True, True, 1)
    assert _qos("best effort, volatile, depth 5") == (False, False, 5)
    with pytest.raises(AssertionError):
        _qos("reliable, keep last 10")


def test_readme_topics_table_matches_the_declared_contract():
    problems = _differences(readme_topics(), declared_topics(), "contract.py/msg_adapters")
    assert not problems, "README.md topics table vs the code:\n" + "\n".join(problems)


def _type_name(msg_type: type) -> str:
    package = msg_type.__module__.split(".")[0]
    return f"{package}/msg/{msg_type.__name__}"


@pytest.fixture
def running_node():
    """A real DecisionNode on the shipped model in a fresh rclpy context and a unique namespace."""
    rclpy = pytest.importorskip("rclpy", reason="ROS 2 rclpy (optional group 'ros') is not installed")
    from rclpy.context import Context

    from wbt_ros.node.decision_node import DecisionNode

    context = Context()
    rclpy.init(context=context)
    node = None
    try:
        node = DecisionNode(context=context, namespace=f"/topicdocs_{uuid.uuid4().hex[:8]}")
        yield node
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def _relative(node, topic: str) -> str:
    prefix = node.get_namespace().rstrip("/") + "/"
    return topic[len(prefix) :] if topic.startswith(prefix) else topic


@pytest.mark.ros
def test_readme_topics_table_matches_what_a_running_node_declares(running_node):
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from msg_adapters.typed import available

    node = running_node
    actual: dict[str, Row] = {}
    for direction, endpoints in (("out", node.publishers), ("in", node.subscriptions)):
        for endpoint in endpoints:
            if endpoint.topic_name in STANDARD_TOPICS:
                continue
            qos = endpoint.qos_profile
            actual[_relative(node, endpoint.topic_name)] = Row(
                _type_name(endpoint.msg_type),
                direction,
                qos.reliability == ReliabilityPolicy.RELIABLE,
                qos.durability == DurabilityPolicy.TRANSIENT_LOCAL,
                qos.depth,
            )
    documented = readme_topics()
    if not available():  # no wbt_msgs here: the node serves the std_msgs topics only (and says so)
        documented = {t: r for t, r in documented.items() if not r.type_name.startswith("wbt_msgs/")}
    problems = _differences(documented, actual, "the running node")
    assert not problems, "README.md topics table vs a running DecisionNode:\n" + "\n".join(problems)

    # The ROS graph sees the same names and types (what `ros2 topic list -t` would print).
    name, namespace = node.get_name(), node.get_namespace()
    deadline = time.monotonic() + 10
    while True:
        graph = {_relative(node, t): types for t, types in node.get_publisher_names_and_types_by_node(name, namespace)}
        graph.update(
            {_relative(node, t): types for t, types in node.get_subscriber_names_and_types_by_node(name, namespace)}
        )
        seen = {t: types for t, types in graph.items() if t not in STANDARD_TOPICS}
        if set(seen) >= set(documented) or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    assert set(seen) == set(documented), f"graph: {sorted(seen)}, README: {sorted(documented)}"
    wrong = {t: types for t, types in seen.items() if types != [documented[t].type_name]}
    assert not wrong, f"graph types differ from the README table: {wrong}"
