"""The child processes of ``bench_node.py`` (``--role NAME``): a subscriber and a publisher for
the rates scene, an echo node (the transport baseline, no engine), and the multi-producer
scene's subscriber.  Each stamps with CLOCK_MONOTONIC (shared by all processes on Linux) and
writes what it measured to ``--out`` as JSON."""

from __future__ import annotations

import json
import time
from pathlib import Path

from node_setup import now_ns


class _Spinner:
    """One EventsExecutor for the process (``rclpy.spin_once(node)`` re-adds the node to the
    global executor on every call, which is slow enough to delay receipt stamps)."""

    def __init__(self, node):
        from rclpy.experimental import EventsExecutor

        self.executor = EventsExecutor()
        self.executor.add_node(node)

    def spin_once(self, node=None, timeout_sec: float = 0.01):
        self.executor.spin_once(timeout_sec=timeout_sec)


def _ros_node(name: str, namespace: str):
    import rclpy

    rclpy.init()
    node = rclpy.create_node(name, namespace=namespace)
    return _Spinner(node), node


def role_subscriber(args) -> int:
    """Receive outputs; print READY once matched and settled, exit after --expect utilities."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from msg_adapters.outputs import OUTPUT_TOPICS
    from msg_adapters.ros_types import interface_class

    rclpy, node = _ros_node("bench_subscriber", args.namespace)
    times = {"action": [], "eu": []}
    deep = QoSProfile(depth=100000, reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(
        depth=100000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )
    action_topic, eu_topic = "wellbeing_trust/recommended_action", "wellbeing_trust/expected_utility"
    s_action = node.create_subscription(
        interface_class(OUTPUT_TOPICS[action_topic]), action_topic, lambda m: times["action"].append(now_ns()), latched
    )
    s_eu = node.create_subscription(
        interface_class(OUTPUT_TOPICS[eu_topic]), eu_topic, lambda m: times["eu"].append(now_ns()), deep
    )
    print(json.dumps({"listening": True}), flush=True)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not (
        s_action.get_publisher_count() and s_eu.get_publisher_count() and times["action"]
    ):
        rclpy.spin_once(node, timeout_sec=0.01)
    first_action = times["action"][0] if times["action"] else None
    settle = time.monotonic() + 0.3
    while time.monotonic() < settle:
        rclpy.spin_once(node, timeout_sec=0.01)
    times = {"action": [], "eu": []}
    print(json.dumps({"ready": True, "first_action_ns": first_action}), flush=True)
    last = time.monotonic() + 30  # generous until the first event arrives (publisher start-up)
    while min(len(times["eu"]), len(times["action"])) < args.expect and time.monotonic() - last < args.idle_s:
        before = len(times["eu"]) + len(times["action"])
        rclpy.spin_once(node, timeout_sec=0.05)
        if len(times["eu"]) + len(times["action"]) != before:
            last = time.monotonic()
    Path(args.out).write_text(json.dumps(times))
    node.destroy_node()
    return 0


def role_publisher(args) -> int:
    """Publish --count robot actions at --rate per second once the node is subscribed."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from msg_adapters.inputs import INPUT_TOPICS
    from msg_adapters.ros_types import interface_class

    rclpy, node = _ros_node("bench_publisher", args.namespace)
    topic = "interaction/robot_action"
    msg_type = interface_class(INPUT_TOPICS[topic])
    pub = node.create_publisher(msg_type, topic, QoSProfile(depth=100000, reliability=ReliabilityPolicy.RELIABLE))
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.01)
    time.sleep(1.0)  # discovery is not symmetric: give the node time to match this writer too
    msgs = [msg_type(data="yield"), msg_type(data="unyield")]
    sent = []
    period = 1e9 / args.rate
    start = now_ns()
    for k in range(args.count):
        due = start + int(k * period)
        while True:
            t = now_ns()
            if t >= due:
                break
            if due - t > 200_000:
                time.sleep((due - t - 150_000) / 1e9)
        sent.append(now_ns())
        pub.publish(msgs[k % 2])
    Path(args.out).write_text(json.dumps({"sent": sent}))
    time.sleep(0.5)  # let reliable retransmissions finish before the writer goes away
    node.destroy_node()
    return 0


def role_echo(args) -> int:
    """Transport baseline: answer each robot action with a fixed utility and action, no engine."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from msg_adapters.inputs import INPUT_TOPICS
    from msg_adapters.outputs import OUTPUT_TOPICS
    from msg_adapters.ros_types import interface_class

    spinner, node = _ros_node("bench_echo", args.namespace)
    import rclpy

    action_t = interface_class(OUTPUT_TOPICS["wellbeing_trust/recommended_action"])
    eu_t = interface_class(OUTPUT_TOPICS["wellbeing_trust/expected_utility"])
    pub_action = node.create_publisher(
        action_t,
        "wellbeing_trust/recommended_action",
        QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL),
    )
    pub_eu = node.create_publisher(
        eu_t, "wellbeing_trust/expected_utility", QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    )

    def answer(msg):
        pub_eu.publish(eu_t(data=[0.0, 1.0]))
        pub_action.publish(action_t(data=msg.data))

    node.create_subscription(
        interface_class(INPUT_TOPICS["interaction/robot_action"]),
        "interaction/robot_action",
        answer,
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
    )
    pub_action.publish(action_t(data="yield"))
    try:
        while rclpy.ok():
            spinner.spin_once(timeout_sec=0.25)
    except (KeyboardInterrupt, Exception):  # noqa: BLE001 -- terminated by the orchestrator
        pass
    return 0


def role_mp_subscriber(args) -> int:
    """Multi-producer scene: record (decision_id, receipt wall ns) of every typed Recommendation
    and the node's last diagnostics values; exit after --idle-s without news (no recommendation
    and no counter moving in /diagnostics)."""
    import rclpy as _rclpy
    from wbt_msgs.msg import Recommendation

    from msg_adapters.diagnostics import status_from_message
    from msg_adapters.ros_types import DIAGNOSTIC_ARRAY_TYPE, interface_class
    from wbt_ros import contract

    spinner, node = _ros_node("bench_mp_subscriber", args.namespace)
    recs, diag = [], {}

    def on_diag(msg):
        if msg.status:
            st = status_from_message(msg)
            if st["hardware_id"] == contract.node_path(args.namespace):
                diag.update(st["values"])

    sub = node.create_subscription(
        Recommendation,
        contract.RECOMMENDATION,
        lambda m: recs.append((int(m.decision_id), time.time_ns())),
        contract.qos_profile(contract.latched_qos(100000)),
    )
    node.create_subscription(interface_class(DIAGNOSTIC_ARRAY_TYPE), contract.DIAGNOSTICS, on_diag, 100)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not (sub.get_publisher_count() and recs and diag):
        spinner.spin_once(timeout_sec=0.01)
    params = _node_parameters(
        node, spinner, contract.node_path(args.namespace), ("executor", "state_file", "model_file")
    )
    print(json.dumps({"ready": True}), flush=True)
    recs.clear()
    last, count, counters = time.monotonic() + 60, 0, None
    while time.monotonic() - last < args.idle_s:
        spinner.spin_once(timeout_sec=0.05)
        now = tuple(diag.get(k) for k in ("inputs_accepted", "inputs_rejected", "inputs_dropped_by_middleware"))
        if len(recs) != count or now != counters:  # a node still working through a backlog counts on
            count, counters, last = len(recs), now, time.monotonic()
    settle = time.monotonic() + 2.5  # two more diagnostics periods: the final counters
    while time.monotonic() < settle:
        spinner.spin_once(timeout_sec=0.05)
    Path(args.out).write_text(json.dumps({"recs": recs, "diag": diag, "params": params}))
    node.destroy_node()
    _rclpy.try_shutdown()
    return 0


def _node_parameters(node, spinner, node_path: str, names: tuple[str, ...]) -> dict:
    """The values the running node holds for ``names``, from its ``get_parameters`` service
    (what the bench prints is then what the node runs with, not what it was asked for)."""
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    client = node.create_client(GetParameters, f"{node_path}/get_parameters")
    deadline = time.monotonic() + 30
    while not client.service_is_ready() and time.monotonic() < deadline:
        spinner.spin_once(timeout_sec=0.05)
    future = client.call_async(GetParameters.Request(names=list(names)))
    while not future.done() and time.monotonic() < deadline:
        spinner.spin_once(timeout_sec=0.05)
    if not future.done():
        return {}
    return {n: parameter_value_to_python(v) for n, v in zip(names, future.result().values)}


ROLES = {
    "subscriber": role_subscriber,
    "publisher": role_publisher,
    "echo": role_echo,
    "mp_subscriber": role_mp_subscriber,
}
