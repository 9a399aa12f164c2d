"""Behaviours of the engine a user relies on, each pinned by one test.

Expected values are computed from the model file's tables (WBTModel), not from the
engine's compiled matrices, wherever a formula is checked.
"""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from wbt_ros.engine import (
    BeliefTracker,
    CheckpointError,
    CompiledModel,
    Contributor,
    EventRejected,
    ReportLikelihood,
    Reset,
    RiderIntention,
    RiderReport,
    RobotAction,
    ScooterAction,
    prior,
    read_checkpoint,
    scooter_curve,
    write_checkpoint,
)
from wbt_ros.engine import decision as D
from wbt_ros.model import BIN_VALUES, random_model
from wbt_ros.model.discretize import likert_to_bin

UNYIELD, YIELD = 0, 1


@pytest.fixture
def model():
    return random_model(np.random.default_rng(3), concentration=0.8)


def outputs(tracker: BeliefTracker) -> tuple:
    """Everything observable about a tracker, for exact comparisons."""
    r = tracker.recommend()
    return (
        tracker.belief.wt.tobytes(),
        tracker.belief.wo.tobytes(),
        r.expected_utility.tobytes(),
        r.action,
        tuple(tracker.summary().as_dict().values()),
        tracker.phase,
        tracker.intention,
        tracker.events_processed,
    )


def test_known_intention_conditions_the_previous_wellbeing(model):
    tracker = BeliefTracker(model)
    p_t = model.tensor("initial", "t[k-1]")
    p_w_t = model.tensor("initial", "w[k-1]")  # [w, t]
    p_i_w = model.tensor("r_dbn", "i[k]")  # [i, w]
    for intention in (UNYIELD, YIELD):
        tracker.reset()
        tracker.apply(Contributor("scooter"))
        tracker.apply(RiderIntention(intention))
        expected = p_w_t * p_t[None, :] * p_i_w[intention][:, None]
        np.testing.assert_allclose(tracker.belief.joint, expected / expected.sum(), rtol=0, atol=1e-14)
        assert tracker.summary().p_intention_yield == float(intention)
    # The two intentions pull the expected well-being apart (P(i | w) is not flat).
    means = []
    for intention in (UNYIELD, YIELD):
        tracker.reset()
        tracker.apply(Contributor("scooter"))
        tracker.apply(RiderIntention(intention))
        means.append(tracker.summary().mean_w)
    assert means[0] != pytest.approx(means[1], abs=1e-6)


@pytest.mark.parametrize("action", [UNYIELD, YIELD])
def test_marginalised_intention_equals_the_intention_weighted_mix_of_known_ones(model, action):
    warm = [Contributor("robot"), RobotAction(YIELD), Contributor("scooter"), ScooterAction(UNYIELD)]
    base = BeliefTracker(model)
    for ev in warm:
        base.apply(ev)
    p_yield = base.summary().p_intention_yield
    eu_unknown = base.recommend().expected_utility
    mixed_wt, mixed_wo, mixed_eu = 0.0, 0.0, 0.0
    for intention, weight in ((UNYIELD, 1 - p_yield), (YIELD, p_yield)):
        t = BeliefTracker(model)
        t.load_state(base.state_dict())
        t.apply(Contributor("scooter"))
        t.apply(RiderIntention(intention))
        mixed_eu = mixed_eu + weight * t.recommend().expected_utility
        t.apply(ScooterAction(action))
        mixed_wt = mixed_wt + weight * t.belief.wt
        mixed_wo = mixed_wo + weight * t.belief.wo
    np.testing.assert_allclose(eu_unknown, mixed_eu, atol=1e-13)
    base.scooter_event(action)
    np.testing.assert_allclose(base.belief.wt, mixed_wt, atol=1e-13)
    np.testing.assert_allclose(base.belief.wo, mixed_wo, atol=1e-13)


def _open(t):
    t.apply(Contributor("scooter"))


def _open_with_intention(t):
    t.apply(Contributor("scooter"))
    t.apply(RiderIntention(YIELD))


#: (setup before the bad event, the bad event)
VIOLATIONS = {
    "robot action during an open decision": (_open, RobotAction(YIELD)),
    "intention with no open decision": (None, RiderIntention(YIELD)),
    "second intention": (_open_with_intention, RiderIntention(UNYIELD)),
    "scooter action with no open decision": (None, ScooterAction(YIELD)),
    "contributor while a decision is open": (_open, Contributor("robot")),
    "unknown contributor": (None, Contributor("pedestrian")),
    "action 2": (None, RobotAction(2)),
    "action -1": (_open, ScooterAction(-1)),
    "action True": (None, RobotAction(True)),
    "action 0.5": (_open, ScooterAction(0.5)),
    "action as a string": (None, RobotAction("yield")),
    "intention 3": (_open, RiderIntention(3)),
    "empty report": (None, RiderReport()),
    "report below 1": (None, RiderReport(wellbeing=0.5)),
    "report above 7": (None, RiderReport(trust=7.5)),
    "report NaN": (None, RiderReport(wellbeing=math.nan, trust=4.0)),
    "report infinite": (None, RiderReport(trust=math.inf)),
    "report bool": (None, RiderReport(wellbeing=True)),
    "unknown event": (None, object()),
}


@pytest.mark.parametrize("name", list(VIOLATIONS))
def test_rejected_events_leave_the_tracker_unchanged(model, name):
    setup, bad = VIOLATIONS[name]
    tracker, twin = BeliefTracker(model), BeliefTracker(model)
    for t in (tracker, twin):
        t.apply(Contributor("robot"))
        t.apply(RobotAction(UNYIELD))
        t.apply(RiderReport(wellbeing=5.0))
        if setup:
            setup(t)
    before = outputs(tracker)
    with pytest.raises(EventRejected):
        tracker.apply(bad)
    assert outputs(tracker) == before
    # ... and it carries on exactly like a tracker that never saw the bad event.
    for t in (tracker, twin):
        if t.decision_open:
            t.apply(ScooterAction(YIELD))
        t.scooter_event(UNYIELD, YIELD)
    assert outputs(tracker) == outputs(twin)


def test_contradicting_exact_reports_are_rejected_without_changing_the_belief(model):
    tracker = BeliefTracker(model, report_likelihood=ReportLikelihood(0.0))
    tracker.apply(RiderReport(wellbeing=1.0))
    before = outputs(tracker)
    with pytest.raises(EventRejected, match="probability 0"):
        tracker.apply(RiderReport(wellbeing=7.0))
    assert outputs(tracker) == before


def test_failed_scooter_event_convenience_restores_the_state(model):
    tracker = BeliefTracker(model)
    _open(tracker)
    before = outputs(tracker)
    with pytest.raises(EventRejected):
        tracker.scooter_event(YIELD, UNYIELD)  # a decision is already open
    assert outputs(tracker) == before
    tracker2 = BeliefTracker(model)
    before = outputs(tracker2)
    with pytest.raises(EventRejected):
        tracker2.scooter_event(YIELD, 7)  # bad intention after the decision was opened
    assert outputs(tracker2) == before


SEQUENCE_A = [
    Contributor("robot"),
    RobotAction(YIELD),
    RiderReport(wellbeing=3.5, trust=6.0),
    Contributor("scooter"),
    RiderIntention(UNYIELD),
]
SEQUENCE_B = [
    ScooterAction(YIELD),
    Contributor("scooter"),
    ScooterAction(UNYIELD),
    RiderReport(trust=2.0),
    Contributor("robot"),
    RobotAction(UNYIELD),
]


def test_checkpoint_round_trip_reproduces_later_outputs_bit_for_bit(model, tmp_path):
    live = BeliefTracker(model, objective="tradeoff", yield_cost=0.13)
    for ev in SEQUENCE_A:
        live.apply(ev)
    path = tmp_path / "belief.json"
    write_checkpoint(path, live.state_dict())
    restored = BeliefTracker(model, objective="tradeoff", yield_cost=0.13)
    restored.load_state(read_checkpoint(path), where=str(path))
    assert outputs(restored) == outputs(live)
    for ev in SEQUENCE_B:
        live.apply(ev)
        restored.apply(ev)
        assert outputs(restored) == outputs(live)


def test_checkpoint_from_another_model_is_refused_and_changes_nothing(model):
    other = random_model(np.random.default_rng(99))
    source = BeliefTracker(other)
    source.scooter_event(YIELD, YIELD)
    target = BeliefTracker(model)
    target.scooter_event(UNYIELD)
    before = outputs(target)
    with pytest.raises(CheckpointError, match="another model"):
        target.load_state(json.loads(json.dumps(source.state_dict())))
    assert outputs(target) == before


def test_corrupt_checkpoint_fields_are_refused(model):
    tracker = BeliefTracker(model)
    good = tracker.state_dict()
    for field, value in (
        ("wt", [0.5] * 36),
        ("wo", [1.0]),
        ("phase", "flying"),
        ("intention", 1),
        ("events_processed", -1),
    ):
        state = copy.deepcopy(good)
        state[field] = value
        with pytest.raises(CheckpointError):
            tracker.load_state(state)
    assert tracker.state_dict() == good


@pytest.mark.parametrize("score", [1.0, 2.7, 4.0, 5.2, 7.0])
def test_report_with_zero_sd_is_hard_evidence(model, score):
    tracker = BeliefTracker(model, report_likelihood=ReportLikelihood(sd_bins=0.0))
    tracker.scooter_event(YIELD)
    tracker.apply(RiderReport(wellbeing=score))
    expected = np.zeros(6)
    expected[likert_to_bin(score)] = 1.0
    np.testing.assert_array_equal(tracker.belief.w, expected)
    tracker.apply(RiderReport(trust=8.0 - score))
    expected_t = np.zeros(6)
    expected_t[likert_to_bin(8.0 - score)] = 1.0
    np.testing.assert_array_equal(tracker.belief.t, expected_t)
    assert tracker.summary().sd_w == 0.0 and tracker.summary().sd_t == 0.0


def test_reports_are_softer_the_larger_their_sd(model):
    spread = []
    for sd in (0.3, 0.5, 1.0, 3.0):
        tracker = BeliefTracker(model, report_likelihood=ReportLikelihood(sd))
        tracker.apply(RiderReport(wellbeing=7.0))
        spread.append(1.0 - tracker.belief.w[5])
    assert spread == sorted(spread) and spread[0] < spread[-1]


def test_scooter_curve_index_0_is_the_prior(model):
    cm = CompiledModel.from_model(model)
    b = prior(cm)
    for action in (UNYIELD, YIELD):
        for aligned in (False, True):
            curve = scooter_curve(cm, action, aligned, n_events=4)
            assert list(curve["event"]) == [0, 1, 2, 3, 4]
            assert curve["w"][0] == pytest.approx(b.w @ BIN_VALUES, abs=1e-15)
            assert curve["t"][0] == pytest.approx(b.t @ BIN_VALUES, abs=1e-15)
            assert curve["wO"][0] == pytest.approx(b.wo @ BIN_VALUES, abs=1e-15)
            # Index 1 is one aligned (or misaligned) scooter event through the tracker.
            tracker = BeliefTracker(model)
            tracker.scooter_event(action, action if aligned else 1 - action)
            assert curve["w"][1] == pytest.approx(tracker.summary().mean_w, abs=1e-12)


def _action_blind_model(model):
    """A model in which the scooter's action and the alignment change nothing."""
    m = copy.deepcopy(model)
    w = m.cpds["r_dbn"]["w[k]"]  # [w', w, al, t']
    w[:, :, 1, :] = w[:, :, 0, :]
    t = m.cpds["r_dbn"]["t[k]"]  # [t', t, aR, al]
    t[:, :, :, :] = t[:, :, :1, :1]
    wo = m.cpds["r_dbn"]["wO[k]"]  # [wO', wO, aR]
    wo[:, :, 1] = wo[:, :, 0]
    return m


@pytest.mark.parametrize("objective", D.OBJECTIVES)
def test_exact_tie_recommends_yield(model, objective):
    tracker = BeliefTracker(_action_blind_model(model), objective=objective, yield_cost=0.0)
    eu = tracker.recommend().expected_utility
    assert eu[0] == eu[1]
    assert tracker.recommend().action_name == "yield"
    tracker.set_decision("tradeoff", 0.01)  # any cost breaks the tie against yielding
    assert tracker.recommend().action_name == "unyield"


def test_yield_cost_only_moves_the_tradeoff_objective(model):
    for objective in ("wellbeing", "trust"):
        a = BeliefTracker(model, objective, 0.0).recommend().expected_utility
        b = BeliefTracker(model, objective, 0.7).recommend().expected_utility
        assert np.array_equal(a, b)
    a = BeliefTracker(model, "tradeoff", 0.0).recommend().expected_utility
    b = BeliefTracker(model, "tradeoff", 0.7).recommend().expected_utility
    assert b[0] == a[0] and b[1] == pytest.approx(a[1] - 0.7, abs=1e-15)


def test_reset_returns_to_the_prior(model):
    tracker = BeliefTracker(model)
    fresh = outputs(tracker)
    tracker.scooter_event(YIELD, UNYIELD)
    tracker.apply(RiderReport(wellbeing=2.0))
    assert outputs(tracker) != fresh
    tracker.apply(Reset())
    assert outputs(tracker) == fresh


def test_outcome_flags_say_when_a_recommendation_is_due(model):
    tracker = BeliefTracker(model)
    o = tracker.apply(Contributor("scooter"))
    assert (o.belief_changed, o.recommendation_due) == (False, True)
    o = tracker.apply(RiderIntention(YIELD))
    assert o.belief_changed and o.recommendation_due and tracker.recommend().intention_known
    o = tracker.apply(ScooterAction(YIELD))
    assert o.belief_changed and not tracker.recommend().intention_known
    o = tracker.apply(Contributor("robot"))
    assert (o.belief_changed, o.recommendation_due) == (False, False)


def test_importing_the_engine_pulls_in_neither_pgmpy_pandas_nor_rclpy():
    code = (
        "import sys, wbt_ros.engine, wbt_ros.model; "
        "print(sorted(m for m in ('pgmpy', 'pandas', 'rclpy') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
