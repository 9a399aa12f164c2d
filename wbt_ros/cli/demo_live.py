"""The live part of ``wbt demo``: the node, the demo bag published into it, its answers printed
and compared with the offline replay.  Imported by :mod:`.demo_cmd` on use only (it imports
numpy, rclpy -- the 'ros' extra -- and mcap -- the 'bags' extra)."""

from __future__ import annotations

import os
import sys

from ..bags.live import InputPublisher, LiveReplayError, NodeBarrier, publish_lockstep, reset_node
from ..bags.mcap_io import BagError
from ..bags.node_outputs import OutputWatcher
from ..bags.node_process import NodeProcess, NodeStartError
from ..bags.replay import ReplayResult, input_messages, read_input_bag, replay_offline
from ..bags.replay_table import HEADER, format_row
from ..model import load_model
from ..ros_session import RosSession, RosSessionError, ros_session
from . import CLIError


def say(line: str = "") -> None:
    print(line, flush=True)


def demo(args) -> int:
    """Replay ``args.bag`` into a fresh node; 0 when its outputs equal the offline replay."""
    shown_bag = os.path.relpath(args.bag) if not os.path.relpath(args.bag).startswith("..") else args.bag
    expected, inputs = _expected(args)
    say(
        f"wbt demo: ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}, "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}"
    )
    say(
        f"starting wbt-node: model {args.model} (fingerprint {expected.model_fingerprint[:12]}), "
        "objective wellbeing, yield_cost 0"
    )
    node = NodeProcess(args.model)
    table = LiveTable()
    try:
        try:
            say("node " + node.wait_ready(args.timeout))
        except NodeStartError as exc:
            raise CLIError(str(exc)) from None
        with ros_session("wbt_demo") as session:
            _drive(session, table, args, inputs, expected, shown_bag)
    except (LiveReplayError, RosSessionError) as exc:
        raise CLIError(str(exc)) from None
    finally:
        status = node.stop()
        node.cleanup()
    return _compare(table.rows, expected, status, shown_bag)


def _expected(args) -> tuple[ReplayResult, list]:
    """The offline replay of the bag (what the node must publish) and its input messages."""
    try:
        bag = read_input_bag(args.bag)
        expected = replay_offline(bag, load_model(args.model))
        inputs, _ = input_messages(bag)
    except BagError as exc:
        raise CLIError(str(exc)) from None
    if not inputs:
        raise CLIError(f"{args.bag}: no messages on the node's input topics")
    return expected, inputs


class LiveTable:
    """Prints one row per node answer (from the latest outputs) and keeps its values."""

    def __init__(self) -> None:
        self.rows: list[tuple] = []
        self.watcher: OutputWatcher | None = None

    def node_row(self, index, time_s, label, note="") -> None:
        assert self.watcher is not None
        o = self.watcher.outputs
        s, eu, action = o.summary[-1], o.expected_utility[-1], o.recommended_action[-1]
        means = (s["mean_w"], s["mean_t"], s["mean_wO"])
        sds = (s["sd_w"], s["sd_t"], s["sd_wO"])
        eus, recommendation = (float(eu[0]), float(eu[1])), ("unyield", "yield")[action]
        # the order of the offline replay's rows (see _compare)
        self.rows.append(
            (means[0], sds[0], means[1], sds[1], means[2], sds[2], s["p_intention_yield"], *eus, recommendation)
        )
        say(format_row(index, time_s, label, means, sds, s["p_intention_yield"], eus, recommendation, note))

    def on_row(self, row, item) -> None:
        if row.status == "rejected":
            note = f"rejected by the node: {row.reason}"
        elif not (row.belief_changed or row.recommendation_due):
            note = "node publishes nothing for this"
        else:
            note = ""
        self.node_row(row.index, row.time_s, row.event, note)


def _drive(session: RosSession, table: LiveTable, args, inputs: list, expected: ReplayResult, shown_bag: str) -> None:
    """Connect, reset the node (it republishes its prior), then publish in lockstep, printing."""
    watcher = OutputWatcher(session)
    publisher = InputPublisher(session, inputs)
    barrier = NodeBarrier(session)
    if not (watcher.wait_connected(args.timeout) and barrier.ready(args.timeout)):
        raise CLIError(f"could not connect to the node's topics within {args.timeout:g} s")
    publisher.wait_for_subscribers(args.timeout)
    session.spin_until(lambda: bool(watcher.outputs.recommended_action), 5.0)  # the latched one
    reset_node(session, None, args.timeout)  # republishes the prior outputs to us
    if not watcher.wait_counts(1, 1, args.timeout, 1):
        raise CLIError("the node did not publish its prior after ~/reset")
    table.watcher = watcher
    duration = (inputs[-1].message.log_time - inputs[0].message.log_time) / 1e9 / args.rate
    say(f"replaying {shown_bag}: {len(inputs)} messages over {duration:.1f} s; what the node publishes:\n")
    say(HEADER)
    say("-" * len(HEADER))
    table.node_row(0, None, "(prior, after ~/reset)")
    publish_lockstep(
        session,
        publisher,
        watcher,
        barrier,
        inputs,
        expected.rows,
        rate=args.rate,
        timeout_s=args.timeout,
        on_row=table.on_row,
    )


def _compare(live_rows: list[tuple], expected: ReplayResult, status, shown_bag: str) -> int:
    """0 if the node's rows equal the offline replay's bit for bit, else 1 (with one line)."""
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
