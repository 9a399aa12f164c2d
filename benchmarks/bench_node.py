#!/usr/bin/env python3
"""Benchmark of the wbt_decision_support node over real ROS 2 (three processes).

    python benchmarks/bench_node.py                 # full run (about 1.5 minutes)
    python benchmarks/bench_node.py --quick         # 3 s per rate, fewer rates

A publisher process sends ``interaction/robot_action`` events (one topic, so DDS keeps them
in order; each event yields exactly one recommendation); a subscriber process receives
``wellbeing_trust/recommended_action`` and ``wellbeing_trust/expected_utility``.  Both stamp
with CLOCK_MONOTONIC (shared by all processes on Linux), so latency = receipt - publish.

Prints: node start (process spawn) to first recommendation received; p50/p99 latency at a
moderate rate; for each offered rate over ``--duration`` seconds, events lost (no
expected_utility received) and p99; the highest rate with zero lost events; node RSS.
Targets: p99 <= 5 ms, >= 1000 events/s with nothing lost, start <= 1.5 s, RSS <= 150 MB.
Not a test: numbers depend on the machine and its load.

    python benchmarks/bench_node.py --scene multi-producer   # 2 x 60 s

The multi-producer scene: three publisher processes in the planner (contributor, scooter
action), perception (other's action) and HMI (intention, rider report) roles send full
interaction cycles at a combined ``--rate`` messages/s, each message delayed by a random
0..``--jitter-ms`` after its stamp, for ``--duration`` s: once on the typed
``interaction/events`` and once, in the same run, on the five std_msgs topics.  Prints valid
events rejected or lost, decisions without a recommendation, p50/p99 from each decision's
opening message being sent (its stamp + its jitter) to its first recommendation received,
and the node's RSS over the run.  Targets: zero rejected or lost, p99 <= 5 ms, RSS flat.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))


def now_ns() -> int:
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


# --- roles (run in child processes) ------------------------------------------------------------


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
    and the node's last diagnostics values; exit after --idle-s without news."""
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
    print(json.dumps({"ready": True}), flush=True)
    recs.clear()
    last, count = time.monotonic() + 60, 0
    while time.monotonic() - last < args.idle_s:
        spinner.spin_once(timeout_sec=0.05)
        if len(recs) != count:
            count, last = len(recs), time.monotonic()
    settle = time.monotonic() + 2.5  # two more diagnostics periods: the final counters
    while time.monotonic() < settle:
        spinner.spin_once(timeout_sec=0.05)
    Path(args.out).write_text(json.dumps({"recs": recs, "diag": diag}))
    node.destroy_node()
    _rclpy.try_shutdown()
    return 0


def multi_producer_plans(rate: float, duration: float, jitter_ms: float, seed: int = 0):
    """Offsets of full cycles (contributor robot, other's action, contributor scooter,
    intention, scooter action) at ``rate`` messages/s, split by role, with per-message jitter."""
    import numpy as np

    rng = np.random.default_rng(seed)
    spacing = int(1e9 / rate)
    plans = {"planner": [], "perception": [], "hmi": []}
    opens = []  # (offset, jitter) of each decision's contributor 'scooter'
    k, t = 0, 0
    n_cycles = int(rate * duration) // 5
    for _cycle in range(n_cycles):
        cycle = [
            ("planner", {"kind": 1, "contributor": 0}),
            ("perception", {"kind": 2, "action": int(rng.integers(2))}),
            ("planner", {"kind": 1, "contributor": 1}),
            ("hmi", {"kind": 3, "action": int(rng.integers(2))}),
            ("planner", {"kind": 4, "action": int(rng.integers(2))}),
        ]
        for role, fields in cycle:
            jitter = int(rng.integers(0, int(jitter_ms * 1e6) + 1))
            plans[role].append({"offset_ns": t, "jitter_ns": jitter, **fields})
            if fields.get("kind") == 1 and fields.get("contributor") == 1:
                opens.append((t, jitter))
            t += spacing
            k += 1
    return plans, opens, k


def run_multi_producer(namespace: str, model: str, args, work: Path, std_msgs: bool) -> dict:
    plans, opens, n = multi_producer_plans(args.mp_rate, args.duration, args.jitter_ms)
    node = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "wbt_ros.node",
            "--ros-args",
            "-r",
            f"__ns:={namespace}",
            "-p",
            f"model_file:={model}",
            "-p",
            "diagnostics_period_s:=1.0",
            "-p",
            f"executor:={args.executor}",
        ],
        cwd=REPO_ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    out = work / f"mp_{'std' if std_msgs else 'typed'}.json"
    sub = spawn_role("mp_subscriber", namespace, "--out", str(out), "--idle-s", "5")
    producers = []
    rss = []
    try:
        wait_ready(sub)
        from wbt_ros import contract

        for role, offsets in plans.items():
            plan = work / f"plan_{role}.json"
            plan.write_text(
                json.dumps(
                    {
                        "topic": f"{namespace}/{contract.EVENTS}",
                        "namespace": namespace,
                        "producer": role,
                        "std_msgs": std_msgs,
                        "offsets": offsets,
                    }
                )
            )
            producers.append(
                subprocess.Popen(
                    [sys.executable, str(REPO_ROOT / "tests" / "event_producer.py"), str(plan)],
                    cwd=REPO_ROOT,
                    text=True,
                    stdin=subprocess.PIPE,
                    stdout=subprocess.PIPE,
                )
            )
        for p in producers:
            line = p.stdout.readline().strip()
            if line != "connected":
                raise SystemExit(f"bench_node: producer did not connect ({line!r})")
        start = time.time_ns() + 500_000_000
        for p in producers:
            p.stdin.write(f"{start}\n")
            p.stdin.flush()
        end = time.monotonic() + args.duration + 5
        while time.monotonic() < end and any(p.poll() is None for p in producers):
            rss.append(rss_mb(node.pid)[0])
            time.sleep(min(5.0, args.duration / 6))
        for p in producers:
            p.wait(timeout=args.duration + 60)
        rss.append(rss_mb(node.pid)[0])
        sub.wait(timeout=120)
    finally:
        for p in producers:
            if p.poll() is None:
                p.kill()
        node.terminate()
        node.wait(timeout=10)
    got = json.loads(out.read_text())
    first = {}
    for decision, received in got["recs"]:
        first.setdefault(decision, received)
    latency = [first[k + 1] - (start + off + jit) for k, (off, jit) in enumerate(opens) if k + 1 in first]
    raw = [first[k + 1] - (start + off) for k, (off, _) in enumerate(opens) if k + 1 in first]
    d = got["diag"]
    accepted, rejected = int(d.get("inputs_accepted", 0)), int(d.get("inputs_rejected", 0))
    return {
        "messages": n,
        "accepted": accepted,
        "rejected": rejected,
        "too_old": int(d.get("inputs_too_old", 0)),
        "lost": n - accepted - rejected - int(d.get("duplicates_dropped", 0)),
        "decisions": len(opens),
        "decisions_without_recommendation": len(opens) - sum(1 for k in range(len(opens)) if k + 1 in first),
        "p50_ms": percentile_ms(latency, 50) if latency else float("nan"),
        "p99_ms": percentile_ms(latency, 99) if latency else float("nan"),
        "p99_from_stamp_ms": percentile_ms(raw, 99) if raw else float("nan"),
        "rss_mb": rss,
        "last_rejection": d.get("last_rejection", ""),
    }


def scene_multi_producer(args, model: str, work: Path) -> int:
    print(
        f"multi-producer scene: 3 producer processes (planner, perception, hmi), {args.mp_rate:.0f} messages/s "
        f"combined, jitter 0..{args.jitter_ms:g} ms per message, {args.duration:g} s per run",
        flush=True,
    )
    for std_msgs in (False, True):
        what = "std_msgs topics (stamped on arrival)" if std_msgs else "typed interaction/events"
        r = run_multi_producer(f"{args.namespace}_{'std' if std_msgs else 'typed'}", model, args, work, std_msgs)
        # Decision ids count the decisions the node opened: once one contributor 'scooter' is
        # rejected they no longer name the k-th decision sent, so latency is only meaningful
        # when every decision got its recommendation.
        timing = (
            f"send-to-recommendation p50 {r['p50_ms']:.2f} ms, p99 {r['p99_ms']:.2f} ms "
            f"(stamp-to-recommendation p99 {r['p99_from_stamp_ms']:.2f} ms)"
            if r["decisions_without_recommendation"] == 0
            else "latency n/a (decisions lost)"
        )
        print(
            f"{what}: {r['messages']} messages, valid rejected {r['rejected']} (too old {r['too_old']}), "
            f"never processed {r['lost']}; decisions {r['decisions']}, without a recommendation "
            f"{r['decisions_without_recommendation']}; {timing}; "
            f"node RSS {' '.join(f'{x:.0f}' for x in r['rss_mb'])} MB; load average {os.getloadavg()[0]:.1f}",
            flush=True,
        )
        if r["rejected"]:
            print(f"  last rejection: {r['last_rejection']}", flush=True)
    return 0


# --- orchestration -------------------------------------------------------------------------------


def spawn_role(role: str, namespace: str, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, __file__, "--role", role, "--namespace", namespace, *extra],
        stdout=subprocess.PIPE,
        text=True,
        cwd=REPO_ROOT,
    )


def wait_ready(proc: subprocess.Popen) -> dict:
    line = proc.stdout.readline()
    if not line:
        raise SystemExit(f"bench_node: {proc.args[3]} process ended before it was ready")
    return json.loads(line)


def percentile_ms(values_ns, q) -> float:
    import numpy as np

    return float(np.percentile(np.asarray(values_ns, dtype=float), q)) / 1e6


def rss_mb(pid: int) -> tuple[float, float]:
    fields = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, value = line.partition(":")
        fields[key] = value.strip()
    return int(fields["VmRSS"].split()[0]) / 1024, int(fields["VmHWM"].split()[0]) / 1024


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
        node._on_input("interaction/robot_action", msgs[k % 2])
        times[k] = time.perf_counter_ns() - t
    node.destroy_node()
    rclpy.shutdown(context=context)
    return float(np.percentile(times, 50)) / 1e6, float(np.percentile(times, 99)) / 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--role", choices=("subscriber", "publisher", "echo", "mp_subscriber"), help=argparse.SUPPRESS)
    parser.add_argument("--namespace", default=f"/bench{os.getpid()}")
    parser.add_argument("--expect", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--idle-s", type=float, default=3.0, help=argparse.SUPPRESS)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    parser.add_argument("--rate", type=float, default=200.0, help=argparse.SUPPRESS)
    parser.add_argument("--count", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument(
        "--model",
        help="model file (default: the shipped params/default_model.yaml if present, else a random test model)",
    )
    parser.add_argument("--duration", type=float, default=10.0, help="seconds per offered rate (default 10)")
    parser.add_argument(
        "--rates",
        default="500,1000,1500,2000,3000,4000",
        help="offered event rates to try, ascending (default 500,...,4000)",
    )
    parser.add_argument("--state-file", action="store_true", help="run the node with checkpoints enabled")
    parser.add_argument(
        "--executor",
        default="events",
        choices=("events", "single_threaded"),
        help="the node's executor parameter (default events)",
    )
    parser.add_argument("--quick", action="store_true", help="3 s per rate, rates 500,1000,2000")
    parser.add_argument(
        "--scene",
        choices=("rates", "multi-producer"),
        default="rates",
        help="rates: the one-topic scene (default); multi-producer: three producer processes",
    )
    parser.add_argument("--mp-rate", type=float, default=1000.0, help="multi-producer: messages/s combined")
    parser.add_argument("--jitter-ms", type=float, default=50.0, help="multi-producer: max delay after the stamp")
    args = parser.parse_args()
    if args.scene == "multi-producer" and "--duration" not in sys.argv:
        args.duration = 60.0
    if args.role == "subscriber":
        return role_subscriber(args)
    if args.role == "publisher":
        return role_publisher(args)
    if args.role == "echo":
        return role_echo(args)
    if args.role == "mp_subscriber":
        return role_mp_subscriber(args)
    if args.quick:
        args.duration, args.rates = 3.0, "500,1000,2000"

    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    work = Path(tempfile.mkdtemp(prefix="bench_node_"))
    model = args.model
    if model is None:
        from wbt_ros.paths import DEFAULT_MODEL

        if DEFAULT_MODEL.exists():
            model = str(DEFAULT_MODEL)
        else:
            import numpy as np

            from wbt_ros.model import random_model, save_model

            model = str(save_model(random_model(np.random.default_rng(0)), work / "random_model.yaml"))
    node_args = [
        sys.executable,
        "-m",
        "wbt_ros.node",
        "--ros-args",
        "-r",
        f"__ns:={args.namespace}",
        "-p",
        f"model_file:={model}",
        "-p",
        "warn_throttle_s:=1.0",
        "-p",
        f"executor:={args.executor}",
    ]
    if args.state_file:
        node_args += ["-p", f"state_file:={work / 'belief.json'}"]
    print(
        f"model: {model}; executor: {args.executor}; checkpoints: {'on' if args.state_file else 'off'}; "
        f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}",
        flush=True,
    )
    if args.scene == "multi-producer":
        return scene_multi_producer(args, model, work)

    p50, p99 = callback_cost(model, str(work / "inprocess_belief.json") if args.state_file else "")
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
        rss, peak = rss_mb(node.pid)

        print(
            f"highest sustained rate with zero lost events over {args.duration:g} s: {best:.0f} events/s"
            if best
            else "no rate passed",
            flush=True,
        )
        print(f"node RSS: {rss:.0f} MB (peak {peak:.0f} MB)", flush=True)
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
    finally:
        node.terminate()
        node.wait(timeout=10)
        sub.kill()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
