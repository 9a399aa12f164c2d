"""Bags of the typed topic ``/interaction/events``: goldens, time-order invariance, and the old
std_msgs bags replaying exactly as before through the time-ordered path.

Float comparisons with committed files use golden_compare's tolerance (numpy may pick other SIMD
kernels on another machine); comparisons between two computations in this run are exact."""

from __future__ import annotations

import dataclasses

import pytest

from test_bags_replay import _direct_events
from wbt_ros.bags import scenarios
from wbt_ros.bags.golden_compare import rows_differ
from wbt_ros.bags.replay import replay_offline
from wbt_ros.bags.replay_table import file_sha256, read_golden
from wbt_ros.engine import BeliefTracker, EventRejected, ReportLikelihood
from wbt_ros.model import load_model
from wbt_ros.paths import BAG_DIR, DEFAULT_MODEL

TYPED = scenarios.typed_scenarios()
STD = [s for s in scenarios.all_scenarios() if not s.typed]


@pytest.fixture(scope="module")
def shipped_model():
    return load_model(DEFAULT_MODEL)


def assert_rows_close(rows, golden_rows):
    assert rows_differ(rows, golden_rows) == []


@pytest.mark.parametrize("scenario", TYPED, ids=lambda s: s.name)
def test_typed_bag_replays_to_its_golden(scenario, shipped_model):
    bag = BAG_DIR / scenario.filename
    golden = read_golden(BAG_DIR / f"{scenario.name}.golden.json")
    assert golden["bag_sha256"] == file_sha256(bag)
    result = replay_offline(bag, shipped_model)
    assert_rows_close([r.as_dict() for r in result.rows], golden["rows"])


def test_typed_scenes_show_what_they_claim(shipped_model):
    rows = {s.name: read_golden(BAG_DIR / f"{s.name}.golden.json")["rows"] for s in TYPED}
    statuses = {name: [r["status"] for r in rs[1:]] for name, rs in rows.items()}
    assert "reordered" in statuses["typed_late_intention"]
    assert statuses["typed_duplicates_too_old"][1] == "duplicate"
    assert "older than the reorder window" in rows["typed_duplicates_too_old"][4]["reason"]
    assert statuses["typed_duplicates_too_old"][-2:] == ["held", "reordered"]
    assert "already ended" in rows["typed_trips"][5]["reason"]
    # the lost scooter action: robot event held at 5 s, accepted after the 10 s timeout
    assert statuses["typed_stale_decision"][2:4] == ["held", "accepted"]


@pytest.mark.parametrize("scenario", [s for s in TYPED if s.name != "typed_duplicates_too_old"], ids=lambda s: s.name)
def test_late_arrival_gives_exactly_the_in_order_final_state(scenario, shipped_model, tmp_path):
    """The same events arriving in stamp order (log time = stamp) end in the same state, bit for bit."""
    in_order = dataclasses.replace(
        scenario, typed=tuple(sorted(((se.stamp_ns, se) for _, se in scenario.typed), key=lambda x: x[1].key()))
    )
    late = replay_offline(scenarios.write_scenario_bag(scenario, tmp_path / "late"), shipped_model)
    ordered = replay_offline(scenarios.write_scenario_bag(in_order, tmp_path / "ordered"), shipped_model)
    a, b = late.rows[-1].as_dict(), ordered.rows[-1].as_dict()
    for key in ("p_w", "p_t", "p_wO", "eu_unyield", "eu_yield", "recommendation", "p_intention_yield"):
        assert a[key] == b[key], key


@pytest.mark.parametrize("scenario", STD, ids=lambda s: s.name)
def test_std_msgs_bags_replay_as_before_through_the_time_ordered_path(scenario, shipped_model):
    """Rows equal the engine driven directly (exact, this run) and the committed golden (tolerance)."""
    result = replay_offline(BAG_DIR / scenario.filename, shipped_model)
    tracker = BeliefTracker(shipped_model, report_likelihood=ReportLikelihood(0.5))
    events = [] if scenario.group == "rejections" else _direct_events(scenario)  # bad strings: golden only
    k = 0
    for row in result.rows[1:] if events else []:
        if row.status != "accepted":
            continue
        while True:  # skip the events the tracker itself refuses (the rejected rows)
            try:
                tracker.apply(events[k])
                k += 1
                break
            except EventRejected:
                k += 1
        assert list(row.p_w) == tracker.belief.w.tolist() and list(row.p_wO) == tracker.belief.wo.tolist()
        assert [row.eu_unyield, row.eu_yield] == tracker.recommend().expected_utility.tolist()
    assert {r.status for r in result.rows[1:]} <= {"accepted", "rejected"}
    golden = read_golden(BAG_DIR / f"{scenario.name}.golden.json")
    assert_rows_close([r.as_dict() for r in result.rows], golden["rows"])


def test_recorder_records_the_typed_topic_and_the_typed_outputs():
    pytest.importorskip("wbt_msgs.msg", reason="wbt_msgs is not built here")
    from wbt_ros import contract
    from wbt_ros.bags.recorder import recorded_topics

    assert recorded_topics(False)[contract.EVENTS] == ("wbt_msgs/msg/InteractionEvent", False)
    topics = recorded_topics(True)
    assert topics[contract.RECOMMENDATION] == ("wbt_msgs/msg/Recommendation", True)
    assert topics[contract.BELIEF_STATE] == ("wbt_msgs/msg/BeliefState", False)
