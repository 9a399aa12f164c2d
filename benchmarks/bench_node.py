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

    python benchmarks/bench_node.py --scene multi-producer --interfaces typed --state-file --cpu-hog 1
    python benchmarks/bench_node.py --scene multi-producer --interfaces typed --against ../main --rounds 2

Also in that scene: ``--state-file`` (a fresh state file per run, really passed to the node:
the run stops unless the node's ``get_parameters`` service and its /diagnostics "checkpoint"
value say so), ``--cpu-hog N`` (N busy-loop processes for the whole run, killed at the end),
``--interfaces`` (typed, std or both), ``--against DIR`` (DIR's node, i.e. its ``wbt_ros``
first on the path, run alternately with this checkout's, ``--rounds`` times each), ``--variant
batch_period_s:=0`` (this checkout's node with those parameters, one more alternate each;
repeatable: a parameter sweep inside one invocation, e.g. ``--variant batch_period_s:=0
--variant batch_period_s:=0.01``).  Each run
prints valid events lost (rejected + never processed), the events the producer processes
themselves published more than the reorder window after their stamp (starved of CPU: the node
rightly rejects those as too old; each producer counts its own), decisions without a
recommendation, the node process's CPU time per message sent (/proc/<pid>/stat, user + system),
stamp-to-recommendation p50/p99, the storage the node's /diagnostics say it writes (snapshot
+ journal, single-file checkpoint or none) and the load average before and after; then all
runs side by side in one table, and with ``--against`` or ``--variant`` each round's ratio of
this checkout's node CPU (and callback CPU) per input to the other node's of the same round,
their median and a verdict: a tie unless every round points the same way (a lone figure moves by
about ±30 % with what else runs on the host).  The node's own callback time is measured inside its process
by the harness ``timed_node.py`` (the node as ``wbt-node``, its executor callbacks wrapped with a
timer): p50/p99 per callback (typed input, wake-up batch, tick) and their total per input,
beside the CPU per input (which also holds the executor, DDS and the journal's thread; the
harness's own dump thread is printed and not counted).
``--floor`` adds, in each round, an empty raw subscriber on the same producers, spun as the node
spins (``bench_receive_floor.py``'s ``raw_until``) and prints each node's CPU per input over that round's
floor: rclpy's cost of receiving alone, which moves with the host as the node's figure does.
``--layers`` prints the layers inside the node's callbacks, its CPU per thread, and its CPU per
input less the timeline's ``insert_batch`` (what the node would cost with an engine that took
no time).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from node_setup import model_file, node_command, private_ros_environment


def _add_multi_producer_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``--scene multi-producer`` (node_multi_producer.py)."""
    parser.add_argument("--mp-rate", type=float, default=1000.0, help="multi-producer: messages/s combined")
    parser.add_argument("--jitter-ms", type=float, default=50.0, help="multi-producer: max delay after the stamp")
    parser.add_argument("--cpu-hog", type=int, default=0, metavar="N", help="multi-producer: N busy-loop processes")
    parser.add_argument(
        "--interfaces",
        choices=("typed", "std", "both"),
        default="both",
        help="multi-producer: typed interaction/events, the std_msgs topics, or both (default)",
    )
    parser.add_argument("--against", metavar="DIR", help="multi-producer: also run DIR's node, alternately")
    parser.add_argument("--rounds", type=int, default=1, help="multi-producer: runs of each node (default 1)")
    parser.add_argument(
        "--variant",
        action="append",
        default=[],
        metavar="NAME:=VALUE[,NAME:=VALUE]",
        help="multi-producer: also run this checkout's node with these parameters, alternately (repeatable)",
    )
    parser.add_argument(
        "--query-costs", default="", help="multi-producer: the node's query_costs (default empty: queries off)"
    )
    parser.add_argument(
        "--floor",
        action="store_true",
        help="multi-producer: also run an empty raw subscriber on the same producers each round "
        "(bench_receive_floor.py raw_until) and print each node's CPU per input over that floor",
    )
    parser.add_argument(
        "--layers",
        action="store_true",
        help="multi-producer: also time the layers inside the node's callbacks (timed_node.py LAYERS) and print them",
    )


def parse_args() -> argparse.Namespace:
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
    _add_multi_producer_arguments(parser)
    args = parser.parse_args()
    if args.scene == "multi-producer" and "--duration" not in sys.argv:
        args.duration = 60.0
    if args.quick:
        args.duration, args.rates = 3.0, "500,1000,2000"
    return args


def main() -> int:
    args = parse_args()
    if args.role:
        from node_roles import ROLES

        return ROLES[args.role](args)
    private_ros_environment()
    work = Path(tempfile.mkdtemp(prefix="bench_node_"))
    args.model_file = model_file(args.model, work)
    params = ["warn_throttle_s:=1.0"] + ([f"state_file:={work / 'belief.json'}"] if args.state_file else [])
    print(
        f"model: {args.model_file}; executor: {args.executor}; checkpoints: {'on' if args.state_file else 'off'}; "
        f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}",
        flush=True,
    )
    if args.scene == "multi-producer":
        from node_multi_producer import scene_multi_producer

        return scene_multi_producer(args, args.model_file, work)
    from node_rates import scene_rates

    return scene_rates(args, node_command(args.namespace, args.model_file, args.executor, *params), work)


if __name__ == "__main__":
    raise SystemExit(main())
