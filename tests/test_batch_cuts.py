"""Where the node cuts a wake-up's inputs into batches (``wbt_ros/node/batch_cuts.py``)."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from wbt_ros.engine.events import Contributor, RiderIntention, RiderReport, RobotAction, ScooterAction
from wbt_ros.node.batch_cuts import batches, cuts_batch
from wbt_ros.timeline import StampedEvent

EVENTS = (
    Contributor("robot"),
    RobotAction(1),
    Contributor("scooter"),
    RiderIntention(0),
    ScooterAction(1),
    RiderReport(3, 4),
)


def _queued(kinds: list[int]) -> list[tuple[StampedEvent, int, str]]:
    return [(StampedEvent(1_000 + k, EVENTS[i]), 5_000 + k, "interaction/events") for k, i in enumerate(kinds)]


def test_a_cycle_is_cut_before_its_opening_and_its_scooter_action_only():
    items = _queued([0, 1, 2, 3, 4, 0, 1])  # robot turn, decision, robot turn
    got = [[type(q[0].event).__name__ for q in b] for b in batches(items)]
    assert got == [
        ["Contributor", "RobotAction"],
        ["Contributor", "RiderIntention"],
        ["ScooterAction", "Contributor", "RobotAction"],  # a robot contributor does not cut
    ]
    assert [cuts_batch(e) for e in EVENTS] == [False, False, True, False, True, False]


@given(st.lists(st.integers(0, len(EVENTS) - 1), max_size=40))
def test_batches_keep_every_input_in_order_and_start_only_at_a_cut(kinds):
    items = _queued(kinds)
    got = list(batches(items))
    assert [q for b in got for q in b] == items
    assert all(b for b in got)  # none empty
    assert all(cuts_batch(b[0][0].event) for b in got[1:])
    assert not any(cuts_batch(q[0].event) for b in got for q in b[1:])
