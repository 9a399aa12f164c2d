"""wbt_msgs as built: the generated Python types import, hold the constants the node and its
producers rely on, bound their fixed-size arrays, and survive a CDR round trip (rclpy's
serializer, as DDS and rosbag2 see them).  Run by ``colcon test`` (ament_cmake_pytest, against
the build tree); needs only the package's own build and rclpy."""

import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message
from wbt_msgs.msg import BeliefState, InteractionEvent, OtherBelief, Recommendation


def test_constants_are_the_documented_codes():
    assert [
        InteractionEvent.KIND_CONTRIBUTOR,
        InteractionEvent.KIND_OTHER_ACTION,
        InteractionEvent.KIND_RIDER_INTENTION,
        InteractionEvent.KIND_SCOOTER_ACTION,
        InteractionEvent.KIND_RIDER_REPORT,
    ] == [1, 2, 3, 4, 5]
    assert (InteractionEvent.CONTRIBUTOR_OTHER, InteractionEvent.CONTRIBUTOR_SCOOTER) == (0, 1)
    assert (InteractionEvent.ACTION_UNYIELD, InteractionEvent.ACTION_YIELD) == (0, 1)
    assert (Recommendation.ACTION_UNYIELD, Recommendation.ACTION_YIELD) == (0, 1)
    assert InteractionEvent.NOT_REPORTED == 0.0


def test_fixed_size_arrays_refuse_other_lengths():
    with pytest.raises(AssertionError):
        Recommendation(expected_utility=[0.1, 0.2, 0.3])
    with pytest.raises(AssertionError):
        BeliefState(p_wellbeing=[1.0 / 5] * 5)
    with pytest.raises(AssertionError):
        OtherBelief(p_wellbeing=[1.0])


def test_every_type_survives_a_cdr_round_trip():
    event = InteractionEvent(
        trip_id="trip-7",
        other_id="robot-2",
        producer="hmi",
        kind=InteractionEvent.KIND_RIDER_REPORT,
        wellbeing=5.0,
        trust=InteractionEvent.NOT_REPORTED,
    )
    event.header.stamp = Time(sec=12, nanosec=500)
    other = OtherBelief(other_id="robot-2", p_wellbeing=[0.0, 0.1, 0.2, 0.3, 0.2, 0.2], last_seen=Time(sec=12))
    belief = BeliefState(trip_id="trip-7", bin_values=[0.0, 0.2, 0.4, 0.6, 0.8, 1.0], events_applied=3, others=[other])
    recommendation = Recommendation(
        decision_id=2, decision_open=True, action=Recommendation.ACTION_YIELD, expected_utility=[0.25, 0.75]
    )
    for message in (event, other, belief, recommendation):
        again = deserialize_message(serialize_message(message), type(message))
        assert again == message
        assert again is not message
