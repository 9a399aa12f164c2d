"""``wbt node``: operate a running node (status, reset, parameters, lifecycle) without ros2cli."""

from __future__ import annotations

import argparse
import sys

from . import CLIError

HELP = "operate a running node: status, reset, parameters, lifecycle transitions (no ros2cli needed)"
DESCRIPTION = (
    HELP
    + """.

The node is /NAMESPACE/NAME (--namespace, --name wbt_decision_support) or --node /ns/name.

  wbt node status --namespace scooter1                 # its /diagnostics status
  wbt node reset --namespace scooter1                  # ros2 service call .../reset std_srvs/srv/Trigger
  wbt node param list --namespace scooter1             # ros2 param list
  wbt node param get objective --namespace scooter1    # ros2 param get
  wbt node param describe yield_cost --namespace scooter1
  wbt node param set objective tradeoff --namespace scooter1
  wbt node lifecycle get --namespace scooter1          # ros2 lifecycle get (wbt-lifecycle-node)
  wbt node lifecycle configure --namespace scooter1    # ... activate, deactivate, cleanup, shutdown

Exit status: 0 done (status: level OK); 1 the node or service did not answer within
--timeout; 2 usage error (also a value that cannot be the parameter's type, e.g.
`param set reorder_window_s abc`); 3 the node answered no (value refused, transition failed,
reset refused, reset of a managed node not configured) or its status is WARN/ERROR.
"""
)

EXIT_UNREACHABLE, EXIT_REFUSED = 1, 3
TRANSITIONS = ("configure", "activate", "deactivate", "cleanup", "shutdown")


def _addressing() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--namespace", "-n", default="", metavar="NS", help="the node's namespace (e.g. scooter1)")
    common.add_argument("--name", default=None, metavar="NAME", help="node name (default wbt_decision_support)")
    common.add_argument("--node", default=None, metavar="/NS/NAME", help="fully qualified node name instead")
    common.add_argument(
        "--timeout", type=float, default=5.0, metavar="S", help="seconds to wait for the node (default 5)"
    )
    return common


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    common = _addressing()
    sub = p.add_subparsers(dest="node_command", metavar="WHAT", required=True)
    s = sub.add_parser("status", parents=[common], help="the node's /diagnostics status")
    s.add_argument("--json", action="store_true", help="print the status as JSON")
    sub.add_parser("reset", parents=[common], help="call ~/reset: belief back to the model's prior")
    param = sub.add_parser("param", help="list, get, describe or set parameters")
    psub = param.add_subparsers(dest="param_command", metavar="ACTION", required=True)
    psub.add_parser("list", parents=[common], help="names of the node's parameters")
    for action, text in (("get", "current values"), ("describe", "descriptions, ranges, read-only")):
        a = psub.add_parser(action, parents=[common], help=text)
        a.add_argument("names", nargs="+", metavar="NAME")
    a = psub.add_parser("set", parents=[common], help="set one parameter (the node validates it)")
    a.add_argument("param_name", metavar="NAME")
    a.add_argument("value", metavar="VALUE")
    life = sub.add_parser(
        "lifecycle", parents=[common], help="lifecycle state or transition (the managed node, wbt-lifecycle-node)"
    )
    life.add_argument("transition", choices=("get",) + TRANSITIONS, metavar="get|" + "|".join(TRANSITIONS))


def run(args) -> int:
    # imported on use: keeps numpy, rclpy ('ros' extra), json (~2 ms each) out of `wbt --help`
    import json

    from ..contract import NODE_NAME
    from ..node.remote import BadValue, Refused, RemoteNode, Unreachable, node_name
    from ..ros_session import RosSessionError, ros_session

    if not args.timeout > 0:
        raise CLIError(f"--timeout must be > 0, got {args.timeout}")
    fqn = node_name(args.namespace, args.name or NODE_NAME, args.node)
    prog = "wbt node"
    try:
        with ros_session("wbt_node_cli") as session:
            remote = RemoteNode(session, fqn, args.timeout)
            return _do(args, remote, fqn, json)
    except Unreachable as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_UNREACHABLE
    except Refused as exc:
        print(f"{prog}: refused: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    except BadValue as exc:  # the value cannot be the parameter's type: a usage error
        raise CLIError(f"{args.param_name}: {exc}") from None
    except RosSessionError as exc:
        raise CLIError(str(exc)) from None


def _do(args, remote, fqn: str, json) -> int:
    what = args.node_command
    if what == "status":
        status = remote.status()
        if args.json:
            print(json.dumps(status, indent=1))
        else:
            print(f"{fqn}: {status['level']}: {status['message']}")
            width = max((len(k) for k in status["values"]), default=0)
            for key, value in status["values"].items():
                print(f"  {key:<{width}}  {value}")
        return 0 if status["level"] == "OK" else EXIT_REFUSED
    if what == "reset":
        print(remote.reset())
        return 0
    if what == "lifecycle":
        if args.transition == "get":
            print(remote.lifecycle_state())
            return 0
        print(f"{args.transition}: now {remote.transition(args.transition)}")
        return 0
    action = args.param_command
    if action == "list":
        print("\n".join(remote.list_parameters()))
    elif action == "get":
        for name, value in remote.get_parameters(args.names).items():
            print(f"{name}: {value!r}" if isinstance(value, str) else f"{name}: {value}")
    elif action == "describe":
        for d in remote.describe_parameters(args.names):
            print(_describe(d))
    else:
        value = remote.set_parameter(args.param_name, args.value)
        print(
            f"{args.param_name}: set to {value!r}" if isinstance(value, str) else f"{args.param_name}: set to {value}"
        )
    return 0


def _describe(d) -> str:
    types = {
        1: "bool",
        2: "integer",
        3: "double",
        4: "string",
        5: "byte array",
        6: "bool array",
        7: "integer array",
        8: "double array",
        9: "string array",
    }
    lines = [f"{d.name} ({types.get(d.type, 'not set')}){' read-only' if d.read_only else ''}", f"  {d.description}"]
    if d.additional_constraints:
        lines.append(f"  constraints: {d.additional_constraints}")
    for r in d.floating_point_range:
        lines.append(f"  range: [{r.from_value:g}, {r.to_value:g}]")
    for r in d.integer_range:
        lines.append(f"  range: [{r.from_value}, {r.to_value}]")
    return "\n".join(lines)
