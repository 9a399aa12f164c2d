"""A producer process (planner, perception or HMI role): publishes typed InteractionEvents.

    python tests/event_producer.py PLAN.json

PLAN: ``{"topic": "/ns/interaction/events", "producer": "planner", "offsets":
[{"offset_ns": ..., "jitter_ns": ..., "kind": ..., "action": ..., ...}, ...]}``.  The process
waits for the node's subscription, prints ``connected``, reads the start time (ns, wall clock)
from stdin, then publishes each event stamped ``start + offset_ns`` at wall time
``start + offset_ns + jitter_ns``, so several such processes give real cross-process
reordering.  A second number on that line, ``START STAMP_START``, stamps the events
``STAMP_START + offset_ns`` instead (a node on simulated time: the stamps are on the test's
/clock, the publishing still paced on the wall clock).  Prints ``done N; published - stamp max
X ms, K over the window``: K events this process itself published more than the plan's
``window_ns`` (default 0.25 s) after their planned time (starved of CPU), which a node on the
wall clock with that reorder window rightly rejects as too old.
Used by the tests and by benchmarks/bench_node.py.

With ``"std_msgs": true`` in the plan the same events go to the five std_msgs compatibility
topics under the plan's ``namespace`` instead (no stamps: the node stamps them on arrival).
"""

from __future__ import annotations

import json
import sys
import time

#: How long the process waits for the node to acknowledge what it published before it exits
#: (s): a writer destroyed with unacknowledged samples loses them, and no reader hears of it
#: (under an overload the node's reader may hold a backlog this long; 10 s lost 1,000 once).
ACK_WAIT_S = 45


def main(plan_path: str) -> int:
    import rclpy
    from rclpy.duration import Duration
    from wbt_msgs.msg import InteractionEvent

    from wbt_ros import contract

    with open(plan_path) as fh:
        plan = json.load(fh)
    rclpy.init()
    node = rclpy.create_node(f"producer_{plan['producer']}_{int(time.time() * 1e6) % 10**9}")
    qos = contract.qos_profile(contract.input_qos(contract.INPUT_DEPTH))
    if plan.get("std_msgs"):
        return _std_msgs(plan, node, qos)
    pub = node.create_publisher(InteractionEvent, plan["topic"], qos)
    if not _connected([pub]):
        return 1
    start, *stamp_start = (int(x) for x in sys.stdin.readline().split())
    shift = start - (stamp_start[0] if stamp_start else start)  # wall time - stamp
    msgs = []
    for e in plan["offsets"]:
        m = InteractionEvent(
            trip_id=e.get("trip_id", ""),
            other_id=e.get("other_id", ""),
            producer=plan["producer"],
            kind=e["kind"],
            contributor=e.get("contributor", 0),
            action=e.get("action", 0),
            wellbeing=float(e.get("wellbeing", 0.0)),
            trust=float(e.get("trust", 0.0)),
        )
        stamp = start - shift + int(e["offset_ns"])
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        msgs.append((stamp + shift + int(e.get("jitter_ns", 0)), m))
    msgs.sort(key=lambda x: x[0])
    sent = _publish_at([(send, pub, m) for send, m in msgs])
    pub.wait_for_all_acked(Duration(seconds=ACK_WAIT_S))
    late = [t - shift - (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec) for t, (_, m) in zip(sent, msgs)]
    over = sum(1 for x in late if x > int(plan.get("window_ns", 250_000_000)))
    print(
        f"done {len(msgs)}; published - stamp max {max(late, default=0) / 1e6:.1f} ms, {over} over the window",
        flush=True,
    )
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def _connected(pubs) -> bool:
    deadline = time.monotonic() + 30
    while any(p.get_subscription_count() == 0 for p in pubs) and time.monotonic() < deadline:
        time.sleep(0.01)
    if any(p.get_subscription_count() == 0 for p in pubs):
        print("no subscriber", flush=True)
        return False
    print("connected", flush=True)
    return True


def _publish_at(items) -> list[int]:
    """(wall time ns, publisher, message), published in time order at those times; returns
    when each was published (wall ns, in that order): a process starved of CPU publishes late."""
    sent = []
    for send_ns, pub, m in sorted(items, key=lambda x: x[0]):
        delay = (send_ns - time.time_ns()) / 1e9
        if delay > 0:
            time.sleep(delay)
        pub.publish(m)
        sent.append(time.time_ns())
    return sent


def _std_msgs(plan, node, qos) -> int:
    import rclpy
    from rclpy.duration import Duration
    from std_msgs.msg import Float64MultiArray, String

    from wbt_ros import contract

    ns = plan["namespace"].rstrip("/")
    topic_of = {
        1: contract.CONTRIBUTOR,
        2: contract.ROBOT_ACTION,
        3: contract.RIDER_INTENTION,
        4: contract.SCOOTER_ACTION,
        5: contract.RIDER_REPORT,
    }
    kinds = sorted({int(e["kind"]) for e in plan["offsets"]})
    pubs = {
        k: node.create_publisher(Float64MultiArray if k == 5 else String, f"{ns}/{topic_of[k]}", qos) for k in kinds
    }
    if not _connected(list(pubs.values())):
        return 1
    start = int(sys.stdin.readline())
    names = ("unyield", "yield")
    items = []
    for e in plan["offsets"]:
        k = int(e["kind"])
        if k == 5:
            m = Float64MultiArray(data=[float(e.get("wellbeing", 0.0)), float(e.get("trust", 0.0))])
        elif k == 1:
            m = String(data="scooter" if e.get("contributor", 0) == 1 else "robot")
        else:
            m = String(data=names[int(e.get("action", 0))])
        items.append((start + int(e["offset_ns"]) + int(e.get("jitter_ns", 0)), pubs[k], m))
    _publish_at(items)
    for p in pubs.values():
        p.wait_for_all_acked(Duration(seconds=ACK_WAIT_S))
    print(f"done {len(items)}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
