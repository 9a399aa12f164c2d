"""``wbt demo``: start the node on the shipped model, replay the demo bag into it, show its outputs."""

from __future__ import annotations

import argparse
import os
import random
import sys

from ..paths import BAG_DIR, DEFAULT_MODEL
from . import CLIError

HELP = "start the node, replay the demo bag into it live and print what it publishes"
DESCRIPTION = (
    HELP
    + """.

Starts wbt-node (shipped default model, objective wellbeing, C = 0, no checkpoint) on its own
ROS domain (a random ROS_DOMAIN_ID unless you set one; ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
unless you set it), waits until it is ready, publishes the demo bag's messages with their
recorded timing and prints, per input message, what the node published in answer: belief means
+- sd of well-being w, trust t and the robot's well-being wO (on [0, 1]), P(intention = yield),
the expected utilities and the recommended action.  Finally checks that the node's numbers
equal the offline replay of the same bag (bit for bit) and stops the node.
"""
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.add_argument("--bag", default=str(BAG_DIR / "demo"), help="bag to replay (default: bag_replays/demo)")
    p.add_argument("--model", default=str(DEFAULT_MODEL), help="model file (default: params/default_model.yaml)")
    p.add_argument("--rate", type=float, default=1.0, metavar="R", help="replay speed factor (default 1)")
    p.add_argument(
        "--timeout",
        type=float,
        default=30.0,
        metavar="S",
        help="seconds to wait for the node to start and to answer each message (default 30)",
    )


def run(args) -> int:
    if not args.rate > 0:
        raise CLIError(f"--rate must be > 0, got {args.rate}")
    if "ROS_DOMAIN_ID" not in os.environ:
        os.environ["ROS_DOMAIN_ID"] = str(random.SystemRandom().randint(101, 180))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

    # imported on use: keeps numpy, rclpy ('ros' extra), mcap ('bags' extra) out of `wbt --help`
    from ..bags.live import InputPublisher, LiveReplayError, NodeBarrier, publish_lockstep, reset_node
    from ..bags.mcap_io import BagError
    from ..bags.node_outputs import OutputWatcher
    from ..bags.node_process import NodeProcess, NodeStartError
    from ..bags.replay import input_messages, read_input_bag, replay_offline
    from ..bags.replay_table import HEADER, format_row
    from ..bags.ros_session import RosSessionError, ros_session
    from ..model import load_model

    shown_bag = os.path.relpath(args.bag) if not os.path.relpath(args.bag).startswith("..") else args.bag

    def say(line: str = "") -> None:
        print(line, flush=True)

    try:
        bag = read_input_bag(args.bag)
        model = load_model(args.model)
        expected = replay_offline(bag, model)  # what the node must publish, computed offline
        inputs, _ = input_messages(bag)
    except BagError as exc:
        raise CLIError(str(exc)) from None
    if not inputs:
        raise CLIError(f"{args.bag}: no messages on the node's input topics")

    say(
        f"wbt demo: ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}, "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}"
    )
    say(
        f"starting wbt-node: model {args.model} (fingerprint {expected.model_fingerprint[:12]}), "
        "objective wellbeing, yield_cost 0"
    )
    node = NodeProcess(args.model)
    live_rows: list[tuple] = []
    try:
        try:
            say("node " + node.wait_ready(args.timeout))
        except NodeStartError as exc:
            raise CLIError(str(exc)) from None
        with ros_session("wbt_demo") as session:
            watcher = OutputWatcher(session)
            publisher = InputPublisher(session, inputs)
            barrier = NodeBarrier(session)
            if not (watcher.wait_connected(args.timeout) and barrier.ready(args.timeout)):
                raise CLIError(f"could not connect to the node's topics within {args.timeout:g} s")
            publisher.wait_for_subscribers(args.timeout)
            session.spin_until(lambda: bool(watcher.outputs.recommended_action), 5.0)  # the latched one
            reset_node(session, None, args.timeout)  # republishes the prior outputs to us
            o = watcher.outputs
            if not watcher.wait_counts(1, 1, args.timeout, 1):
                raise CLIError("the node did not publish its prior after ~/reset")

            def node_row(index, time_s, label, note=""):
                s, eu, action = o.summary[-1], o.expected_utility[-1], o.recommended_action[-1]
                values = (
                    s["mean_w"],
                    s["sd_w"],
                    s["mean_t"],
                    s["sd_t"],
                    s["mean_wO"],
                    s["sd_wO"],
                    s["p_intention_yield"],
                    float(eu[0]),
                    float(eu[1]),
                    ("unyield", "yield")[action],
                )
                live_rows.append(values)
                say(
                    format_row(
                        index, time_s, label, values[0:6:2], values[1:6:2], values[6], values[7:9], values[9], note
                    )
                )

            duration = (inputs[-1].message.log_time - inputs[0].message.log_time) / 1e9 / args.rate
            say(f"replaying {shown_bag}: {len(inputs)} messages over {duration:.1f} s; what the node publishes:\n")
            say(HEADER)
            say("-" * len(HEADER))
            node_row(0, None, "(prior, after ~/reset)")

            def on_row(row, item):
                if row.status == "rejected":
                    note = f"rejected by the node: {row.reason}"
                elif not (row.belief_changed or row.recommendation_due):
                    note = "node publishes nothing for this"
                else:
                    note = ""
                node_row(row.index, row.time_s, row.event, note)

            publish_lockstep(
                session,
                publisher,
                watcher,
                barrier,
                inputs,
                expected.rows,
                rate=args.rate,
                timeout_s=args.timeout,
                on_row=on_row,
            )
    except (LiveReplayError, RosSessionError) as exc:
        raise CLIError(str(exc)) from None
    finally:
        status = node.stop()
        node.cleanup()
    offline = [
        (
            r.mean_w,
            r.sd_w,
            r.mean_t,
            r.sd_t,
            r.mean_wO,
            r.sd_wO,
            r.p_intention_yield,
            r.eu_unyield,
            r.eu_yield,
            r.recommendation,
        )
        for r in expected.rows
    ]
    same = sum(a == b for a, b in zip(live_rows, offline))
    say("")
    if same != len(offline) or len(live_rows) != len(offline):
        print(
            f"wbt demo: error: the node's outputs differ from the offline replay in {len(offline) - same} of "
            f"{len(offline)} rows",
            file=sys.stderr,
        )
        return 1
    say(
        f"node stopped (exit status {status}). Its outputs equal the offline replay "
        f"(`wbt replay {shown_bag}`) in all {len(offline)} rows, bit for bit."
    )
    return 0
