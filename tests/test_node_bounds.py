"""Issue 17's node cases over real rclpy: stamps ahead of the clock, invalid times, 1 MB
identities, ``~/reset`` of stamped state, throttled eviction and trip lines, counters that
never go negative after a restart, a checkpoint stamped ahead, and ``use_sim_time`` without
``/clock``.  Expected beliefs come from the engine alone (a local Timeline), never the node."""

from __future__ import annotations

import json
import signal
import time
import uuid

import pytest

pytest.importorskip(
    "wbt_msgs.msg",
    reason="wbt_msgs is not built here (python3 bootstrap.py setup builds it when cmake, make and g++ are on PATH)",
)

import rclpy  # noqa: E402
from lifecycle_msgs.msg import Transition  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from wbt_msgs.msg import InteractionEvent  # noqa: E402

from msg_adapters import typed  # noqa: E402
from node_launch import TypedProbe, int_value, launch, model_files, ros  # noqa: E402,F401
from ros_fixtures import WAIT_S, engine_for, node_factory, node_test_params, probe_factory, unique_namespace, wait_until  # noqa: E402,F401
from test_node_lifecycle import managed  # noqa: E402,F401
from test_node_typed import assert_state_equals, reference, typed_node  # noqa: E402,F401
from wbt_ros import contract  # noqa: E402
from wbt_ros.engine import Contributor, RiderReport, RobotAction, ScooterAction  # noqa: E402
from wbt_ros.engine.checkpoint import write_checkpoint  # noqa: E402
from wbt_ros.engine.text_bounds import MAX_LINE_CHARS  # noqa: E402
from wbt_ros.timeline import StampedEvent, Timeline  # noqa: E402

S = 1_000_000_000
HOUR = 3600 * S


def raw_event(sec: int, nanosec: int = 0, **fields) -> InteractionEvent:
    msg = InteractionEvent(**{"kind": 2, "action": 1, "producer": "perception", **fields})
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    return msg


def test_a_report_stamped_an_hour_ahead_is_rejected_naming_its_lead_and_every_belief_matches_a_control(typed_node):
    node, probe, model = typed_node(sim=True, reorder_window_s=0.5)
    now = probe.clock.now_ns
    probe.send(StampedEvent(now + HOUR, RiderReport(1.0, 1.0), producer="hmi"))
    robots = [StampedEvent(now - (4 - k) * 1_000_000, RobotAction(k % 2), producer="perception") for k in range(4)]
    for se in robots:
        probe.send(se)
    diag = probe.diagnostics_where(
        lambda d: int_value(d, "inputs_rejected") == 1 and int_value(d, "interaction_events") == 4
    )
    assert diag, probe.diags[-1]["values"] if probe.diags else None
    assert "s after now, beyond max_future_s (0.5 s)" in diag["values"]["last_rejection"]
    assert int_value(diag, "inputs_too_new") == 1
    assert wait_until(lambda: probe.states and probe.states[-1]["events_applied"] == 4, WAIT_S)
    assert_state_equals(probe.states[-1], reference(model, robots))
    assert all(s["events_applied"] <= 4 for s in probe.states)
    assert all(r["stamp_ns"] <= now for r in probe.recs), "an output header is stamped ahead of the node's clock"


@pytest.mark.parametrize(
    "sec, nanosec, words",
    [
        (2**31 - 1, 0, "s after now, beyond max_future_s"),
        (1_800_000_000, 4_000_000_000, "header.stamp.nanosec 4000000000 is not in [0, 1e9)"),
        (-5, 0, "header.stamp.sec -5 is negative"),
        (0, 0, "header.stamp is zero"),
    ],
)
def test_invalid_and_far_future_times_are_rejected_with_a_reason_each(typed_node, sec, nanosec, words):
    node, probe, model = typed_node()
    probe.pub.publish(raw_event(sec, nanosec))
    diag = probe.diagnostics_where(lambda d: int_value(d, "inputs_rejected") == 1)
    assert diag and words in diag["values"]["last_rejection"], diag["values"] if diag else probe.diags[-1]
    assert int_value(diag, "interaction_events") == 0


@pytest.mark.parametrize("field", ["producer", "trip_id", "other_id"])
def test_a_1mb_identity_is_rejected_with_a_bounded_reason_and_every_diagnostics_value_stays_bounded(
    typed_node, tmp_path, field
):
    state = tmp_path / "belief.json"
    node, probe, model = typed_node(state_file=state)
    sec, nanosec = divmod(time.time_ns(), S)
    probe.pub.publish(raw_event(sec, nanosec, **{field: "x" * 1_000_000}))
    diag = probe.diagnostics_where(lambda d: int_value(d, "inputs_rejected") == 1)
    assert diag and f"{field} 'xxxx" in diag["values"]["last_rejection"]
    assert "(1000000 characters) is longer than 64 characters" in diag["values"]["last_rejection"]
    assert all(len(v) <= MAX_LINE_CHARS + 30 for v in diag["values"].values()) and len(diag["message"]) < 1100
    assert state.stat().st_size < 20_000


def test_reset_drops_an_event_stamped_ahead_before_it_comes_due(typed_node, probe_factory):
    node, probe, model = typed_node(sim=True, max_future_s=5.0)
    probe.send(StampedEvent(probe.clock.now_ns + 3 * S, RobotAction(1), producer="perception"))
    assert probe.diagnostics_where(lambda d: int_value(d, "inputs_scheduled") == 1)
    assert probe_factory(probe.namespace).reset().success
    assert probe.recs[-1]["stamp_ns"] == 0  # no event applied since the reset
    # past the dropped event's stamp, then an event of now: had the reset kept the first, it would
    # come due before this one and count as a second interaction event
    fresh = StampedEvent(probe.clock.advance(4.0), RobotAction(0), producer="perception")
    probe.send(fresh)
    diag = probe.diagnostics_where(lambda d: int_value(d, "interaction_events") >= 1)
    assert diag and int_value(diag, "interaction_events") == 1 and int_value(diag, "inputs_scheduled") == 0
    assert wait_until(lambda: probe.states and probe.states[-1]["events_applied"] == 1, WAIT_S)
    assert_state_equals(probe.states[-1], reference(model, [fresh]))


def test_evictions_and_trip_changes_are_logged_throttled(model_files, launch):
    ns = unique_namespace("te")
    node, probe = launch(ns, model_file=model_files[0][0], warn_throttle_s=60.0, reorder_window_s=10.0)
    try:
        for k in range(200):
            probe.send(StampedEvent(time.time_ns(), RobotAction(k % 2), agent_id=f"ped{k}", producer="perception"))
        for k in range(40):
            probe.send(StampedEvent(time.time_ns(), RobotAction(1), trip_id=f"trip{k}", producer="perception"))
        assert probe.diagnostics_where(
            lambda d: int_value(d, "inputs_accepted") + int_value(d, "inputs_rejected") == 240, 3 * WAIT_S
        ), node.log()
    finally:
        probe.close()
        node.stop(signal.SIGINT)
    log = node.log()
    assert 1 <= log.count("forgotten (max_other_agents") <= 2, log
    assert 1 <= log.count("started (trip") <= 2, log


def test_inputs_accepted_never_goes_negative_after_a_restart_with_a_held_event(model_files, launch, tmp_path):
    path, model = model_files[0]
    state = tmp_path / "belief.json"
    ns = unique_namespace("tn")
    first, probe = launch(ns, model_file=path, state_file=state, reorder_window_s=10.0, diagnostics_period_s=0.1)
    try:
        probe.send(StampedEvent(time.time_ns(), ScooterAction(1), producer="planner"))  # held: no open decision
        assert probe.diagnostics_where(lambda d: int_value(d, "inputs_held") == 1), first.log()
    finally:
        probe.close()
    first.kill9()
    second, probe = launch(ns, model_file=path, state_file=state, reorder_window_s=0.2, diagnostics_period_s=0.1)
    try:
        diag = probe.diagnostics_where(lambda d: int_value(d, "inputs_rejected") == 1)
        assert diag, second.log()
        assert int_value(diag, "inputs_accepted") == 0 and "no open decision" in diag["values"]["last_rejection"]
        assert all(int_value(d, "inputs_accepted") >= 0 for d in probe.diags)
    finally:
        probe.close()
        second.stop(signal.SIGINT)


def test_inputs_accepted_never_goes_negative_after_a_lifecycle_cleanup_with_a_checkpoint(managed, tmp_path):
    node, manager, probe, ns = managed(state_file=tmp_path / "belief.json", reorder_window_s=1.0)
    assert manager.transition(Transition.TRANSITION_CONFIGURE)
    assert manager.transition(Transition.TRANSITION_ACTIVATE)
    sec, nanosec = divmod(time.time_ns(), S)
    node.tracking.inputs.on_event(raw_event(sec, nanosec, kind=4, producer="planner"))  # a scooter action, held
    # queued; inserted by the wake-up task on the executor (input_path._arm_wake)
    assert wait_until(
        lambda: node.tracking.state.timeline.pending == 1 and node.tracking.state.counters.accepted == 1, WAIT_S
    )
    assert manager.transition(Transition.TRANSITION_DEACTIVATE)
    assert manager.transition(Transition.TRANSITION_CLEANUP)
    assert manager.transition(Transition.TRANSITION_CONFIGURE)
    assert manager.transition(Transition.TRANSITION_ACTIVATE)
    assert wait_until(lambda: node.tracking.state.counters.rejected == 1, WAIT_S)
    assert node.tracking.state.counters.accepted == 0


def test_a_checkpoint_stamped_an_hour_ahead_is_quarantined_with_the_reason(model_files, launch, tmp_path):
    path, model = model_files[0]
    state = tmp_path / "belief.json"
    tl = Timeline(engine_for(model), 10.0)
    now = time.time_ns()
    tl.insert(StampedEvent(now, Contributor("scooter"), producer="planner"), now)
    doc = json.loads(json.dumps(tl.state_dict()))
    doc["timeline"]["history"][0]["stamp_ns"] = doc["timeline"]["latest_stamp_ns"] = now + HOUR
    doc["timeline"]["fold"]["open_ns"] = None
    write_checkpoint(state, doc)
    ns = unique_namespace("tq")
    node, probe = launch(ns, model_file=path, state_file=state)
    try:
        assert wait_until(lambda: list(tmp_path.glob("belief.json.bad-*")), WAIT_S), node.log()
        assert wait_until(lambda: "moved it to" in node.log(), WAIT_S), node.log()
        assert "beyond max_future_s" in node.log(), node.log()
        assert wait_until(lambda: probe.recs, WAIT_S)
        assert probe.recs[-1]["stamp_ns"] == 0 and not probe.recs[-1]["decision_open"], (probe.recs, node.log())
    finally:
        probe.close()
        node.stop(signal.SIGINT)


def test_sim_time_without_clock_keeps_diagnostics_coming_and_rejects_inputs_until_one_arrives(
    model_files, node_factory, probe_factory, ros
):
    ns = unique_namespace("ts")
    probe = TypedProbe(ros, ns)
    std = probe_factory(ns)
    node_factory(ns, **node_test_params(model_files, use_sim_time=True))
    try:
        assert probe.connected()
        diag = probe.diagnostics_where(lambda d: d["values"]["clock"] == "sim time: no /clock received")
        assert diag and diag["level"] == "WARN" and "no /clock received" in diag["message"]
        assert std.connected()
        std.send(contract.ROBOT_ACTION, "yield")
        probe.pub.publish(raw_event(5, 0))
        diag = probe.diagnostics_where(lambda d: int_value(d, "inputs_rejected") == 2)
        assert diag and "no /clock received" in diag["values"]["last_rejection"]
        assert int_value(diag, "inputs_accepted") == 0
        clock_node = ros.add(rclpy.create_node(f"sim_clock_{uuid.uuid4().hex[:6]}", context=ros.context))
        try:
            pub = clock_node.create_publisher(Clock, "/clock", 10)
            assert wait_until(lambda: pub.get_subscription_count() > 0, WAIT_S)
            msg = Clock()
            msg.clock.sec = 100
            for _ in range(20):
                pub.publish(msg)
                if probe.diagnostics_where(lambda d: d["values"]["clock"] == "sim time (/clock)", 0.2):
                    break
            assert probe.diagnostics_where(lambda d: d["values"]["clock"] == "sim time (/clock)")
            probe.send(StampedEvent(100 * S, RobotAction(1), producer="perception"))
            diag = probe.diagnostics_where(lambda d: int_value(d, "interaction_events") == 1)
            assert diag and int_value(diag, "inputs_accepted") == 1
        finally:
            ros.remove(clock_node)
    finally:
        probe.close()


def test_the_typed_adapter_names_each_time_fault_and_shows_identities_bounded():
    for stamp, words in [
        ((1, 4_000_000_000), "nanosec 4000000000 is not in [0, 1e9)"),
        ((-1, 0), "sec -1 is negative"),
        ((0, 0), "is zero"),
        ((2**31, 0), "beyond builtin_interfaces/Time's int32 range"),
    ]:
        msg = raw_event(*stamp) if stamp[0] < 2**31 else _duck(stamp)
        with pytest.raises(typed.InvalidMessage, match=None) as info:
            typed.stamped_event_from_message(msg)
        assert words in str(info.value)
    for value, words in [("bot 1", "holds ' '"), ("é", "holds 'é'"), ("x" * 65, "longer than 64 characters")]:
        with pytest.raises(typed.InvalidMessage) as info:
            typed.stamped_event_from_message(raw_event(5, 0, other_id=value))
        assert words in str(info.value)
    huge = raw_event(5, 0, producer="p" * 1_000_000)
    assert len(typed.describe(huge)) < 400


def _duck(stamp):
    class Duck:
        pass

    msg = raw_event(5, 0)
    fake = Duck()
    fake.header, fake.header.stamp = Duck(), Duck()
    fake.header.stamp.sec, fake.header.stamp.nanosec = stamp
    for name in ("kind", "action", "contributor", "trip_id", "rider_id", "other_id", "producer", "wellbeing", "trust"):
        setattr(fake, name, getattr(msg, name))
    return fake
