"""A minimal lifecycle manager: the start-up sequence of nav2's ``lifecycle_manager`` with
``autostart: true`` and ``bond_timeout: 0.0``, for nodes that offer no bond (wbt-lifecycle-node).

    python tests/lifecycle_manager.py /scooter1/wbt_decision_support [more nodes] [--timeout S]

As nav2_lifecycle_manager's ``startup()`` does: every node is configured first (in the given
order), then every node is activated; each transition is requested on ``<node>/change_state``
and confirmed on ``<node>/get_state``; the first failure stops the sequence (exit 1, one line).
No bond is created (nav2 skips it when ``bond_timeout`` is 0.0).  nav2 has no pip wheels; this
script stands in for it in tests/test_launch_file.py.
"""

from __future__ import annotations

import argparse
import sys

import rclpy
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState

#: (transition, the state it must end in), in nav2's start-up order
STARTUP = (
    (Transition.TRANSITION_CONFIGURE, State.PRIMARY_STATE_INACTIVE),
    (Transition.TRANSITION_ACTIVATE, State.PRIMARY_STATE_ACTIVE),
)


def _call(node, client, request, timeout: float):
    if not client.wait_for_service(timeout_sec=timeout):
        raise RuntimeError(f"{client.srv_name} not available within {timeout} s")
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    if not future.done() or future.result() is None:
        raise RuntimeError(f"{client.srv_name} did not answer within {timeout} s")
    return future.result()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("nodes", nargs="+", metavar="/NS/NODE")
    parser.add_argument("--timeout", type=float, default=30.0, metavar="S", help="per service call (default 30)")
    args = parser.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node("minimal_lifecycle_manager")
    try:
        clients = {
            name: (
                node.create_client(ChangeState, f"{name}/change_state"),
                node.create_client(GetState, f"{name}/get_state"),
            )
            for name in args.nodes
        }
        for transition, goal in STARTUP:
            for name, (change, get) in clients.items():
                request = ChangeState.Request()
                request.transition.id = transition
                if not _call(node, change, request, args.timeout).success:
                    raise RuntimeError(f"{name}: transition {transition} failed")
                state = _call(node, get, GetState.Request(), args.timeout).current_state
                if state.id != goal:
                    raise RuntimeError(f"{name}: in state {state.label!r} after transition {transition}")
                print(f"{name}: {state.label}", flush=True)
    except RuntimeError as exc:
        print(f"lifecycle_manager: {exc}", file=sys.stderr)
        return 1
    finally:
        node.destroy_node()
        rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
