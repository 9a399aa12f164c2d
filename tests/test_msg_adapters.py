"""msg_adapters: the strict input policy, and outputs that read back to the engine's numbers,
for rclpy messages and for messages decoded from MCAP by mcap-ros2-support."""

import io
import math

import numpy as np
import pytest

pytest.importorskip("std_msgs", reason="ROS 2 std_msgs (optional group 'ros') is not installed")
from std_msgs.msg import Float64MultiArray, String

from msg_adapters import INPUT_TOPICS, InvalidMessage, UnknownTopic, event_from_message, input_topic_of
from msg_adapters import outputs as out
from msg_adapters.layouts import SUMMARY_FIELDS
from wbt_ros.engine import BeliefTracker, Contributor, RiderIntention, RiderReport, RobotAction, ScooterAction
from wbt_ros.model import random_model


@pytest.fixture(scope="module")
def tracker():
    tr = BeliefTracker(random_model(np.random.default_rng(7)), objective="tradeoff", yield_cost=0.1)
    tr.robot_action(1)
    tr.contributor("scooter")
    tr.rider_intention(0)
    return tr


@pytest.mark.parametrize(
    "topic, value, expected",
    [
        ("interaction/contributor", "robot", Contributor("robot")),
        ("interaction/contributor", "scooter", Contributor("scooter")),
        ("interaction/robot_action", "yield", RobotAction(1)),
        ("interaction/robot_action", "unyield", RobotAction(0)),
        ("interaction/rider_intention", "yield", RiderIntention(1)),
        ("interaction/scooter_action", "unyield", ScooterAction(0)),
        ("/scooter1/interaction/scooter_action", "yield", ScooterAction(1)),
    ],
)
def test_exact_lowercase_strings_become_engine_events(topic, value, expected):
    assert event_from_message(topic, String(data=value)) == expected


@pytest.mark.parametrize(
    "value, reason",
    [
        ("Yield", "wrong case"),
        ("YIELD", "wrong case"),
        (" yield", "whitespace"),
        ("yield\n", "whitespace"),
        ("", "empty"),
        ("maybe", "not one of"),
        ("robot", "not one of"),
    ],
)
def test_wrong_case_whitespace_and_unknown_strings_are_rejected_showing_the_value(value, reason):
    with pytest.raises(InvalidMessage) as err:
        event_from_message("interaction/robot_action", String(data=value))
    assert repr(value) in str(err.value) and reason in str(err.value)
    assert "\n" not in str(err.value).replace(repr(value), "")


def test_contributor_accepts_only_robot_or_scooter():
    with pytest.raises(InvalidMessage, match="'Scooter'.*wrong case"):
        event_from_message("interaction/contributor", String(data="Scooter"))
    with pytest.raises(InvalidMessage, match="not one of 'robot' or 'scooter'"):
        event_from_message("interaction/contributor", String(data="yield"))


@pytest.mark.parametrize(
    "data, expected",
    [
        ([4.0, 0.0], RiderReport(wellbeing=4.0, trust=None)),
        ([0.0, 7.0], RiderReport(wellbeing=None, trust=7.0)),
        ([1.0, 5.5], RiderReport(wellbeing=1.0, trust=5.5)),
    ],
)
def test_rider_report_zero_means_not_reported(data, expected):
    assert event_from_message("interaction/rider_report", Float64MultiArray(data=data)) == expected


@pytest.mark.parametrize(
    "data, reason",
    [
        ([0.0, 0.0], "neither"),
        ([math.nan, 3.0], "NaN"),
        ([3.0, 7.5], "out of range"),
        ([0.5, 3.0], "out of range"),
        ([-1.0, 3.0], "out of range"),
        ([3.0], "expected 2 entries"),
        ([3.0, 3.0, 3.0], "expected 2 entries"),
        ([math.inf, 2.0], "out of range"),
    ],
)
def test_bad_rider_reports_are_rejected_with_the_reason(data, reason):
    with pytest.raises(InvalidMessage, match=reason):
        event_from_message("interaction/rider_report", Float64MultiArray(data=data))


def test_non_input_topics_and_fieldless_messages_are_refused():
    assert input_topic_of("/ns/wellbeing_trust/belief") is None
    assert input_topic_of("/a/b/interaction/contributor") == "interaction/contributor"
    with pytest.raises(UnknownTopic):
        event_from_message("wellbeing_trust/belief", String(data="yield"))
    with pytest.raises(InvalidMessage, match="no 'data' field"):
        event_from_message("interaction/robot_action", object())
    with pytest.raises(InvalidMessage, match="must be a string"):
        event_from_message("interaction/robot_action", Float64MultiArray(data=[1.0]))


def test_outputs_read_back_to_the_engine_numbers_exactly(tracker):
    rec, summary, belief = tracker.recommend(), tracker.summary(), tracker.belief
    assert out.action_from_message(out.recommended_action_msg(rec)) == rec.action
    assert out.recommended_action_msg(rec).data in ("yield", "unyield")
    np.testing.assert_array_equal(
        out.expected_utility_from_message(out.expected_utility_msg(rec)), rec.expected_utility
    )
    rows = out.belief_from_message(out.belief_msg(belief))
    np.testing.assert_array_equal(rows["w"], belief.w)
    np.testing.assert_array_equal(rows["t"], belief.t)
    np.testing.assert_array_equal(rows["wO"], belief.wo)
    fields = out.summary_from_message(out.summary_msg(summary))
    assert list(fields) == list(SUMMARY_FIELDS)
    assert fields["mean_w"] == summary.mean_w and fields["sd_wO"] == summary.sd_wo
    assert fields["p_intention_yield"] == 0.0  # intention 'unyield' observed


def test_layouts_are_labelled_and_row_major(tracker):
    msg = out.belief_msg(tracker.belief)
    dims = [(d.label, d.size, d.stride) for d in msg.layout.dim]
    assert dims == [("variable: w,t,wO", 3, 18), ("bin: 0.0,0.2,0.4,0.6,0.8,1.0", 6, 6)]
    assert msg.data[6 * 2 + 5] == tracker.belief.wo[5]
    eu = out.expected_utility_msg(tracker.recommend())
    assert [(d.label, d.size) for d in eu.layout.dim] == [("action: unyield,yield", 2)]


def test_readers_refuse_a_message_of_another_layout(tracker):
    eu = out.expected_utility_msg(tracker.recommend())
    with pytest.raises(InvalidMessage, match="belief: layout"):
        out.belief_from_message(eu)
    short = out.summary_msg(tracker.summary())
    short.data = short.data[:-1]
    with pytest.raises(InvalidMessage, match="6 values, expected 7"):
        out.summary_from_message(short)


def _mcap_round_trip(messages):
    """Write rclpy messages with mcap-ros2-support, read them back as its dynamic objects."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from mcap_ros2.writer import Writer

    schemas = {
        "std_msgs/msg/String": "string data",
        "std_msgs/msg/Float64MultiArray": (
            "MultiArrayLayout layout\nfloat64[] data\n"
            "================================================================================\n"
            "MSG: std_msgs/MultiArrayLayout\nMultiArrayDimension[] dim\nuint32 data_offset\n"
            "================================================================================\n"
            "MSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride\n"
        ),
    }
    buf = io.BytesIO()
    writer = Writer(buf)
    registered = {name: writer.register_msgdef(name, text) for name, text in schemas.items()}
    for t, (topic, type_name, msg) in enumerate(messages):
        writer.write_message(topic, registered[type_name], msg, log_time=t, publish_time=t)
    writer.finish()
    buf.seek(0)
    reader = make_reader(buf, decoder_factories=[DecoderFactory()])
    return [(channel.topic, decoded) for _, channel, _, decoded in reader.iter_decoded_messages()]


def test_messages_decoded_from_mcap_translate_like_rclpy_messages(tracker):
    sent = [
        ("/s1/interaction/contributor", INPUT_TOPICS["interaction/contributor"], String(data="scooter")),
        ("/s1/interaction/rider_intention", INPUT_TOPICS["interaction/rider_intention"], String(data="Yield")),
        ("/s1/interaction/rider_report", INPUT_TOPICS["interaction/rider_report"], Float64MultiArray(data=[2.0, 0.0])),
        ("/s1/wellbeing_trust/belief", out.OUTPUT_TOPICS["wellbeing_trust/belief"], out.belief_msg(tracker.belief)),
    ]
    decoded = _mcap_round_trip(sent)
    assert not isinstance(decoded[0][1], String)  # a dynamic class, not rclpy's
    assert event_from_message(*decoded[0]) == Contributor("scooter")
    with pytest.raises(InvalidMessage, match="wrong case"):
        event_from_message(*decoded[1])
    assert event_from_message(*decoded[2]) == RiderReport(wellbeing=2.0, trust=None)
    np.testing.assert_array_equal(out.belief_from_message(decoded[3][1])["t"], tracker.belief.t)


def test_rejection_reasons_show_a_bounded_value():
    from msg_adapters.inputs import InvalidMessage, event_from_message, shown_value

    class Msg:
        def __init__(self, data):
            self.data = data

    with pytest.raises(InvalidMessage) as info:
        event_from_message("interaction/robot_action", Msg("Y" * 1_000_000))
    text = str(info.value)
    assert len(text) < 300 and "(1000000 characters)" in text and repr("Y" * 80) + "..." in text
    with pytest.raises(InvalidMessage) as info:
        event_from_message("interaction/rider_report", Msg([3.0] * 100_000))
    text = str(info.value)
    assert len(text) < 300 and "(100000 entries)" in text and "expected 2 entries" in text
    assert shown_value("yield ") == "'yield '"  # short values unchanged
    assert shown_value([1.0, 2.0]) == "[1.0, 2.0]"


def test_a_serialized_interaction_event_reads_as_its_rclpy_message_or_not_at_all():
    """``typed_cdr.stamped_event_from_cdr`` (the node's raw typed subscription) gives, for the
    bytes rclpy serializes, the very StampedEvent ``typed.stamped_event_from_message`` gives for
    the message rclpy deserializes from them, or None (then the node takes that message path):
    never another event, never a malformed one accepted.  The common case must not be None."""
    wbt_msgs = pytest.importorskip("wbt_msgs.msg", reason="the built wbt_msgs interfaces are not installed")
    from rclpy.serialization import deserialize_message, serialize_message

    from msg_adapters import typed
    from msg_adapters.typed_cdr import stamped_event_from_cdr

    rng = np.random.default_rng(27)
    ids = ["", "planner", "bot1", "trip-é", "x" * 70, "a b", "ped:2/#+@", "t" * 64]
    stamps = [(1_800_000_000, 5), (0, 0), (0, 1), (-1, 5), (5, 999_999_999), (2**31 - 1, 0)]
    taken = 0
    for k in range(3000):
        msg = wbt_msgs.InteractionEvent(
            trip_id=str(rng.choice(ids)),
            rider_id=str(rng.choice(ids)),
            other_id=str(rng.choice(ids)),
            producer=str(rng.choice(ids)),
            kind=int(rng.choice([0, 1, 2, 3, 4, 5, 6, 255])),
            contributor=int(rng.choice([0, 1, 2])),
            action=int(rng.choice([0, 1, 2, 200])),
            wellbeing=float(rng.choice([0.0, 3.5, 9.0])),
            trust=float(rng.choice([0.0, 7.0])),
        )
        msg.header.stamp.sec, msg.header.stamp.nanosec = stamps[k % len(stamps)] if k % 3 else stamps[0]
        msg.header.frame_id = str(rng.choice(["", "map"]))
        data = serialize_message(msg)
        got = stamped_event_from_cdr(data, "interaction/events")
        try:
            want = typed.stamped_event_from_message(deserialize_message(data, type(msg)), "interaction/events")
        except InvalidMessage:
            want = None
        if got is None:
            continue
        taken += 1
        assert want is not None, msg
        assert (got, got.source, type(got.event)) == (want, want.source, type(want.event)), msg
    assert taken > 50  # valid ones (about 1 in 30 of these draws), ids known once the message path saw them
    common = wbt_msgs.InteractionEvent(trip_id="bot1", other_id="bot1", producer="planner", kind=4, action=1)
    common.header.stamp.sec = 1_800_000_000
    got = stamped_event_from_cdr(serialize_message(common), "interaction/events")
    assert got == typed.stamped_event_from_message(common) and got.event == ScooterAction(1)
    assert stamped_event_from_cdr(b"\x00\x07\x00\x00" + data[4:]) is None  # XCDR2: not read here
    assert stamped_event_from_cdr(data[:20]) is None  # cut short


def test_a_recommendation_serialized_by_hand_deserializes_to_the_message_rclpy_would_build():
    """``recommendation_cdr`` (what the node publishes on ``wellbeing_trust/recommendation``)
    deserializes, with rclpy, to the very message ``typed.recommendation_msg`` builds from the
    same values, and is as long as rclpy's own serialization (padding bytes aside: Fast CDR
    leaves them as they were, so the bytes are compared through the message)."""
    wbt_msgs = pytest.importorskip("wbt_msgs.msg", reason="the built wbt_msgs interfaces are not installed")
    from types import SimpleNamespace

    from rclpy.serialization import deserialize_message, serialize_message

    from msg_adapters import typed
    from msg_adapters.recommendation_cdr import recommendation_cdr

    rng = np.random.default_rng(32)
    ids = ["", "planner", "trip-é", "x" * 64, "ped:2/#+@", "a", "ab", "abc"]
    stamps = [0, 1, 999_999_999, 1_000_000_000, 1_798_167_977_026_365_874, (2**31 - 1) * 1_000_000_000]
    for k in range(500):
        rec = SimpleNamespace(
            action=int(rng.integers(2)),
            expected_utility=rng.normal(size=2) * 10 ** float(rng.integers(-3, 4)),
            objective=str(rng.choice(["wellbeing", "trust", "tradeoff"])),
            yield_cost=float(rng.choice([0.0, 0.1, 2.0])),
            intention_known=bool(rng.integers(2)),
        )
        args = (
            rec,
            stamps[k % len(stamps)],
            str(rng.choice(ids)),
            [0, 1, 2**40, 2**64 - 1][int(rng.integers(4))],
            bool(rng.integers(2)),
            str(rng.choice(ids)),
        )
        want = typed.recommendation_msg(*args)
        data = recommendation_cdr(*args)
        assert deserialize_message(data, wbt_msgs.Recommendation) == want, args
        assert len(data) == len(serialize_message(want)), args
