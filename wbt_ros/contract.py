"""The node's ROS contract, defined once: node name, topics, services, QoS, ready marker.

Everything that talks to ``wbt_decision_support`` -- the node itself, ``msg_adapters``, the
bag recorder and live replay, the demo, the tests and the benchmarks -- takes these names
from here, so a rename or a QoS change is one edit.  Topic names are relative (they resolve
under the node's namespace) except ``/diagnostics``.

The module is ROS-free (it is imported by bag readers that run without rclpy): QoS profiles
are described by :class:`QosSpec` and turned into ``rclpy.qos.QoSProfile`` objects on demand
by :func:`qos_profile`.
"""

from __future__ import annotations

from dataclasses import dataclass

NODE_NAME = "wbt_decision_support"

# -- inputs -------------------------------------------------------------------------------
#: The typed, stamped input (``wbt_msgs/msg/InteractionEvent``): the one topic whose order is
#: defined (by header stamp, within ``reorder_window_s``).
EVENTS = "interaction/events"
#: Compatibility inputs (std_msgs): order is NOT guaranteed across these topics; each message
#: is stamped with its arrival time.
CONTRIBUTOR = "interaction/contributor"
ROBOT_ACTION = "interaction/robot_action"
RIDER_INTENTION = "interaction/rider_intention"
SCOOTER_ACTION = "interaction/scooter_action"
RIDER_REPORT = "interaction/rider_report"

# -- outputs ------------------------------------------------------------------------------
#: std_msgs outputs (kept for existing consumers).
RECOMMENDED_ACTION = "wellbeing_trust/recommended_action"
EXPECTED_UTILITY = "wellbeing_trust/expected_utility"
BELIEF = "wellbeing_trust/belief"
SUMMARY = "wellbeing_trust/summary"
#: Typed outputs (``wbt_msgs/msg/Recommendation`` latched, ``wbt_msgs/msg/BeliefState``).
RECOMMENDATION = "wellbeing_trust/recommendation"
BELIEF_STATE = "wellbeing_trust/belief_state"
#: ``wbt_msgs/msg/Query`` latched: a question worth asking the rider (only with ``query_costs`` set).
QUERY = "wellbeing_trust/query"
DIAGNOSTICS = "/diagnostics"

# -- services -----------------------------------------------------------------------------
RESET_SERVICE = "~/reset"  # std_srvs/srv/Trigger
RESET_SERVICE_NAME = "reset"  # the same, relative to the node's fully qualified name

#: Logged once everything is published and subscribed (the readiness line for launchers).
READY_MARK = "ready:"


@dataclass(frozen=True)
class QosSpec:
    """Reliable, KEEP_LAST QoS: ``depth`` messages; ``transient_local`` = latched for late joiners."""

    depth: int
    transient_local: bool = False


#: Default history depths (input/output depths are node parameters; these are their defaults).
INPUT_DEPTH = 1000
OUTPUT_DEPTH = 1000
DIAGNOSTICS_DEPTH = 10


def input_qos(depth: int = INPUT_DEPTH) -> QosSpec:
    """Every input topic: reliable, volatile, ``depth`` deep (a producer's history; the node's
    own readers are keep-all: ``node/startup.input_qos``, docs/node.md#qos)."""
    return QosSpec(depth, False)


def stream_qos(depth: int = OUTPUT_DEPTH) -> QosSpec:
    """Streaming outputs (expected_utility, belief, summary, belief_state): reliable, volatile."""
    return QosSpec(depth, False)


def latched_qos(depth: int = 1) -> QosSpec:
    """recommended_action / recommendation / query: a late joiner gets the current one at once.

    The node publishes with depth 1; a subscriber that must see every recommendation while it
    listens asks for a deeper history (still transient local, so it is compatible).
    """
    return QosSpec(depth, True)


def is_latched(topic: str) -> bool:
    """Whether an output topic is published transient local."""
    return topic.endswith(RECOMMENDED_ACTION) or topic.endswith(RECOMMENDATION) or topic.endswith(QUERY)


def qos_profile(spec: QosSpec):
    """The ``rclpy.qos.QoSProfile`` for ``spec`` (imports rclpy)."""
    # rclpy only here (the 'ros' extra): the rest of the contract is read by ROS-free offline tools
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=spec.depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local else DurabilityPolicy.VOLATILE,
    )


def absolute(namespace: str | None, relative: str) -> str:
    """``relative`` under ``/namespace`` (``/relative`` in the root namespace)."""
    if relative.startswith("/"):
        return relative
    ns = (namespace or "").strip("/")
    return f"/{ns}/{relative}" if ns else f"/{relative}"


def node_path(namespace: str | None, name: str = NODE_NAME) -> str:
    """Fully qualified node name (services such as ``reset`` live under it)."""
    return absolute(namespace, name)
