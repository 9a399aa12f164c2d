"""wbt_msgs as built: the generated Python types import, hold the constants and fields the
node and its producers rely on, and survive a CDR round trip (rclpy's serializer, as DDS and
rosbag2 see them).  Run by ``colcon test`` (ament_cmake_pytest, against
the build tree); needs only the package's own build and rclpy."""

from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message
from wbt_msgs.msg import BeliefState, InteractionEvent, OtherBelief, Query, Recommendation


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
    assert (Query.KIND_INTENTION, Query.KIND_WELLBEING, Query.KIND_TRUST, Query.KIND_WELLBEING_TRUST) == (0, 1, 2, 3)


def test_the_generated_types_have_the_documented_fields():
    """Field names and types as docs/node.md lists them (fixed sizes included: 2 actions, 6 bins)."""
    assert Recommendation.get_fields_and_field_types() == {
        "header": "std_msgs/Header",
        "trip_id": "string",
        "decision_id": "uint64",
        "decision_open": "boolean",
        "other_id": "string",
        "action": "uint8",
        "expected_utility": "double[2]",
        "objective": "string",
        "yield_cost": "double",
        "intention_known": "boolean",
    }
    belief = BeliefState.get_fields_and_field_types()
    assert [belief[f] for f in ("bin_values", "p_wellbeing", "p_trust")] == ["double[6]"] * 3
    assert belief["others"] == "sequence<wbt_msgs/OtherBelief>" and belief["events_applied"] == "uint64"
    assert OtherBelief.get_fields_and_field_types()["p_wellbeing"] == "double[6]"
    assert list(InteractionEvent.get_fields_and_field_types()) == [
        "header", "trip_id", "rider_id", "other_id", "producer", "kind", "contributor", "action", "wellbeing", "trust",
    ]  # fmt: skip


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
