"""Every input accounted for over real rclpy (issue 28 item 6): a burst far beyond what the node
takes in time is partly lost by the middleware, and the node's counters still add up to what
was sent: ``accepted + rejected + duplicates + inputs_dropped_by_middleware``.  The node runs
in its own process: in one process Fast DDS delivers intra-process, where a keep-all reader
beyond its resource limit loses samples without a ``message_lost`` event (measured: 6,488 of
20,000 in no counter), so an in-process node is not exact.  The overload
figures (three producers, 20,000 msg/s) are benchmarks/node_overload_accounting.py's."""

from __future__ import annotations

import time

import pytest

pytest.importorskip("wbt_msgs.msg", reason="wbt_msgs is not built here (python3 bootstrap.py setup builds it)")

from msg_adapters import typed  # noqa: E402
from node_launch import int_value, launch, model_files, ros  # noqa: E402,F401
from ros_fixtures import unique_namespace  # noqa: E402
from wbt_ros.engine.events import RobotAction  # noqa: E402
from wbt_ros.timeline import StampedEvent  # noqa: E402

BURST = 20_000


def _accounted(diag: dict) -> int:
    values = diag["values"]
    dropped = values.get("inputs_dropped_by_middleware", "0")
    return (
        int_value(diag, "inputs_accepted")
        + int_value(diag, "inputs_rejected")
        + int(values["duplicates_dropped"])
        + (int(dropped) if str(dropped).isdigit() else 0)
    )


def test_a_burst_beyond_the_node_is_accounted_for_message_by_message(model_files, launch):
    path, _ = model_files[0]
    node, probe = launch(unique_namespace("dr"), model_file=path, reorder_window_s=0.1, diagnostics_period_s=0.2)
    try:
        t = time.time_ns()
        messages = [
            typed.interaction_event_msg(StampedEvent(t + k * 1000, RobotAction(k % 2), f"t{k}", producer="p"))
            for k in range(BURST)
        ]
        for m in messages:  # back to back: far faster than the node takes them
            probe.pub.publish(m)
        diag = probe.diagnostics_where(lambda d: _accounted(d) == BURST, timeout=120.0)
        last = probe.diags[-1]["values"] if probe.diags else None
        assert diag, f"sent {BURST}, accounted {_accounted(probe.diags[-1]) if probe.diags else 0}: {last}"
        assert diag["values"].get("inputs_dropped_by_middleware") not in (None, "not reported by this RMW")
    finally:
        probe.close()


def test_a_timer_the_executor_holds_back_is_run_from_the_input_path_once(ros):
    """The EventsExecutor's FIFO holds timer events behind a flood's subscription events (the
    node's /diagnostics stopped for tens of seconds at 20,000 msg/s): ``OverdueTimers`` runs a
    timer overdue by half its period, once, and leaves a timer that is on time alone.  The node
    is not spun here, so its timers are held back for as long as the test waits."""
    import rclpy

    from wbt_ros.node.overdue_timers import OverdueTimers

    node = rclpy.create_node(f"overdue_{unique_namespace('ot').strip('/')}", context=ros.context)
    try:
        calls = {"late": 0, "on_time": 0}
        node.create_timer(0.1, lambda: calls.__setitem__("late", calls["late"] + 1))
        overdue = OverdueTimers(node)
        time.sleep(0.5)  # 0.4 s overdue: beyond both bounds (half of 0.1 s; 0.2 s)
        node.create_timer(10.0, lambda: calls.__setitem__("on_time", calls["on_time"] + 1))
        overdue.run()
        assert calls == {"late": 1, "on_time": 0} and overdue.runs == 1
        overdue.run()  # marked called: its next period starts now, so not overdue again yet
        assert calls == {"late": 1, "on_time": 0} and overdue.runs == 1
    finally:
        node.destroy_node()
