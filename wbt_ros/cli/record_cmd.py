"""``wbt record``: capture the node's input topics (optionally its outputs) into a rosbag2 bag."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import CLIError

HELP = "record the node's input topics (and optionally its outputs) into a rosbag2 bag (MCAP)"
DESCRIPTION = (
    HELP
    + """.

Subscribes to interaction/{contributor,robot_action,rider_intention,scooter_action,rider_report}
and, when the wbt_msgs interfaces are built, interaction/events (with --outputs also
wellbeing_trust/*, their typed counterparts and /diagnostics) and writes every message with its
receive time, the way `ros2 bag record -s mcap` would: a rosbag2 bag folder NAME/ holding
NAME_0.mcap and metadata.yaml (`ros2 bag info NAME`, `ros2 bag play NAME`), or a single MCAP
file if NAME ends in .mcap.  Stops on Ctrl-C, SIGTERM or after --duration; the bag appears
only when it is complete (temporary + rename) and an existing one is never overwritten.
Replay it offline with `wbt replay NAME`.

  wbt record --out field_run
  wbt record --out scooter1_run --namespace scooter1 --outputs --duration 600
  wbt record --out field_run.mcap          # one MCAP file instead of a folder
"""
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.add_argument(
        "--out",
        required=True,
        metavar="NAME",
        help="bag folder to write, or NAME.mcap for one MCAP file (must not exist)",
    )
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
    p.add_argument("--outputs", action="store_true", help="also record the node's outputs and /diagnostics")
    p.add_argument("--namespace", default="", metavar="NS", help="the node's namespace (e.g. scooter1)")


def run(args) -> int:
    out = Path(args.out)
    if not out.name or out.name in (".", ".."):
        raise CLIError(f"--out {args.out}: give the name of the bag folder to create")
    if not out.parent.is_dir():
        raise CLIError(f"--out {args.out}: directory {out.parent} does not exist")
    if out.exists():
        raise CLIError(f"{out} exists; refusing to overwrite it")
    if args.duration is not None and not args.duration > 0:
        raise CLIError(f"--duration must be > 0, got {args.duration}")

    # imported on use: keeps numpy, rclpy ('ros' extra), mcap ('bags' extra) out of `wbt --help`
    from ..bags.mcap_io import BagError
    from ..bags.recorder import record
    from ..ros_session import RosSessionError

    def log(line: str) -> None:
        print(f"wbt record: {line}", file=sys.stderr, flush=True)

    ns = "/" + args.namespace.strip("/") if args.namespace.strip("/") else ""
    try:
        result = record(out, ns, args.outputs, args.duration, log)
    except (BagError, RosSessionError) as exc:
        raise CLIError(str(exc)) from None
    except FileExistsError:
        raise
    except OSError as exc:  # disk full, directory removed while recording, ...
        raise CLIError(f"writing {out}: {exc.strerror or exc} (nothing was written under that name)") from None
    log(
        f"stopped ({result.stopped_by}); wrote {result.message_count} message(s) over {result.duration_s:.1f} s "
        f"to {result.path}"
    )
    return 0
