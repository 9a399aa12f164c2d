"""``wbt replay``: a bag through the engine offline, or published live to a running node."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import CLIError
from .common import add_decision_arguments, add_model_argument

#: ``wbt replay --live``: the node rejected at least one replayed message (2 is a usage error)
EXIT_REJECTED = 1
#: ``ros2 bag play --clock`` without a value: 40 Hz (wbt_ros.bags.playback_clock, kept light here)
DEFAULT_CLOCK_HZ = 40.0

HELP = "replay a bag: offline through the engine (default) or --live onto the node's topics"
DESCRIPTION = (
    HELP
    + """.

Offline (no ROS graph): the bag's input messages in log-time order through the same engine and
message adapters the node uses; one row per message with the belief (means +- sd of w, t, wO on
[0, 1]), P(intention = yield), EU(unyield), EU(yield) and the recommendation.  Messages the
node would reject (bad values, protocol errors) are shown as rejected and replay continues.

  wbt replay bag_replays/demo
  wbt replay field_run --objective tradeoff --yield-cost 0.1 --out field_run.csv
  wbt replay bag_replays/demo/demo_0.mcap          # a bare MCAP file works too
  wbt replay bag_replays/demo --live --rate 2 --namespace scooter1
  wbt replay bag_replays/demo --live --min-subscribers 2   # node + a `wbt record` beside it
  wbt replay bag_replays/typed_trips --live --clock        # recorded stamps + /clock, as
                                                           # `ros2 bag play --clock`; the node
                                                           # runs with use_sim_time:=true
  wbt replay bag_replays/trip_mixed --plot trip.png        # the trip as a figure (+ trip.csv)
"""
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.add_argument("bag", help="rosbag2 bag folder (metadata.yaml + MCAP) or an MCAP file ('ros2' profile)")
    add_model_argument(p)
    add_decision_arguments(p)
    p.add_argument(
        "--report-sd",
        type=float,
        default=None,
        metavar="BINS",
        help="self-report likelihood sd in bins (default 0.5, as the node)",
    )
    p.add_argument(
        "--namespace",
        default=None,
        metavar="NS",
        help="offline: which namespace's inputs to replay (needed when the bag has several); "
        "--live: publish under /NS instead of the bag's namespace",
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="FILE",
        help="also write the rows to FILE.csv or FILE.json (atomic; refuses an existing file unless --force)",
    )
    p.add_argument(
        "--plot",
        default=None,
        metavar="F.png",
        help="offline: also draw the trip (means +- sd of w, t, wO per message, the events and "
        "stated intentions, each recommendation with its expected-utility gap) to F.png, its "
        "numbers to F.csv (needs the 'fit' extra for matplotlib)",
    )
    p.add_argument("--force", action="store_true", help="overwrite --out and --plot")
    p.add_argument("--quiet", action="store_true", help="offline: do not print the table")
    _add_live_arguments(p)


def _add_live_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``--live`` (publishing to a running node)."""
    p.add_argument("--live", action="store_true", help="publish the input messages to the ROS graph instead")
    p.add_argument(
        "--rate",
        type=float,
        default=1.0,
        metavar="R",
        help="--live: speed factor on the recorded timing (default 1; 2 = twice as fast; without --clock "
        "typed stamps are re-stamped onto the replay's clock, so they stay as fresh as recorded)",
    )
    p.add_argument(
        "--wait",
        type=float,
        default=10.0,
        metavar="S",
        help="--live: seconds to wait for the node's subscriptions before publishing (default 10)",
    )
    p.add_argument(
        "--clock",
        type=float,
        nargs="?",
        const=DEFAULT_CLOCK_HZ,
        default=None,
        metavar="HZ",
        help="--live: keep the recorded stamps and publish the bag's time on /clock at HZ "
        f"(default {DEFAULT_CLOCK_HZ:g}) and before each message, as ros2 bag play --clock; "
        "the node must run with use_sim_time:=true",
    )
    p.add_argument(
        "--min-subscribers",
        type=int,
        default=1,
        metavar="N",
        help="--live: wait until every input topic has N subscribers (default 1, the node; "
        "2 = the node and a recorder, so that the recording misses nothing)",
    )


def run(args) -> int:
    if args.live and args.plot:
        raise CLIError("--plot draws the offline replay; it cannot be combined with --live")
    if args.clock is not None and not args.live:
        raise CLIError("--clock publishes /clock while replaying live; it needs --live")
    if args.plot and not args.plot.lower().endswith(".png"):
        raise CLIError(f"--plot {args.plot}: must end in .png")
    # imported on use: keeps numpy, mcap ('bags' extra) out of `wbt --help`
    from ..bags.mcap_io import BagError
    from ..bags.replay import read_input_bag

    try:
        bag = read_input_bag(args.bag)
    except BagError as exc:
        raise CLIError(str(exc)) from None
    if args.live:
        return _run_live(args, bag)

    return _run_offline(args, bag)


def _run_offline(args, bag) -> int:
    # imported on use: keeps numpy, mcap ('bags' extra) out of `wbt --help`
    from ..bags.mcap_io import BagError
    from ..bags.replay import replay_offline
    from ..model import load_model

    model = load_model(args.model)
    if args.out and not args.out.lower().endswith((".csv", ".json")):
        raise CLIError(f"--out {args.out}: must end in .csv or .json")
    if args.plot:  # refuse existing figure files, and say a missing 'fit' extra, before replaying
        from ..figure_files import check_outputs, pyplot

        png, csv_path = check_outputs(args.plot, args.force)
        pyplot()
        if args.out and Path(args.out).resolve() == csv_path.resolve():
            raise CLIError(f"--out {args.out} is the CSV that --plot {args.plot} writes; choose another name")
    try:
        result = replay_offline(bag, model, args.objective, args.yield_cost, args.report_sd, args.namespace)
    except BagError as exc:
        raise CLIError(str(exc)) from None
    except ValueError as exc:  # decision settings
        raise CLIError(str(exc)) from None
    _write_outputs(args, result)
    return 0


def _write_outputs(args, result) -> None:
    """The table (unless --quiet), the notes, --out and --plot of an offline replay."""
    # imported on use: keeps numpy out of `wbt --help`
    from ..bags.replay_table import table, write_result

    for warning in result.warnings:
        print(f"wbt replay: warning: {warning}", file=sys.stderr)
    if not args.quiet:
        print(
            f"bag: {args.bag}  ({len(result.rows) - 1} input messages)\nmodel: {args.model} "
            f"(fingerprint {result.model_fingerprint[:12]})\nobjective: {result.objective}  "
            f"yield_cost: {result.yield_cost:g}  report sd: {result.report_sd_bins:g} bins\n"
        )
        sys.stdout.write(table(result))
    if result.rejected:
        print(
            f"wbt replay: note: {len(result.rejected)} message(s) rejected, as the node would (see the status column)",
            file=sys.stderr,
        )
    if args.out:
        write_result(result, args.out, force=args.force)
        print(f"wrote {args.out}", file=sys.stderr)
    if args.plot:
        # imported on use: matplotlib ('fit' extra) only when a figure is drawn
        from ..bags.trip_figure import plot_trip

        for path in plot_trip(result, args.plot, force=args.force):
            print(f"wrote {path}", file=sys.stderr)


def _run_live(args, bag) -> int:
    # imported on use: keeps numpy, rclpy ('ros' extra), mcap ('bags' extra) out of `wbt --help`
    from ..bags.live import LiveReplayError, publish_bag
    from ..bags.mcap_io import BagError
    from ..bags.rejection_watch import summary_lines

    if not args.rate > 0:
        raise CLIError(f"--rate must be > 0, got {args.rate}")
    if args.min_subscribers < 1:
        raise CLIError(f"--min-subscribers must be >= 1, got {args.min_subscribers}")
    try:
        result = publish_bag(
            bag,
            rate=args.rate,
            namespace=args.namespace,
            wait_s=args.wait,
            log=lambda line: print(line, file=sys.stderr),
            min_subscribers=args.min_subscribers,
            clock_hz=args.clock,
        )
    except (BagError, LiveReplayError) as exc:
        raise CLIError(str(exc)) from None
    print(f"published {result.sent} message(s) from {args.bag}", file=sys.stderr)
    for line in summary_lines(result.rejections, result.sent):
        print(line, file=sys.stderr)
    return EXIT_REJECTED if result.rejections.count else 0
