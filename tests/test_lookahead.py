"""Look-ahead decisions: exact against brute-force enumeration of every policy tree (models with and
without the previous stated intention ``ip``); H = 1 is today's rule."""

import itertools

import numpy as np
import pytest

from wbt_ros.engine import BeliefTracker, CompiledModel
from wbt_ros.engine import belief as B
from wbt_ros.engine import lookahead as L
from wbt_ros.engine.decision import recommend
from wbt_ros.engine.events import Contributor, RiderIntention, RobotAction, ScooterAction
from wbt_ros.model import load_model
from wbt_ros.model.definition import BIN_VALUES, previous_intention_state
from wbt_ros.model.model_file import random_model
from wbt_ros.paths import DEFAULT_MODEL

# --- brute force: enumerate every policy tree, evaluate each by summing over all outcomes ---


def utility(b, objective, cost, scooter_yield):
    if objective == "wellbeing":
        return float(b.w @ BIN_VALUES)
    if objective == "trust":
        return float(b.t @ BIN_VALUES)
    return float(b.w @ BIN_VALUES + b.wo @ BIN_VALUES) - (cost if scooter_yield else 0.0)


def outcomes(plan, j):
    """(kind, key) of the outcomes of future event j that a policy tree must answer."""
    ps = plan.p_scooter_at(j)
    out = []
    if ps < 1:
        out += [("robot", a) for a in (0, 1)]
    if ps > 0:
        out += [("scooter", i) for i in ((None,) if plan.intentions == "marginalised" else (0, 1))]
    return out


def policy_trees(plan, h, j):
    """All policy trees for h more events from future event j: {outcome: (action or None, subtree)}."""
    if h == 0:
        yield None
        return
    keys = outcomes(plan, j)
    per_key = []
    for kind, _key in keys:
        subs = list(policy_trees(plan, h - 1, j + 1))
        per_key.append([(None, s) for s in subs] if kind == "robot" else [(a, s) for a in (0, 1) for s in subs])
    for choice in itertools.product(*per_key):
        yield dict(zip(keys, choice))


def evaluate(cm, tree, b, h, j, plan, objective, cost, ctx=0):
    """Expected utility of ``tree`` from belief ``b`` whose previous stated intention is ``ctx`` (ip state)."""
    if h == 0:
        return 0.0
    ps = plan.p_scooter_at(j)
    total = 0.0
    for (kind, key), (action, sub) in tree.items():
        if kind == "robot":
            q = plan.p_robot_yield if key == 1 else 1 - plan.p_robot_yield
            nb = B.robot_step(cm, b, key)
            total += (
                (1 - ps)
                * q
                * (
                    utility(nb, objective, cost, False)
                    + evaluate(cm, sub, nb, h - 1, j + 1, plan, objective, cost, ctx)
                )
            )
        else:
            if key is None:
                p, bi = 1.0, b
            else:
                p_yes = B.p_intention_yield(cm, b, ctx)
                p = p_yes if key == 1 else 1 - p_yes
                bi = B.condition_on_intention(cm, b, key, ctx)
            nb = B.scooter_step(cm, bi, action, key, ctx)
            nctx = ctx if key is None else previous_intention_state(key)
            total += (
                ps
                * p
                * (
                    utility(nb, objective, cost, action == 1)
                    + evaluate(cm, sub, nb, h - 1, j + 1, plan, objective, cost, nctx)
                )
            )
    return total


def brute_force_q(cm, b, objective, cost, intention, plan, ctx=0):
    q = np.zeros(2)
    trees = list(policy_trees(plan, plan.horizon - 1, 1))
    after = ctx if intention is None else previous_intention_state(intention)
    for a in (0, 1):
        nb = B.scooter_step(cm, b, a, intention, ctx)
        q[a] = utility(nb, objective, cost, a == 1) + max(
            evaluate(cm, t, nb, plan.horizon - 1, 1, plan, objective, cost, after) for t in trees
        )
    return q


def ip_model(rng, concentration=0.8):
    """A random model whose intention depends on the previous stated intention (schema 2)."""
    model = random_model(rng, concentration=concentration)
    model.cpds["r_dbn"]["i[k]"] = rng.dirichlet(np.full(2, concentration), size=(6, 3)).transpose(2, 0, 1)
    assert model.uses_previous_intention
    return model


def random_belief(rng):
    return B.Belief(rng.dirichlet(np.full(36, 0.6)), rng.dirichlet(np.full(6, 0.8)))


PLANS = [
    L.Planning(2, p_scooter=0.4, p_robot_yield=0.3, intentions="marginalised"),
    L.Planning(2, p_scooter=0.7, p_robot_yield=0.5, intentions="stated"),
    L.Planning(3, p_scooter=0.5, p_robot_yield=0.6, intentions="marginalised"),
    L.Planning(3, p_scooter=0.35, p_robot_yield=0.5, intentions="stated"),
    L.Planning(3, schedule=("robot", "scooter"), p_robot_yield=0.2, intentions="stated"),
    L.Planning(3, schedule=("scooter",), intentions="marginalised"),
]


@pytest.mark.parametrize("ip", [False, True], ids=["paper-intention", "ip-intention"])
@pytest.mark.parametrize("plan", PLANS, ids=lambda p: p.describe())
@pytest.mark.parametrize("objective,cost", [("wellbeing", 0.0), ("trust", 0.0), ("tradeoff", 0.17)])
def test_expectimax_equals_brute_force_over_every_policy_tree(plan, objective, cost, ip):
    rng = np.random.default_rng(hash((plan.horizon, plan.intentions, objective, plan.schedule, ip)) % 2**32)
    cm = CompiledModel.from_model(ip_model(rng) if ip else random_model(rng, concentration=0.8))
    for ctx in (0, 1, 2) if ip else (0,):
        for intention in (None, 0, 1):
            b = random_belief(rng)
            if intention is not None:
                b = B.condition_on_intention(cm, b, intention, ctx)
            want = brute_force_q(cm, b, objective, cost, intention, plan, ctx)
            i = -1 if intention is None else intention
            got = L.lookahead_utilities(cm, b.wt, b.wo, objective, cost, i, plan, ctx)[0]
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
            rec = L.recommend_ahead(cm, b, objective, cost, intention, plan, ctx)
            assert rec.action == (1 if want[1] >= want[0] else 0)


def test_the_previous_intention_changes_the_plan_of_an_ip_model():
    """The ip context is used, not ignored: the same belief under another ip state plans differently."""
    rng = np.random.default_rng(17)
    cm = CompiledModel.from_model(ip_model(rng, concentration=0.5))
    plan = L.Planning(3, p_scooter=0.5, intentions="marginalised")
    b = random_belief(rng)
    qs = [L.lookahead_utilities(cm, b.wt, b.wo, "wellbeing", 0.0, -1, plan, c)[0] for c in (0, 1, 2)]
    assert np.abs(qs[1] - qs[2]).max() > 1e-4 and np.abs(qs[0] - qs[1]).max() > 1e-4


@pytest.mark.parametrize("intentions", ["marginalised", "stated"])
def test_tracker_plans_with_its_previous_stated_intention(intentions):
    """H > 1 on an ip model in the tracker: its recommendation is the brute force from its own ip state."""
    rng = np.random.default_rng(23)
    model = ip_model(rng)
    cm = CompiledModel.from_model(model)
    plan = L.Planning(3, schedule=("robot", "scooter"), p_robot_yield=0.4, intentions=intentions)
    tr = BeliefTracker(model, "tradeoff", 0.1, planning=plan)
    for step in range(8):
        tr.apply(Contributor("scooter"))
        intention = None if step % 3 == 2 else int(rng.integers(2))
        if intention is not None:
            tr.apply(RiderIntention(intention))
        want = brute_force_q(cm, tr.belief, "tradeoff", 0.1, intention, plan, tr.context)
        np.testing.assert_allclose(tr.recommend().expected_utility, want, rtol=0, atol=1e-12)
        tr.apply(ScooterAction(int(rng.integers(2))))
        tr.apply(Contributor("robot"))
        tr.apply(RobotAction(int(rng.integers(2))))
    assert tr.context != 0


def test_batched_rows_equal_single_beliefs():
    rng = np.random.default_rng(5)
    cm = CompiledModel.from_model(random_model(rng))
    plan = L.Planning(3, p_scooter=0.5, intentions="stated")
    bs = [random_belief(rng) for _ in range(7)]
    many = L.lookahead_utilities(
        cm, np.stack([b.wt for b in bs]), np.stack([b.wo for b in bs]), "tradeoff", 0.1, None, plan
    )
    for row, b in enumerate(bs):
        np.testing.assert_allclose(
            many[row], L.lookahead_utilities(cm, b.wt, b.wo, "tradeoff", 0.1, None, plan)[0], rtol=0, atol=1e-13
        )


def test_horizon_one_is_todays_recommendation_bit_for_bit():
    """The default planning must not change a single published number."""
    model = load_model(DEFAULT_MODEL)
    rng = np.random.default_rng(0)
    for objective, cost in (("wellbeing", 0.0), ("trust", 0.0), ("tradeoff", 0.1), ("tradeoff", 0.3)):
        plain = BeliefTracker(model, objective, cost)
        planned = BeliefTracker(model, objective, cost, planning=L.Planning(1))
        for _ in range(30):
            ev = [Contributor("scooter")]
            if rng.random() < 0.5:
                ev.append(RiderIntention(int(rng.integers(2))))
            for e in ev:
                plain.apply(e), planned.apply(e)
            r1, r2 = plain.recommend(), planned.recommend()
            assert r1.action == r2.action and (r1.expected_utility == r2.expected_utility).all()
            plain.apply(ScooterAction(r1.action)), planned.apply(ScooterAction(r2.action))
            if rng.random() < 0.5:
                for e in (Contributor("robot"), RobotAction(int(rng.integers(2)))):
                    plain.apply(e), planned.apply(e)


def test_tracker_uses_the_planning_horizon():
    model = load_model(DEFAULT_MODEL)
    cm = CompiledModel.from_model(model)
    plan = L.Planning(3, p_scooter=0.5)
    tr = BeliefTracker(model, "tradeoff", 0.2, planning=plan)
    tr.apply(Contributor("scooter"))
    want = L.lookahead_utilities(cm, tr.belief.wt, tr.belief.wo, "tradeoff", 0.2, None, plan)[0]
    np.testing.assert_allclose(tr.recommend().expected_utility, want, rtol=0, atol=1e-15)
    myopic = recommend(cm, tr.belief, "tradeoff", 0.2)
    assert tr.recommend().expected_utility[1] > myopic.expected_utility[1]  # later events add utility
    tr.set_planning(L.Planning(1))
    assert (tr.recommend().expected_utility == myopic.expected_utility).all()


def test_longer_horizons_never_lose_to_committing_early():
    """The planner's value is at least that of any fixed action sequence (open-loop plan)."""
    rng = np.random.default_rng(9)
    cm = CompiledModel.from_model(random_model(rng))
    plan = L.Planning(3, schedule=("scooter",))
    b = random_belief(rng)
    q = L.lookahead_utilities(cm, b.wt, b.wo, "wellbeing", 0.0, None, plan)[0]
    for seq in itertools.product((0, 1), repeat=3):
        x, total = b, 0.0
        for a in seq:
            x = B.scooter_step(cm, x, a, None)
            total += float(x.w @ BIN_VALUES)
        assert q[seq[0]] >= total - 1e-12


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"horizon": 0}, "horizon"),
        ({"horizon": 2.0}, "horizon"),
        ({"horizon": 99}, "horizon"),
        ({"p_scooter": 1.5}, "p_scooter"),
        ({"p_robot_yield": float("nan")}, "p_robot_yield"),
        ({"schedule": ("bike",)}, "schedule"),
        ({"intentions": "known"}, "intentions"),
    ],
)
def test_bad_planning_settings_are_refused_with_a_reason(kwargs, match):
    with pytest.raises(ValueError, match=match):
        L.Planning(**kwargs)


def test_schedule_text():
    assert L.parse_schedule("robot, scooter") == ("robot", "scooter")
    assert L.parse_schedule("") == ()
    with pytest.raises(ValueError, match="'bus'"):
        L.parse_schedule("robot,bus")


def test_the_shipped_models_plan_ahead():
    """Every shipped model runs wherever the paper's does: H = 3 in the tracker, from every ip state."""
    from wbt_ros.paths import SELECTED_MODEL

    for path in (DEFAULT_MODEL, SELECTED_MODEL):
        model = load_model(path)
        cm = CompiledModel.from_model(model)
        plan = L.Planning(3, schedule=("robot", "scooter"), intentions="stated")
        tr = BeliefTracker(model, "wellbeing", planning=plan)
        tr.scooter_event(0, intention=0)
        tr.apply(Contributor("scooter"))
        want = brute_force_q(cm, tr.belief, "wellbeing", 0.0, None, plan, tr.context)
        np.testing.assert_allclose(tr.recommend().expected_utility, want, rtol=0, atol=1e-12)
