"""The decision ids a node's recommendations skipped (``wbt_ros/node/decision_ids.py``)."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from wbt_ros.node.decision_ids import DecisionIds


def _after(ids: list[int]) -> DecisionIds:
    seen = DecisionIds()
    for i in ids:
        seen.published(i)
    return seen


def test_ids_rising_by_one_or_repeated_skip_nothing_and_a_jump_counts_the_ids_between():
    assert _after([0, 0, 1, 1, 2, 3, 3]).skipped == 0
    assert _after([5, 6]).skipped == 0  # a restored checkpoint starts at its own id
    jumped = _after([1, 3, 4, 7])
    assert (jumped.skipped, jumped.last_skipped, jumped.status()) == (3, "5..6", "3 (last: 5..6)")
    assert _after([1, 3]).last_skipped == "2"


def test_an_id_going_down_and_up_again_is_not_a_skip():
    assert _after([1, 2, 3, 2, 3, 4]).skipped == 0  # a rewind refused an opening, then it fit again


@given(st.lists(st.integers(0, 50), max_size=60))
def test_the_count_is_the_ids_below_the_highest_that_no_record_carried_after_the_first(ids):
    seen = _after(ids)
    if not ids:
        assert (seen.highest, seen.skipped) == (None, 0)
        return
    assert seen.highest == max(ids)
    reached = [ids[0]] + [i for k, i in enumerate(ids[1:], 1) if i > max(ids[:k])]  # each new highest
    expected = sum(b - a - 1 for a, b in zip(reached, reached[1:]))
    assert seen.skipped == expected
