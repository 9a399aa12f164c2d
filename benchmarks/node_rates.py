"""The one-topic scene of ``bench_node.py``: the node's own callback cost, its start-up, latency
at a moderate rate, the highest rate with nothing lost, its RSS, and the transport baseline of an
echo node without the engine."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

from node_setup import REPO_ROOT, now_ns, percentile_ms, rss_mb, spawn_role, wait_ready


def run_phase(namespace: str, rate: float, duration: float, work: Path) -> dict:
    count = max(1, int(rate * duration))
    sub_out, pub_out = work / "sub.json", work / "pub.json"
    sub = spawn_role("subscriber", namespace, "--expect", str(count), "--out", str(sub_out))
    wait_ready(sub)  # listening
    wait_ready(sub)  # matched and settled
    pub = spawn_role("publisher", namespace, "--rate", str(rate), "--count", str(count), "--out", str(pub_out))
    pub.wait(timeout=duration + 60)
    sub.wait(timeout=60)
    sent = json.loads(pub_out.read_text())["sent"]
    received = json.loads(sub_out.read_text())
    achieved = (len(sent) - 1) / ((sent[-1] - sent[0]) / 1e9) if len(sent) > 1 else float("nan")
    lost = len(sent) - len(received["eu"])
    result = {
        "rate": rate,
        "sent": len(sent),
        "achieved_rate": achieved,
        "lost": lost,
        "actions_received": len(received["action"]),
    }
    stream = received["action"] if len(received["action"]) == len(sent) else received["eu"]
    if len(stream) == len(sent):
        latency = [r - s for r, s in zip(stream, sent)]
        result.update(p50_ms=percentile_ms(latency, 50), p99_ms=percentile_ms(latency, 99), max_ms=max(latency) / 1e6)
    return result


def callback_cost(model: str, state_file: str = "", count: int = 5000) -> tuple[float, float]:
    """p50/p99 (ms) of the node's own per-input work: its subscription callback called
    directly (adapter, engine, checkpoint off, building and publishing the 4 messages), no DDS
    delivery and no executor.  Separates the node's cost from the transport's and the machine's."""
    import numpy as np
    import rclpy
    import rclpy.logging
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from msg_adapters.inputs import INPUT_TOPICS
    from msg_adapters.ros_types import interface_class
    from wbt_ros.node.decision_node import DecisionNode

    context = Context()
    rclpy.init(context=context)
    rclpy.logging.set_logger_level("bench_inprocess.wbt_decision_support", rclpy.logging.LoggingSeverity.WARN)
    node = DecisionNode(
        context=context,
        namespace="/bench_inprocess",
        parameter_overrides=[Parameter("model_file", value=model), Parameter("state_file", value=state_file)],
    )
    msg_type = interface_class(INPUT_TOPICS["interaction/robot_action"])
    msgs = [msg_type(data="yield"), msg_type(data="unyield")]
    times = np.empty(count)
    for k in range(count):
        t = time.perf_counter_ns()
        node.tracking.inputs.on_input("interaction/robot_action", msgs[k % 2])
        times[k] = time.perf_counter_ns() - t
    node.destroy_node()
    rclpy.shutdown(context=context)
    return float(np.percentile(times, 50)) / 1e6, float(np.percentile(times, 99)) / 1e6


def scene_rates(args, node_args: list[str], work: Path) -> int:
    p50, p99 = callback_cost(args.model_file, str(work / "inprocess_belief.json") if args.state_file else "")
    print(f"node callback per input (in-process, no DDS): p50 {p50:.3f} ms, p99 {p99:.3f} ms", flush=True)
    sub = spawn_role("subscriber", args.namespace, "--expect", "0", "--out", str(work / "start.json"))
    wait_ready(sub)  # listening: the subscriber's own start-up is not part of the node's
    spawned = now_ns()
    node = subprocess.Popen(node_args, cwd=REPO_ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        ready = wait_ready(sub)
        sub.wait(timeout=30)
        start_s = (ready["first_action_ns"] - spawned) / 1e9
        print(f"node start to first recommendation received: {start_s:.2f} s", flush=True)
        latency = run_phase(args.namespace, 200.0, 5.0 if not args.quick else 2.0, work)
        print(
            f"latency at {latency['rate']:.0f} events/s ({latency['sent']} events, lost {latency['lost']}): "
            f"p50 {latency.get('p50_ms', float('nan')):.2f} ms, p99 {latency.get('p99_ms', float('nan')):.2f} ms, "
            f"max {latency.get('max_ms', float('nan')):.2f} ms",
            flush=True,
        )
        best = rate_sweep(args, work)
        rss, peak = rss_mb(node.pid)
        print(
            f"highest sustained rate with zero lost events over {args.duration:g} s: {best:.0f} events/s"
            if best
            else "no rate passed",
            flush=True,
        )
        print(f"node RSS: {rss:.0f} MB (peak {peak:.0f} MB); load average {os.getloadavg()[0]:.1f}", flush=True)
        transport_baseline(args, work)
    finally:
        node.terminate()
        node.wait(timeout=10)
        sub.kill()
    return 0


def rate_sweep(args, work: Path) -> float | None:
    """Each offered rate of ``--rates`` in turn, until one loses events or cannot be offered."""
    best = None
    for rate in (float(r) for r in args.rates.split(",")):
        res = run_phase(args.namespace, rate, args.duration, work)
        print(
            f"offered {rate:6.0f}/s for {args.duration:g} s: achieved {res['achieved_rate']:7.0f}/s, "
            f"lost {res['lost']}, recommended_action received {res['actions_received']}/{res['sent']}, "
            f"p99 {res.get('p99_ms', float('nan')):.2f} ms",
            flush=True,
        )
        if res["lost"]:
            break
        best = res["achieved_rate"]
        if res["achieved_rate"] < 0.9 * rate:
            print("the publisher cannot offer more on this machine; stopping", flush=True)
            break
    return best


def transport_baseline(args, work: Path) -> None:
    """The same phases against an echo node (fixed answers, no engine): what DDS alone costs."""
    echo_ns = args.namespace + "_echo"
    echo = spawn_role("echo", echo_ns)
    try:
        for rate in (200.0, 1000.0):
            base = run_phase(echo_ns, rate, 5.0 if not args.quick else 2.0, work)
            print(
                f"transport baseline (echo node, no engine) at {rate:.0f}/s: lost {base['lost']}, "
                f"p50 {base.get('p50_ms', float('nan')):.2f} ms, p99 {base.get('p99_ms', float('nan')):.2f} ms",
                flush=True,
            )
    finally:
        echo.terminate()
        echo.wait(timeout=10)
