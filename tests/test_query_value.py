"""Online value of information (engine/query_value.py): exact against brute-force
enumeration over every answer and joint state, equal to the offline VOI where they coincide."""

import numpy as np
import pytest

from test_lookahead import brute_force_q, ip_model, random_belief
from wbt_ros.engine import BeliefTracker, CompiledModel, ReportLikelihood
from wbt_ros.engine import belief as B
from wbt_ros.engine import decision as D
from wbt_ros.engine import lookahead as L
from wbt_ros.engine import query_value as V
from wbt_ros.engine.events import Contributor, RiderIntention, RobotAction, ScooterAction
from wbt_ros.model import load_model
from wbt_ros.model.model_file import random_model
from wbt_ros.paths import DEFAULT_MODEL

# --- brute force: every answer, its probability and posterior summed state by state ----------


def answer_likelihoods(cm, kind, report, context):
    """{answer: [P(answer | state s) for s in 0..35]} by explicit loops over states."""
    m = report.matrix()
    if kind == "intention":
        return {i: [float(cm.intention_by_context[context, i, s]) for s in range(36)] for i in (0, 1)}
    if kind == "wellbeing":
        return {j: [m[j, s // 6] for s in range(36)] for j in range(6)}
    if kind == "trust":
        return {j: [m[j, s % 6] for s in range(36)] for j in range(6)}
    return {(j, k): [m[j, s // 6] * m[k, s % 6] for s in range(36)] for j in range(6) for k in range(6)}


def brute_force_voi(cm, b, objective, cost, intention, plan, ctx, report, kind):
    base = brute_force_q(cm, b, objective, cost, intention, plan, ctx).max()
    if kind == "intention" and intention is not None:
        return 0.0
    informed = 0.0
    for answer, lik in answer_likelihoods(cm, kind, report, ctx).items():
        joint = [b.wt[s] * lik[s] for s in range(36)]
        p = sum(joint)
        if p <= 0:
            continue
        post = B.Belief(np.array(joint) / p, b.wo)
        stated = answer if kind == "intention" else intention
        informed += p * brute_force_q(cm, post, objective, cost, stated, plan, ctx).max()
    return informed - base


PLANS = [
    L.Planning(1),
    L.Planning(2, p_scooter=0.6, p_robot_yield=0.3, intentions="marginalised"),
    L.Planning(2, p_scooter=0.5, p_robot_yield=0.5, intentions="stated"),
    L.Planning(3, schedule=("robot", "scooter"), p_robot_yield=0.4, intentions="stated"),
]


@pytest.mark.parametrize("ip", [False, True], ids=["paper-intention", "ip-intention"])
@pytest.mark.parametrize("plan", PLANS, ids=lambda p: p.describe())
@pytest.mark.parametrize("objective,cost", [("wellbeing", 0.0), ("trust", 0.0), ("tradeoff", 0.13)])
def test_voi_equals_brute_force_over_every_answer_and_joint_state(plan, objective, cost, ip):
    rng = np.random.default_rng(hash((plan.horizon, plan.intentions, objective, plan.schedule, ip)) % 2**32)
    cm = CompiledModel.from_model(ip_model(rng) if ip else random_model(rng, concentration=0.8))
    report = ReportLikelihood(float(rng.choice([0.0, 0.5, 1.3])))
    kinds = V.QUERY_KINDS if plan.horizon < 3 else ("intention", "wellbeing", "trust")  # 36 trees each: slow
    for ctx in (0, 2) if ip else (0,):
        for intention in (None, 1):
            b = random_belief(rng)
            if intention is not None:
                b = B.condition_on_intention(cm, b, intention, ctx)
            got = V.query_value(cm, b, objective, cost, intention, plan, ctx, report, kinds)
            for kind in kinds:
                want = brute_force_voi(cm, b, objective, cost, intention, plan, ctx, report, kind)
                assert got.by_kind[kind] == pytest.approx(want, rel=0, abs=1e-12), kind
                if kind != "intention" or not (ip and plan.horizon > 1):  # see the module docstring
                    assert got.by_kind[kind] >= -1e-14, kind
            assert got.base_utility == pytest.approx(
                brute_force_q(cm, b, objective, cost, intention, plan, ctx).max(), rel=0, abs=1e-12
            )


@pytest.mark.parametrize("ip", [False, True], ids=["paper-intention", "ip-intention"])
@pytest.mark.parametrize("objective,cost", [("wellbeing", 0.0), ("trust", 0.0), ("tradeoff", 0.21)])
def test_horizon_one_perfect_reports_equal_the_offline_voi(objective, cost, ip):
    """Where they coincide (H = 1, sd_bins = 0 makes a rating the bin itself) the online VOI is
    engine/decision.py's offline VOI of w[k-1], t[k-1], i[k]."""
    rng = np.random.default_rng(7 + ip)
    cm = CompiledModel.from_model(ip_model(rng) if ip else random_model(rng, concentration=0.8))
    exact = ReportLikelihood(0.0)
    for ctx in (0, 1, 2) if ip else (0,):
        for intention in (None, 0, 1):
            b = random_belief(rng)
            if intention is not None:
                b = B.condition_on_intention(cm, b, intention, ctx)
            offline = D.value_of_information(cm, b, objective, cost, intention, ctx)
            online = V.query_value(cm, b, objective, cost, intention, L.Planning(1), ctx, exact)
            for kind, var in (("wellbeing", "w[k-1]"), ("trust", "t[k-1]"), ("intention", "i[k]")):
                assert online.by_kind[kind] == pytest.approx(offline[var], rel=0, abs=1e-12), (kind, ctx, intention)


def test_a_stated_intention_is_worth_nothing_more_and_noise_lowers_a_report():
    cm = CompiledModel.from_model(load_model(DEFAULT_MODEL))
    b = B.prior(cm)
    stated = B.condition_on_intention(cm, b, 1)
    assert V.query_value(cm, stated, intention=1).by_kind["intention"] == 0.0
    by_sd = [  # C = 0.2: the prior sits near the trade-off's switch, where a rating can matter
        V.query_value(cm, b, "tradeoff", 0.2, report=ReportLikelihood(sd), kinds=("wellbeing",)).by_kind["wellbeing"]
        for sd in (0.0, 0.5, 2.0, 50.0)
    ]
    assert by_sd[0] > 0.0
    assert all(a >= c - 1e-15 for a, c in zip(by_sd, by_sd[1:])), by_sd  # noisier: never worth more
    assert by_sd[-1] < 1e-3  # a nearly uninformative report is nearly worthless


def test_tracker_query_value_uses_the_trackers_objective_planning_and_intention():
    cm = CompiledModel.from_model(load_model(DEFAULT_MODEL))
    plan = L.Planning(2, p_scooter=0.7, intentions="stated")
    tracker = BeliefTracker(cm, report_likelihood=ReportLikelihood(0.8), planning=plan)
    tracker.set_decision("tradeoff", 0.1)
    for event in (RobotAction(1), Contributor("scooter"), ScooterAction(0), Contributor("scooter")):
        tracker.apply(event)
    got = V.tracker_query_value(tracker)
    want = V.query_value(cm, tracker.belief, "tradeoff", 0.1, None, plan, tracker.context, ReportLikelihood(0.8))
    assert got == want
    tracker.apply(RiderIntention(0))
    after = V.tracker_query_value(tracker, ("intention", "trust"))
    assert after.by_kind["intention"] == 0.0 and set(after.by_kind) == {"intention", "trust"}


def test_worth_asking_keeps_kinds_above_their_cost_largest_first_and_bad_kinds_are_refused():
    voi = V.QueryValue(0.5, {"intention": 0.02, "wellbeing": 0.05, "trust": 0.01})
    assert voi.worth_asking({"intention": 0.01, "wellbeing": 0.01, "trust": 0.01}) == [
        ("wellbeing", 0.05),
        ("intention", 0.02),
    ]
    assert voi.worth_asking({"intention": 0.02}) == []  # strictly above the cost
    assert voi.worth_asking({"intention": 0.0, "wellbeing": 0.04}) == [("intention", 0.02), ("wellbeing", 0.05)]
    cm = CompiledModel.from_model(load_model(DEFAULT_MODEL))
    with pytest.raises(ValueError, match="query kind must be one of"):
        V.query_value(cm, B.prior(cm), kinds=("mood",))


def test_query_costs_text_parses_and_every_fault_is_one_line():
    assert V.parse_query_costs("") == {}
    assert V.parse_query_costs(" intention=0.02, wellbeing_trust = 1e-3 ") == {
        "intention": 0.02,
        "wellbeing_trust": 0.001,
    }
    for text, match in (
        ("mood=0.1", "is not kind=cost"),
        ("intention", "is not kind=cost"),
        ("trust=0.1,trust=0.2", "given twice"),
        ("trust=cheap", "is not a number"),
        ("trust=-0.1", r"must be in \[0, 12\]"),
        ("trust=nan", r"must be in \[0, 12\]"),
        ("trust=0.1," * 30, "at most 200 characters"),
    ):
        with pytest.raises(ValueError, match=match) as err:
            V.parse_query_costs(text)
        assert "\n" not in str(err.value) and len(str(err.value)) < 160
