"""An input's arrival time (wbt_ros/node/arrival.arrival_ns): its DDS receive time on the
node's clock, the wait it subtracts from ``now`` bounded to [0, MAX_RECEIVE_WAIT_NS]; a std_msgs
topic's inputs keep their arrival order (``after_previous``)."""

from __future__ import annotations

import time

from wbt_ros.node.arrival import MAX_RECEIVE_WAIT_NS, after_previous, arrival_ns

NOW = 5_000_000_000_000  # a node clock far from the system clock (as on sim time)


def test_the_wait_since_the_middleware_received_the_message_is_subtracted():
    received = time.time_ns() - 200_000_000  # received 0.2 s ago
    got = arrival_ns(NOW, {"received_timestamp": received, "source_timestamp": received})
    assert NOW - MAX_RECEIVE_WAIT_NS < got <= NOW - 200_000_000


def test_no_message_info_or_no_receive_time_arrives_now():
    assert arrival_ns(NOW, None) == NOW
    assert arrival_ns(NOW, {"received_timestamp": 0}) == NOW


def test_a_bogus_receive_time_moves_the_arrival_at_most_the_bound_and_never_ahead():
    assert arrival_ns(NOW, {"received_timestamp": 1}) == NOW - MAX_RECEIVE_WAIT_NS  # 1970
    assert arrival_ns(NOW, {"received_timestamp": time.time_ns() + 10**12}) == NOW  # in the future


def test_an_early_sim_clock_never_gives_a_negative_arrival():
    assert arrival_ns(300_000_000, {"received_timestamp": 1}) == 0


def test_a_topics_input_stamped_at_or_before_the_previous_one_comes_1_ns_after_it():
    assert after_previous(NOW - 10, NOW - 20, NOW) == NOW - 10  # later: kept
    assert after_previous(NOW - 20, NOW - 20, NOW) == NOW - 19  # equal: just after
    assert after_previous(NOW - 30, NOW - 20, NOW) == NOW - 19  # reversed by jitter: just after
    assert after_previous(5, -1, NOW) == 5  # the topic's first input


def test_the_order_kept_never_stamps_an_input_after_now():
    assert after_previous(NOW - 5, NOW, NOW) == NOW
