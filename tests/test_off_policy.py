"""Off-policy evaluation: unbiased on data whose truth is known; the study's own policy is the logged mean."""

import json
import os

import numpy as np
import pytest

pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")

from wbt_ros.cli import main
from wbt_ros.engine import CompiledModel
from wbt_ros.engine.events import Contributor, RiderIntention
from wbt_ros.fitting.data.synthetic import sample_event_log
from wbt_ros.fitting.off_policy.config import OPEConfig
from wbt_ros.fitting.off_policy.decisions import decisions_of
from wbt_ros.fitting.off_policy.estimates import evaluate_policies
from wbt_ros.fitting.off_policy.outcome import outcome_model
from wbt_ros.model import load_model
from wbt_ros.model.definition import BIN_VALUES
from wbt_ros.paths import DEFAULT_MODEL, study_data_dir

STUDY = study_data_dir(None)
needs_study = pytest.mark.skipif(
    STUDY is None or not os.path.isdir(STUDY), reason="study data not available (set WBT_STUDY_DATA)"
)


@pytest.fixture(scope="module")
def synthetic():
    model = load_model(DEFAULT_MODEL)
    df = sample_event_log(model, 4000, np.random.default_rng(11), validate=False)
    res = evaluate_policies(
        df,
        None,
        OPEConfig(bootstrap=200, seed=1),
        policies=("always-yield", "always-unyield", "follow-intention", "study-random"),
    )
    return model, df, res


def test_estimates_recover_the_true_policy_value_on_data_from_a_known_model(synthetic):
    model, df, res = synthetic
    dec, _ = decisions_of(df)
    cm = CompiledModel.from_model(model)
    q = outcome_model(cm, dec, np.arange(len(dec.trip)), np.zeros((len(dec.trip), 36)))
    chosen = {
        "always-yield": np.ones(len(dec.trip), int),
        "always-unyield": np.zeros(len(dec.trip), int),
        "follow-intention": dec.intention,
    }
    for name, a in chosen.items():
        for outcome in ("wellbeing", "trust"):
            truth = q[outcome][np.arange(len(a)), a].mean()  # E[Y | measured past, a = pi(h)] under the true model
            est = res["policies"][name]["per_decision"][outcome]
            for estimator in ("is", "wis", "dr"):
                assert abs(est[estimator]["mean"] - truth) < 0.02, (name, outcome, estimator, est[estimator], truth)
            assert est["dr"]["ci_low"] - 0.01 <= truth <= est["dr"]["ci_high"] + 0.01


def test_the_logged_policy_is_the_logged_mean(synthetic):
    _, df, res = synthetic
    dec, _ = decisions_of(df)
    mean_w = BIN_VALUES[dec.y_w].mean()
    r = res["policies"]["study-random"]
    assert r["per_decision"]["wellbeing"]["is"]["mean"] == pytest.approx(mean_w, abs=1e-12)
    assert r["effective_sample_size"] == pytest.approx(len(dec.trip))
    assert r["vs_study_random"]["per_decision_dr"]["wellbeing"]["mean"] == 0.0


def test_trip_end_weights_need_both_decisions_to_match(synthetic):
    _, df, res = synthetic
    dec, _ = decisions_of(df)
    both_yield = np.bincount(dec.trip, weights=(dec.action == 1).astype(float)) == 2
    ess = res["policies"]["always-yield"]["trip_end"]["effective_sample_size"]
    assert ess == pytest.approx(both_yield.sum())  # weights 0 or 4: ESS = riders with both logged yields


@needs_study
def test_study_off_policy_runs_held_out_and_is_json_ready():
    from wbt_ros.fitting.data.study_data import load_events

    res = evaluate_policies(load_events(STUDY), load_model(DEFAULT_MODEL), OPEConfig(bootstrap=100))
    assert res["meta"]["riders"] == 299 and res["meta"]["decisions"] == 598
    json.dumps(res)
    for r in res["policies"].values():
        for e in (r["per_decision"]["wellbeing"]["dr"], r["trip_end"]["trust"]["wis"]):
            assert e["ci_low"] <= e["mean"] <= e["ci_high"]


@needs_study
def test_cli_off_policy(tmp_path, capsys):
    out = tmp_path / "ope.json"
    assert main(["off-policy", "--data", str(STUDY), "--bootstrap", "50", "--json", str(out)]) == 0
    assert "study-random" in capsys.readouterr().out and json.loads(out.read_text())["meta"]["folds"] == 5
    assert main(["off-policy", "--data", str(STUDY), "--json", str(out)]) == 2
    assert main(["off-policy", "--data", str(STUDY), "--propensity", "1.0"]) == 2
    assert "--propensity" in capsys.readouterr().err


def test_sequential_doubly_robust_trip_end_recovers_the_true_value(synthetic):
    """Truth: the true model rolled from each rider's measured state through both decisions."""
    from wbt_ros.engine import batch
    from wbt_ros.fitting.off_policy.decisions import log_arrays
    from wbt_ros.fitting.off_policy.policies import policy_probability
    from wbt_ros.fitting.off_policy.trip import _Trip

    model, df, res = synthetic
    cm = CompiledModel.from_model(model)
    _, kind, action, intention, w, t = log_arrays(df)
    for name in ("always-yield", "always-unyield", "follow-intention"):
        pi = policy_probability(name, cm, OPEConfig())
        truth = []
        for r in range(kind.shape[0]):
            ks = np.flatnonzero(kind[r] == batch.SCOOTER)
            trip = _Trip(cm, pi, kind[r], action[r], intention[r], ks)
            s = np.zeros(36)
            s[w[r, ks[0] - 1] * 6 + t[r, ks[0] - 1]] = 1.0
            wt, wo = trip.node_belief_before(0)
            i = int(intention[r, ks[0]])
            py = trip.p_yield(wt, wo, i)
            truth.append(py * trip.q(0, s, wt, wo, i, 1) + (1 - py) * trip.q(0, s, wt, wo, i, 0))
        truth = np.mean(truth, axis=0)
        for n, outcome in enumerate(("wellbeing", "trust")):
            est = res["policies"][name]["trip_end"][outcome]
            assert abs(est["dr"]["mean"] - truth[n]) < 0.02, (name, outcome, est["dr"], truth[n])
            assert abs(est["wis"]["mean"] - truth[n]) < 0.03, (name, outcome, est["wis"], truth[n])
            # DR uses the model where IS only reweights: its interval is the narrower
            assert est["dr"]["ci_high"] - est["dr"]["ci_low"] < est["is"]["ci_high"] - est["is"]["ci_low"]


def _ip_model(seed):
    from wbt_ros.model.model_file import random_model

    rng = np.random.default_rng(seed)
    model = random_model(rng, concentration=0.7)
    model.cpds["r_dbn"]["i[k]"] = rng.dirichlet(np.full(2, 0.7), size=(6, 3)).transpose(2, 0, 1)
    assert model.uses_previous_intention
    return model


def test_off_policy_paths_carry_the_previous_stated_intention(synthetic):
    """Node beliefs, the outcome model and the policies' inputs of a model with ip equal the tracker's."""
    from wbt_ros.engine import BeliefTracker
    from wbt_ros.engine import belief as B
    from wbt_ros.engine.decision import expected_utilities
    from wbt_ros.fitting.off_policy.decisions import model_contexts
    from wbt_ros.fitting.off_policy.outcome import node_beliefs

    _, df, _ = synthetic
    df = df[df["participant"].isin(df["participant"].unique()[:40])]
    model = _ip_model(3)
    cm = CompiledModel.from_model(model)
    dec, (kind, action, intention) = decisions_of(df)
    wt, wo = node_beliefs(cm, kind, action, intention, dec)
    ctx = model_contexts(cm, dec)
    assert (ctx > 0).any()
    q = outcome_model(cm, dec, np.arange(len(dec.trip)), wt)
    for j in range(len(dec.trip)):
        r, k = dec.trip[j], dec.k[j]
        tr = BeliefTracker(model)
        for kk in range(k + 1):
            if kind[r, kk] == 1:
                tr.robot_action(int(action[r, kk]))
            elif kind[r, kk] == 2 and kk < k:
                tr.scooter_event(int(action[r, kk]), None if intention[r, kk] < 0 else int(intention[r, kk]))
        assert tr.context == ctx[j]
        i = None if intention[r, k] < 0 else int(intention[r, k])
        tr.apply(Contributor("scooter"))
        if i is not None:
            tr.apply(RiderIntention(i))
        np.testing.assert_allclose(wt[j], tr.belief.wt, rtol=0, atol=1e-12)
        np.testing.assert_allclose(wo[j], tr.belief.wo, rtol=0, atol=1e-12)
        if dec.w_prev[j] >= 0 and dec.t_prev[j] >= 0:
            s = np.zeros(36)
            s[dec.w_prev[j] * 6 + dec.t_prev[j]] = 1.0
            b = B.Belief(s, wo[j])
            if i is not None:
                b = B.condition_on_intention(cm, b, i, int(ctx[j]))
            want = expected_utilities(cm, b, "wellbeing", 0.0, i, int(ctx[j]))
            np.testing.assert_allclose(q["wellbeing"][j], want, rtol=0, atol=1e-12)


def test_trip_end_model_of_an_ip_model_rolls_the_intention_forward_with_its_context(synthetic):
    """_Trip.q for always-yield on a two-decision trip against the belief steps by hand."""
    from wbt_ros.engine import batch
    from wbt_ros.engine import belief as B
    from wbt_ros.fitting.off_policy.decisions import log_arrays
    from wbt_ros.fitting.off_policy.policies import policy_probability
    from wbt_ros.fitting.off_policy.trip import _Trip

    _, df, _ = synthetic
    model = _ip_model(4)
    cm = CompiledModel.from_model(model)
    _, kind, action, intention, w, t = log_arrays(df)
    pi = policy_probability("always-yield", cm, OPEConfig())
    checked = 0
    for r in range(30):
        ks = np.flatnonzero(kind[r] == batch.SCOOTER)
        if len(ks) != 2 or intention[r, ks[0]] < 0 or intention[r, ks[1]] < 0:
            continue
        trip = _Trip(cm, pi, kind[r], action[r], intention[r], ks)
        s = np.random.default_rng(r).dirichlet(np.ones(36))
        wt, wo = trip.node_belief_before(0)
        i0 = int(intention[r, ks[0]])
        got = trip.q(0, s, wt, wo, i0, 1)
        x = B.scooter_step(cm, B.condition_on_intention(cm, B.Belief(s, wo[0]), i0, 0), 1, i0, 0)
        for k in range(ks[0] + 1, ks[1]):
            x = B.robot_step(cm, x, int(action[r, k]))
        ctx1 = i0 + 1
        want = np.zeros(2)
        for i1 in (0, 1):
            p = B.p_intention_yield(cm, x, ctx1) if i1 == 1 else 1 - B.p_intention_yield(cm, x, ctx1)
            y = B.scooter_step(cm, B.condition_on_intention(cm, x, i1, ctx1), 1, i1, ctx1)
            want += p * np.array([y.w @ BIN_VALUES, y.t @ BIN_VALUES])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        checked += 1
    assert checked > 5


def test_the_held_out_folds_refit_the_chosen_models_families():
    """`wbt off-policy --model params/selected_model.yaml` scores the held-out rows with that model's
    families refitted on the training riders, not with a count fit."""
    from wbt_ros.fitting.data.synthetic import sample_event_log
    from wbt_ros.fitting.off_policy.estimates import _fold_fitter
    from wbt_ros.paths import SELECTED_MODEL

    log = sample_event_log(load_model(DEFAULT_MODEL), 30, np.random.default_rng(0))
    selected = load_model(SELECTED_MODEL)
    fitted = _fold_fitter(selected, OPEConfig())(log)
    assert {k: v["family"] for k, v in fitted.families.items()} == {
        k: v["family"] for k, v in selected.families.items()
    }
    assert not _fold_fitter(load_model(DEFAULT_MODEL), OPEConfig())(log).families
    res = evaluate_policies(log, selected, OPEConfig(bootstrap=20, folds=2), policies=["cim-wellbeing", "study-random"])
    assert res["meta"]["fold_models"] == "the shipped model's families, refitted"
