"""A producer process (planner, perception or HMI role): publishes typed InteractionEvents.

    python tests/event_producer.py PLAN.json

PLAN: ``{"topic": "/ns/interaction/events", "producer": "planner", "offsets":
[{"offset_ns": ..., "jitter_ns": ..., "kind": ..., "action": ..., ...}, ...]}``.  The process
waits for the node's subscription, prints ``connected``, reads the start time (ns, wall clock)
from stdin, then publishes each event stamped ``start + offset_ns`` at wall time
``start + offset_ns + jitter_ns``, so several such processes give real cross-process
reordering.  Prints ``done N``.  Used by the tests and by benchmarks/bench_node.py.
"""

from __future__ import annotations

import json
import sys
import time


def main(plan_path: str) -> int:
    import rclpy
    from rclpy.duration import Duration

    from wbt_msgs.msg import InteractionEvent
    from wbt_ros import contract

    with open(plan_path) as fh:
        plan = json.load(fh)
    rclpy.init()
    node = rclpy.create_node(f"producer_{plan['producer']}_{int(time.time() * 1e6) % 10**9}")
    pub = node.create_publisher(InteractionEvent, plan["topic"],
                                contract.qos_profile(contract.input_qos(contract.INPUT_DEPTH)))
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    if pub.get_subscription_count() == 0:
        print("no subscriber", flush=True)
        return 1
    print("connected", flush=True)
    start = int(sys.stdin.readline())
    msgs = []
    for e in plan["offsets"]:
        m = InteractionEvent(trip_id=e.get("trip_id", ""), other_id=e.get("other_id", ""), producer=plan["producer"],
                             kind=e["kind"], contributor=e.get("contributor", 0), action=e.get("action", 0),
                             wellbeing=float(e.get("wellbeing", 0.0)), trust=float(e.get("trust", 0.0)))
        stamp = start + int(e["offset_ns"])
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        msgs.append((stamp + int(e.get("jitter_ns", 0)), m))
    msgs.sort(key=lambda x: x[0])
    for send_ns, m in msgs:
        delay = (send_ns - time.time_ns()) / 1e9
        if delay > 0:
            time.sleep(delay)
        pub.publish(m)
    pub.wait_for_all_acked(Duration(seconds=10))
    print(f"done {len(msgs)}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
