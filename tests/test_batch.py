"""The batched filter equals BeliefTracker trip by trip (random models, random sequences)."""

import numpy as np
import pytest

from wbt_ros.engine import BeliefTracker, CompiledModel, ReportLikelihood
from wbt_ros.engine import batch as BT
from wbt_ros.engine.events import Contributor, RiderIntention, RiderReport, RobotAction, ScooterAction
from wbt_ros.model import load_model
from wbt_ros.model.model_file import random_model
from wbt_ros.paths import DEFAULT_MODEL, SELECTED_MODEL


def random_trips(rng, n, k_max, p_report=0.2, p_intention=0.5):
    kind = rng.choice([BT.ROBOT, BT.SCOOTER, BT.REPORT], size=(n, k_max), p=[0.4, 0.4, 0.2])
    kind[:, 0] = np.where(kind[:, 0] == BT.REPORT, BT.ROBOT, kind[:, 0])
    lengths = rng.integers(1, k_max + 1, size=n)
    kind[np.arange(k_max)[None, :] >= lengths[:, None]] = BT.PAD
    action = rng.integers(0, 2, size=(n, k_max))
    intention = np.where(rng.random((n, k_max)) < p_intention, rng.integers(0, 2, size=(n, k_max)), -1)
    rw = np.where(rng.random((n, k_max)) < 0.8, rng.uniform(1, 7, size=(n, k_max)), np.nan)
    rt = np.where(np.isnan(rw) | (rng.random((n, k_max)) < 0.5), rng.uniform(1, 7, size=(n, k_max)), np.nan)
    return BT.TripEvents.build(kind, action, intention, rw, rt)


def tracker_run(model, ev, row, objective, cost, sd):
    tr = BeliefTracker(model, objective, cost, ReportLikelihood(sd))
    means, eus = [], []
    for k in range(ev.shape[1]):
        kind = ev.kind[row, k]
        if kind == BT.PAD:
            break
        if kind == BT.ROBOT:
            tr.apply(Contributor("robot"))
            tr.apply(RobotAction(int(ev.action[row, k])))
        elif kind == BT.SCOOTER:
            tr.apply(Contributor("scooter"))
            if ev.intention[row, k] >= 0:
                tr.apply(RiderIntention(int(ev.intention[row, k])))
            eus.append((k, tr.recommend().expected_utility))
            tr.apply(ScooterAction(int(ev.action[row, k])))
        else:
            w, t = ev.report_w[row, k], ev.report_t[row, k]
            tr.apply(RiderReport(None if np.isnan(w) else float(w), None if np.isnan(t) else float(t)))
        s = tr.summary()
        means.append((s.mean_w, s.mean_t, s.mean_wo))
    return tr, means, eus


def ip_model(rng, concentration=0.7):
    """A random model whose intention depends on the previous stated intention (schema 2)."""
    model = random_model(rng, concentration=concentration)
    model.cpds["r_dbn"]["i[k]"] = rng.dirichlet(np.full(2, concentration), size=(6, 3)).transpose(2, 0, 1)
    return model


def model_for(seed, rng):
    """Seed 0: the paper's model; 1-3 random; 4-5 random with ip; 6 the shipped selected model."""
    if seed == 0:
        return load_model(DEFAULT_MODEL)
    if seed == 6:
        return load_model(SELECTED_MODEL)
    return ip_model(rng) if seed in (4, 5) else random_model(rng, concentration=0.7)


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, 5, 6])
@pytest.mark.parametrize("objective,cost", [("wellbeing", 0.0), ("trust", 0.0), ("tradeoff", 0.13)])
def test_batched_filter_equals_belief_tracker_per_trip(seed, objective, cost):
    rng = np.random.default_rng(seed)
    model = model_for(seed, rng)
    cm = CompiledModel.from_model(model)
    sd = [0.5, 0.0, 1.3, 0.5, 0.7, 0.0, 0.5][seed]
    ev = random_trips(rng, 40, 12)
    if sd == 0.0:  # exact reports may contradict each other: at most one report per trip
        rep = ev.kind == BT.REPORT
        later = np.cumsum(rep, axis=1) > 1
        kind = np.where(rep & later, BT.ROBOT, ev.kind)
        ev = BT.TripEvents.build(kind, ev.action, ev.intention, ev.report_w, ev.report_t)
    out = BT.filter_trips(cm, ev, objective, cost, ReportLikelihood(sd))
    for row in range(ev.shape[0]):
        tr, means, eus = tracker_run(model, ev, row, objective, cost, sd)
        np.testing.assert_allclose(out.wt[row], tr.belief.wt, rtol=0, atol=1e-12)
        np.testing.assert_allclose(out.wo[row], tr.belief.wo, rtol=0, atol=1e-12)
        assert out.context[row] == (tr.context if cm.uses_previous_intention else 0)
        got = np.stack([out.mean_w[row], out.mean_t[row], out.mean_wo[row]], axis=1)[: len(means)]
        np.testing.assert_allclose(got, np.array(means), rtol=0, atol=1e-12)
        assert np.isnan(out.mean_w[row, len(means) :]).all()
        for k, eu in eus:
            np.testing.assert_allclose(out.eu[row, k], eu, rtol=0, atol=1e-12)
            assert out.recommended[row, k] == (1 if eu[1] >= eu[0] else 0)


def test_partitions_concatenate_to_the_whole_run():
    """What a distributed map (Dask map_partitions, a process pool) relies on."""
    rng = np.random.default_rng(7)
    cm = CompiledModel.from_model(random_model(rng))
    ev = random_trips(rng, 101, 9)
    whole = BT.filter_trips(cm, ev, "tradeoff", 0.2)
    parts = [BT.filter_trips(cm, ev.take(idx), "tradeoff", 0.2) for idx in np.array_split(np.arange(101), 4)]
    for field in ("mean_w", "mean_t", "mean_wo", "eu", "wt", "wo", "context"):
        # to rounding only: BLAS may block a product differently for another number of rows
        np.testing.assert_allclose(
            np.concatenate([getattr(p, field) for p in parts]), getattr(whole, field), rtol=0, atol=1e-14
        )


def test_perturbing_one_cpd_breaks_the_equality():
    rng = np.random.default_rng(3)
    model = random_model(rng)
    other = random_model(np.random.default_rng(4))
    ev = random_trips(rng, 20, 8, p_report=0.0)
    a = BT.filter_trips(CompiledModel.from_model(model), ev)
    b = BT.filter_trips(CompiledModel.from_model(other), ev)
    assert np.abs(a.wt - b.wt).max() > 1e-3


def test_bad_encodings_are_refused_with_a_reason():
    with pytest.raises(ValueError, match="kind entries"):
        BT.TripEvents.build([[5]])
    with pytest.raises(ValueError, match="action 0"):
        BT.TripEvents.build([[BT.ROBOT]], action=[[2]])
    with pytest.raises(ValueError, match="neither"):
        BT.TripEvents.build([[BT.REPORT]])
    with pytest.raises(ValueError, match="1..7"):
        BT.TripEvents.build([[BT.REPORT]], report_w=[[9.0]])


def test_contradicting_exact_reports_name_the_trip():
    cm = CompiledModel.from_model(load_model(DEFAULT_MODEL))
    ev = BT.TripEvents.build([[BT.REPORT, BT.REPORT], [BT.REPORT, BT.REPORT]], report_w=[[1.0, 7.0], [4.0, 4.0]])
    with pytest.raises(BT.BatchEvidenceError, match=r"trip\(s\) \[0\]"):
        BT.filter_trips(cm, ev, report_likelihood=ReportLikelihood(0.0))


def test_batched_steps_with_a_previous_intention_equal_the_trackers_steps():
    """condition_on_intention, scooter_step, expected_utilities and next_context per row, ip states 0..2."""
    from wbt_ros.engine import belief as B
    from wbt_ros.engine.decision import expected_utilities

    rng = np.random.default_rng(31)
    cm = CompiledModel.from_model(ip_model(rng))
    n = 30
    wt, wo = rng.dirichlet(np.ones(36), size=n), rng.dirichlet(np.ones(6), size=n)
    ctx, inten, act = rng.integers(0, 3, n), rng.integers(-1, 2, n), rng.integers(0, 2, n)
    b = BT.condition_on_intention(cm, wt, inten, ctx)
    eu = BT.expected_utilities(cm, b, wo, "tradeoff", 0.2, inten, None, ctx)
    nwt, nwo = BT.scooter_step(cm, b, wo, act, inten, None, ctx)
    after = BT.next_context(cm, ctx, inten)
    for r in range(n):
        i = None if inten[r] < 0 else int(inten[r])
        one = B.Belief(wt[r], wo[r])
        if i is not None:
            one = B.condition_on_intention(cm, one, i, int(ctx[r]))
        np.testing.assert_allclose(b[r], one.wt, rtol=0, atol=1e-15)
        np.testing.assert_allclose(eu[r], expected_utilities(cm, one, "tradeoff", 0.2, i, int(ctx[r])), atol=1e-15)
        step = B.scooter_step(cm, one, int(act[r]), i, int(ctx[r]))
        np.testing.assert_allclose(nwt[r], step.wt, rtol=0, atol=1e-15)
        np.testing.assert_allclose(nwo[r], step.wo, rtol=0, atol=1e-15)
        assert after[r] == (ctx[r] if i is None else i + 1)
    paper = CompiledModel.from_model(load_model(DEFAULT_MODEL))
    assert (BT.next_context(paper, ctx, inten) == 0).all()  # one context: the paper's products unchanged


def test_a_start_context_is_the_trips_previous_intention():
    """filter_trips from (wt, wo, ip) equals the tracker that has seen that intention stated."""
    rng = np.random.default_rng(8)
    model = ip_model(rng)
    cm = CompiledModel.from_model(model)
    ev = BT.TripEvents.build([[BT.SCOOTER, BT.ROBOT, BT.SCOOTER]], [[1, 0, 0]], [[-1, -1, 1]])
    tr = BeliefTracker(model)
    tr.scooter_event(0, intention=1)  # ip = yield
    start = (tr.belief.wt[None], tr.belief.wo[None], np.array([tr.context]))
    out = BT.filter_trips(cm, ev, start=start)
    tr2, _, eus = tracker_run(model, ev, 0, "wellbeing", 0.0, 0.5)
    for e in (Contributor("scooter"), ScooterAction(1), Contributor("robot"), RobotAction(0)):
        tr.apply(e)
    tr.apply(Contributor("scooter"))
    tr.apply(RiderIntention(1))
    np.testing.assert_allclose(out.eu[0, 2], tr.recommend().expected_utility, rtol=0, atol=1e-12)
    assert not np.allclose(out.eu[0, 2], eus[-1][1])  # from "none" it differs: the start context counts
    with pytest.raises(ValueError, match="start context"):
        BT.filter_trips(cm, ev, start=(*start[:2], np.array([3])))


@pytest.mark.parametrize("path", [DEFAULT_MODEL, SELECTED_MODEL])
@pytest.mark.parametrize("objective,cost", [("wellbeing", 0.0), ("trust", 0.0), ("tradeoff", 0.13)])
def test_one_expected_utility_core_serves_the_tracker_the_batch_and_per_row_evidence(path, objective, cost):
    """The single-belief EU is the batched core on one row, bit for bit; rows with their own
    intention and ip context equal the core run on each row alone (the same columns picked; a
    BLAS product over 12 rows may round its sums otherwise than over one, hence 1e-14)."""
    from wbt_ros.engine.belief import Belief
    from wbt_ros.engine.decision import expected_utilities as single

    cm = CompiledModel.from_model(load_model(path))
    rng = np.random.default_rng(7)
    wt = rng.dirichlet(np.ones(36), size=12)
    wo = rng.dirichlet(np.ones(6), size=12)
    intention = rng.integers(-1, 2, size=12)
    context = rng.integers(0, 3, size=12)
    rows = BT.expected_utilities(cm, wt, wo, objective, cost, intention, None, context)
    for r in range(12):
        i, c = int(intention[r]), int(context[r])
        alone = BT.expected_utilities(cm, wt[r : r + 1], wo[r : r + 1], objective, cost, i, None, c)[0]
        assert np.allclose(rows[r], alone, rtol=1e-14, atol=0)
        b = Belief(wt[r], wo[r])
        assert single(cm, b, objective, cost, None if i < 0 else i, c).tolist() == alone.tolist()
    if not cm.uses_previous_intention:  # a model whose intention ignores ip: every context is context 0
        assert np.array_equal(rows, BT.expected_utilities(cm, wt, wo, objective, cost, intention))


@pytest.mark.parametrize("model", ["paper", "ip"])
def test_the_single_recommendations_utilities_are_the_cores_one_row_bit_for_bit(model):
    """The core's one-belief form (the tracker's recommendation) against its batched form's row."""
    from wbt_ros.engine.expected_utility import expected_utilities

    rng = np.random.default_rng(41)
    cm = CompiledModel.from_model(load_model(DEFAULT_MODEL) if model == "paper" else ip_model(rng))
    for k in range(600):
        wt, wo = rng.dirichlet(np.full(36, rng.uniform(0.05, 3))), rng.dirichlet(np.ones(6))
        objective, cost = ("wellbeing", "trust", "tradeoff")[k % 3], (0, 0.1, 0.3, float(rng.uniform(0, 2)))[k % 4]
        intention, context = (None, 0, 1)[(k // 3) % 3], (None, 1, 2)[(k // 9) % 3]
        core = expected_utilities(cm, wt[None], wo[None], objective, cost, intention, None, context)[0]
        row = expected_utilities(cm, wt, wo, objective, cost, intention, None, context)
        assert (row.dtype, row.shape, row.tobytes()) == (core.dtype, core.shape, core.tobytes())


def test_a_recommendation_is_the_record_its_init_would_build():
    """``decision.recommend`` fills the frozen record without its ``__init__``: the same fields,
    ``repr``, pickle and frozenness as ``Recommendation(...)`` of the same values."""
    import dataclasses
    import pickle

    from wbt_ros.engine.belief import Belief
    from wbt_ros.engine.decision import Recommendation, best_action, expected_utilities, recommend

    rng = np.random.default_rng(43)
    cm = CompiledModel.from_model(load_model(DEFAULT_MODEL))
    for k in range(60):
        b = Belief(rng.dirichlet(np.ones(36)), rng.dirichlet(np.ones(6)))
        objective, cost, intention = ("wellbeing", "trust", "tradeoff")[k % 3], (0, 0.1, 2)[k % 3], (None, 0, 1)[k % 3]
        got = recommend(cm, b, objective, cost, intention)
        eu = expected_utilities(cm, b, objective, cost, intention)
        want = Recommendation(objective, float(cost), eu, best_action(eu), intention is not None)
        assert repr(got) == repr(want) and pickle.dumps(got) == pickle.dumps(want)
        assert got.expected_utility.tobytes() == want.expected_utility.tobytes()
        assert vars(got).keys() == vars(want).keys() and got.action_name == want.action_name
        with pytest.raises(dataclasses.FrozenInstanceError):
            got.action = 0  # type: ignore[misc]
