"""``wbt demo``: start the node on the shipped model, replay the demo bag into it, show its outputs."""

from __future__ import annotations

import argparse
import os
import random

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
    from .demo_live import demo

    return demo(args)
