"""Parsimonious CPD families, held-out selection, the previous-intention CPD in the engine and
the second shipped model."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("scipy", reason="scipy (optional group 'fit') is not installed")
pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")

from wbt_ros.engine import BeliefTracker  # noqa: E402 -- after the importorskips
from wbt_ros.fitting.crossval.metrics import per_fold_auc  # noqa: E402
from wbt_ros.fitting.data.event_arrays import EventArrays  # noqa: E402
from wbt_ros.fitting.data.synthetic import sample_event_log  # noqa: E402
from wbt_ros.fitting.estimators import families as FAM  # noqa: E402
from wbt_ros.fitting.estimators.family_tables import expand_table, fit_tables  # noqa: E402
from wbt_ros.fitting.estimators.parametric import parametric_for  # noqa: E402
from wbt_ros.fitting.evaluation.evaluate import EvaluationConfig, evaluate  # noqa: E402
from wbt_ros.fitting.selection import cpd_selection as SEL  # noqa: E402
from wbt_ros.model import load_model, random_model  # noqa: E402
from wbt_ros.model.definition import CPDSpec  # noqa: E402
from wbt_ros.model.model_file import ModelFileError, WBTModel, model_from_dict  # noqa: E402
from wbt_ros.paths import DEFAULT_MODEL, SELECTED_MODEL  # noqa: E402

W_SPEC = CPDSpec("w[k]", ("w[k-1]", "al[k]", "t[k]"))


def study_dir() -> Path | None:
    value = os.environ.get("WBT_STUDY_DATA")
    return Path(value) if value and (Path(value) / "main_survey_done.csv").is_file() else None


needs_study = pytest.mark.skipif(
    study_dir() is None, reason="study data not available: set $WBT_STUDY_DATA to the study2023 folder"
)


@pytest.mark.parametrize(
    "family", ["ordinal", "sticky", "sticky_var", "ordinal_cat", "sticky_cat", "sticky_cat_var", "sticky_stay_cat"]
)
def test_family_jacobian_matches_central_differences(family):
    model = parametric_for(W_SPEC, FAM.Candidate(family, W_SPEC.parents, "l2", 1.0))
    phi = np.random.default_rng(0).normal(0, 0.5, (2, model.n_params))
    p, jac = model.probs_and_jacobian(phi)
    assert np.allclose(p.sum(axis=1), 1.0)
    h = 1e-6
    for q in range(model.n_params):
        d = np.zeros_like(phi)
        d[:, q] = h
        num = (model.probs_and_jacobian(phi + d, False)[0] - model.probs_and_jacobian(phi - d, False)[0]) / (2 * h)
        assert np.abs(num - jac[..., q]).max() < 1e-7


@pytest.mark.parametrize(
    "family", ["ordinal", "sticky", "sticky_var", "ordinal_cat", "sticky_cat", "sticky_cat_var", "sticky_stay_cat"]
)
@pytest.mark.parametrize("parents", [W_SPEC.parents, ("w[k-1]",), ("w[k-1]", "t[k]")])
def test_local_scoring_terms_equal_the_full_jacobian_ones(family, parents):
    """The fit's gradient and Fisher information, formed in each configuration's local
    coordinates, equal J^T (n / p) and J^T diag(N_u / p) J of the full Jacobian (the solver
    they replaced) to rounding: the fits and so the selection do not change."""
    model = parametric_for(W_SPEC, FAM.Candidate(family, parents, "l2", 0.7))
    rng = np.random.default_rng(3)
    phi = rng.normal(0, 0.5, (3, model.n_params))
    counts = rng.integers(0, 6, (3, model.k, model.x.shape[0])).astype(float)
    n_u = counts.sum(axis=1)
    p, jac = model.probs_and_jacobian(phi)
    flat = np.moveaxis(jac, 3, 1).reshape(3, model.n_params, -1)  # (F, P, K*U)
    pen = model.penalty()
    grad = -(flat @ (counts / p).reshape(3, -1, 1))[:, :, 0] + pen * phi
    info = (flat * (n_u[:, None, :] / p).reshape(3, 1, -1)) @ flat.transpose(0, 2, 1) + np.diag(pen)
    got_grad, got_info = model.scoring_terms(phi, counts, n_u)
    assert np.abs(got_grad - grad).max() <= 1e-12 * np.abs(grad).max()
    assert np.abs(got_info - info).max() <= 1e-12 * np.abs(info).max()


def test_sticky_fit_recovers_the_generating_parameters():
    """Counts drawn from a known sticky ordinal CPD: penalised ML (tiny lam) finds it again."""
    rng = np.random.default_rng(1)
    cand = FAM.Candidate("sticky", W_SPEC.parents, "l2", 1e-3)
    model = parametric_for(W_SPEC, cand)
    truth = np.array([-2.0, 0.0, 0.0, 0.0, 0.0, 3.0, 0.5, 1.0, -0.8])[None, :]
    truth[0, 1:5] = np.log([0.8, 0.9, 1.0, 1.1])
    p, _ = model.probs_and_jacobian(truth, False)
    counts = np.stack([rng.multinomial(4000, p[0, :, u]) for u in range(p.shape[2])], axis=1)[None].astype(float)
    phi = model.fit(counts)
    assert np.abs(phi - truth).max() < 0.15
    fitted, _ = model.probs_and_jacobian(phi, False)
    assert np.abs(fitted - p).max() < 0.02


def test_compiled_tables_are_constant_along_dropped_parents_and_normalised():
    rng = np.random.default_rng(2)
    counts = rng.integers(0, 5, size=(3, int(np.prod(W_SPEC.tensor_shape)))).astype(float)
    for cand in (
        FAM.Candidate("ordinal", ("w[k-1]", "t[k]"), "l2", 1.0),
        FAM.Candidate("tabular", ("w[k-1]",), "bdeu", 5.0),
    ):
        tables, _ = fit_tables(counts, W_SPEC, cand)
        assert tables.shape == (3, *W_SPEC.tensor_shape)
        assert np.allclose(tables.sum(axis=1), 1.0)
        assert np.allclose(tables[:, :, :, 0, :], tables[:, :, :, 1, :])  # al dropped
    tables, _ = fit_tables(counts, W_SPEC, FAM.Candidate("tabular", ("w[k-1]",), "bdeu", 5.0))
    assert np.allclose(tables[:, :, :, :, 0], tables[:, :, :, :, 5])  # t[k] dropped too
    with pytest.raises(ValueError, match="sticky"):
        fit_tables(counts, W_SPEC, FAM.Candidate("sticky", ("al[k]",), "l2", 1.0))


def test_per_fold_auc_is_the_mean_of_the_folds_own_aucs():
    # within each fold the score ranks perfectly, but fold 1's scores sit below fold 0's
    p = np.array([0.9, 0.8, 0.1, 0.05, 0.5, 0.4, 0.02, 0.01])
    y = np.array([1, 1, 0, 0, 1, 1, 0, 0])
    fold = np.array([0, 0, 0, 0, 1, 1, 1, 1])
    assert per_fold_auc(p, y, fold) == 1.0
    from wbt_ros.fitting.crossval.metrics import auc

    assert auc(np.array([0.9, 0.1, 0.3, 0.2]), np.array([1, 1, 0, 0])) < 1.0


def _ip_model(rng) -> WBTModel:
    """A random model whose intention depends strongly on the previous stated intention."""
    model = random_model(rng)
    p_yield = np.empty((6, 3))
    p_yield[:, 0], p_yield[:, 1], p_yield[:, 2] = 0.6, 0.1, 0.95
    model.cpds["r_dbn"]["i[k]"] = np.stack([1 - p_yield, p_yield])
    return model


def test_tracker_uses_the_previous_stated_intention_and_keeps_it_in_checkpoints():
    rng = np.random.default_rng(3)
    model = _ip_model(rng)
    assert model.uses_previous_intention and model.schema_version == 2
    tracker = BeliefTracker(model)
    first = tracker.summary().p_intention_yield
    tracker.scooter_event(1, intention=1)
    after_yield = tracker.summary().p_intention_yield
    assert first == pytest.approx(0.6) and after_yield == pytest.approx(0.95)
    state = json.loads(json.dumps(tracker.state_dict()))
    assert state["previous_intention"] == 1
    other = BeliefTracker(model)
    other.load_state(state)
    assert other.recommend().expected_utility.tolist() == tracker.recommend().expected_utility.tolist()
    tracker.reset()
    assert tracker.previous_intention is None
    paper = BeliefTracker(load_model(DEFAULT_MODEL))
    paper.scooter_event(1, intention=1)
    assert "previous_intention" not in paper.state_dict()  # old checkpoint form for the paper's model


def test_engine_with_previous_intention_equals_pgmpy_on_the_unrolled_network():
    pytest.importorskip("pgmpy")
    from pgmpy.inference import VariableElimination

    from wbt_ros.model.pgmpy_export import unrolled_network

    rng = np.random.default_rng(4)
    model = _ip_model(rng)
    events = [("scooter", 1, 0), ("robot", 1, None), ("scooter", 0, 1), ("scooter", 1, None)]
    network = unrolled_network(model, [e[0] for e in events])
    tracker = BeliefTracker(model)
    evidence = {}
    last = None
    for k, (who, action, intention) in enumerate(events, start=1):
        if who == "robot":
            tracker.robot_action(action)
            evidence[f"aO_{k}"] = "yield" if action else "unyield"
        else:
            evidence[f"ip_{k}"] = "none" if last is None else ("yield" if last else "unyield")
            tracker.scooter_event(action, intention)
            evidence[f"aR_{k}"] = "yield" if action else "unyield"
            if intention is not None:
                evidence[f"i_{k}"] = "yield" if intention else "unyield"
                last = intention
        joint = VariableElimination(network).query([f"w_{k}", f"t_{k}"], evidence=dict(evidence), show_progress=False)
        ref = joint.values if joint.variables == [f"w_{k}", f"t_{k}"] else joint.values.T
        assert np.abs(ref.reshape(-1) - tracker.belief.wt).max() < 1e-9


def test_old_files_load_and_extensions_need_schema_2(tmp_path):
    doc = load_model(DEFAULT_MODEL).to_dict()
    assert doc["schema_version"] == 1
    model = _ip_model(np.random.default_rng(5))
    ext = model.to_dict()
    assert ext["schema_version"] == 2 and ext["cpds"]["r_dbn"]["i[k]"]["parents"] == ["w[k-1]", "ip[k]"]
    again = model_from_dict(json.loads(json.dumps(ext)))
    assert again.fingerprint() == model.fingerprint()
    ext["schema_version"] = 1
    with pytest.raises(ModelFileError, match="parents"):
        model_from_dict(ext)
    bad = load_model(DEFAULT_MODEL).to_dict()
    bad["schema_version"] = 2
    bad["cpds"]["r_dbn"]["w[k]"]["family"] = "sticky"
    with pytest.raises(ModelFileError, match="family"):
        model_from_dict(bad)


def test_shipped_selected_model_records_families_that_reproduce_its_tables():
    model = load_model(SELECTED_MODEL)
    choices = SEL.choices_from_model(model)
    assert set(choices) == {f"{s}/{spec.variable}" for s, _, spec in SEL.TARGETS}
    parametric = 0
    for section, _, spec in SEL.TARGETS:
        record = model.families[f"{section}/{spec.variable}"]
        if record["family"] in FAM.SHRUNK:
            # counts under a parametric prior mean: the record holds the mean's complete fit
            inner = FAM.shrink_inner(choices[f"{section}/{spec.variable}"])
            assert record["prior_mean"] == inner.as_dict()
            assert len(record["parameters"]["stay_logit"]) == parametric_for(spec, inner).n_stay
            continue
        if record["family"] == "tabular":  # count-based tables
            continue
        parametric += 1
        stored = model.spec(section, spec.variable)
        pm = parametric_for(stored, choices[f"{section}/{spec.variable}"])
        par = record["parameters"]
        theta = np.asarray(par["thresholds"])
        phi = np.concatenate([[theta[0]], np.log(np.diff(theta)), par["location"], par.get("stay_logit", [])])
        table, _ = pm.probs_and_jacobian(phi[None], False)
        full = expand_table(table, stored, choices[f"{section}/{spec.variable}"].parents)[0]
        assert np.abs(full - model.tensor(section, spec.variable)).max() < 1e-9
    assert parametric >= 3
    with pytest.raises(ValueError, match="family record"):
        SEL.choices_from_model(load_model(DEFAULT_MODEL))


def test_selected_pipeline_with_the_papers_candidates_reproduces_the_dbn_metrics():
    """The second-model path (batched family fits, ip-aware kernels) given the paper's own CPDs
    must score exactly what the DBN path scores: same folds, same events."""
    rng = np.random.default_rng(6)
    df = sample_event_log(random_model(rng), 60, rng)
    paper = {f"{s}/{spec.variable}": SEL.paper_candidate(s, spec) for s, _, spec in SEL.TARGETS}
    res = evaluate(df, EvaluationConfig(repeats=3, baselines=False, selected=paper))
    for setting in ("one_step", "open_loop"):
        for target, metrics in res[setting].items():
            for metric, value in metrics.items():
                assert res["selected"][setting][target][metric]["mean"] == pytest.approx(value["mean"], abs=1e-9)


def test_selection_prefers_a_sticky_family_on_sticky_data():
    """Riders whose answers mostly stay in their bin: the selection must find a sticky CPD for w."""
    rng = np.random.default_rng(7)
    model = random_model(rng)
    w = model.cpds["r_dbn"]["w[k]"]
    for prev in range(6):
        w[:, prev] = 0.3 * w[:, prev]
        w[prev, prev] += 0.7
    df = sample_event_log(model, 200, rng)
    ev = EventArrays.from_log(df)

    def only_w(spec):
        return [
            c
            for c in FAM.candidates_for(spec, penalties=(0.3,))
            if spec.variable != "w[k]" or c.parents == spec.parents
        ]

    sel = SEL.select(ev, repeats=2, candidates=only_w)
    best = {f"{c.section}/{c.spec.variable}": c.best for c in sel["cpds"]}
    assert best["r_dbn/w[k]"].family in FAM.STICKY + ("shrunk_sticky",)


@pytest.mark.filterwarnings("ignore::FutureWarning")
def test_fitted_utility_equals_pgmpy_bdeu_on_a_utility_column():
    pytest.importorskip("pgmpy")
    import pandas as pd
    from pgmpy.estimators import BayesianEstimator
    from pgmpy.models import DiscreteBayesianNetwork

    from wbt_ros.fitting.estimators.fitted_utility import smoothed_utility

    counts = np.array([3, 23, 71, 98, 86, 18])
    w = np.repeat(np.arange(6), counts)
    data = pd.DataFrame({"w": w, "U": w})
    net = DiscreteBayesianNetwork([("w", "U")])
    cpd = BayesianEstimator(net, data, state_names={"w": list(range(6)), "U": list(range(6))}).estimate_cpd(
        "U", prior_type="BDeu", equivalent_sample_size=20
    )
    expected = (np.arange(6) / 5.0) @ cpd.values  # E[U | w] with U's states worth 0, 0.2, ..., 1
    assert np.allclose(smoothed_utility(counts), expected, atol=1e-12)


@needs_study
def test_on_the_study_the_fitted_utility_reproduces_the_lowest_bin_exception():
    from wbt_ros.fitting.data.study_data import load_events
    from wbt_ros.fitting.estimators.fitted_utility import fitted_utility_facts

    ev = EventArrays.from_log(load_events(study_dir()))
    facts = fitted_utility_facts(load_model(DEFAULT_MODEL), ev)
    assert facts["identity"]["actions"] == ["yield"] * 6
    assert facts["ride0"]["actions"][0] == "unyield" and facts["ride0"]["actions"][1:] == ["yield"] * 5


@needs_study
def test_study_selected_model_beats_the_paper_cpds_held_out(tmp_path):
    from wbt_ros.cli import main

    out = tmp_path / "sel.yaml"
    table = tmp_path / "sel.json"
    assert main(["select", "--data", str(study_dir()), "--out", str(out), "--repeats", "2", "--table", str(table)]) == 0
    rows = json.loads(table.read_text())["rows"]
    chosen = [r for r in rows if r["chosen"]]
    assert len(chosen) == len(SEL.TARGETS)
    assert sum(r["delta_vs_paper"] for r in chosen) > 100.0  # nats per repeat
    model = load_model(out)
    assert model.uses_previous_intention or model.families["r_dbn/i[k]"]["parents"] == ["ip[k]"]
    assert main(["select", "--data", str(study_dir()), "--out", str(out), "--repeats", "2"]) == 2  # no overwrite


def test_w_cpds_are_scored_with_t_marginalised_and_predictive_tables_are_distributions():
    rng = np.random.default_rng(8)
    df = sample_event_log(random_model(rng), 80, rng)
    ev = EventArrays.from_log(df)

    def few(spec):
        return [
            FAM.Candidate("tabular", spec.parents, "bdeu", 20.0),
            FAM.Candidate("ordinal", spec.parents, "l2", 1.0),
        ]

    sel = SEL.select(ev, repeats=1, candidates=few)
    crit = {f"{c.section}/{c.spec.variable}": c.criterion for c in sel["cpds"]}
    assert crit["r_dbn/w[k]"] == crit["o_dbn/w[k]"] == "predictive"
    assert crit["r_dbn/t[k]"] == crit["r_dbn/i[k]"] == "cpd"
    w = next(c for c in sel["cpds"] if c.section == "r_dbn" and c.spec.variable == "w[k]")
    assert set(w.cpd_scores) == {row[0] for row in w.scores}
    t_tab = rng.dirichlet(np.ones(6), size=(2, 6, 2, 2)).transpose(0, 4, 1, 2, 3)  # (F, t', t, aR, al)
    w_tab = rng.dirichlet(np.ones(6), size=(2, 6, 2, 6)).transpose(0, 4, 1, 2, 3)  # (F, w', w, al, t')
    pred = SEL.predictive_w(t_tab, w_tab, "r_dbn")
    assert pred.shape == (2, 6, 6, 6, 2, 2) and np.allclose(pred.sum(axis=1), 1.0)


@pytest.mark.parametrize("family", ["ordinal", "sticky", "sticky_var", "sticky_cat_var", "sticky_stay_cat"])
def test_exact_information_is_the_derivative_of_the_gradient(family):
    """The Newton fit's matrix (``exact``) is the objective's Hessian: central differences of the
    gradient agree to 1e-7 of its scale (Fisher's information would be off by O(1))."""
    model = parametric_for(W_SPEC, FAM.Candidate(family, W_SPEC.parents, "l2", 0.7))
    rng = np.random.default_rng(4)
    phi = rng.normal(0, 0.5, (2, model.n_params))
    counts = rng.integers(0, 6, (2, model.k, model.x.shape[0])).astype(float)
    n_u = counts.sum(axis=1)
    _, hess = model.scoring_terms(phi, counts, n_u, exact=True)
    num = np.empty_like(hess)
    for q in range(model.n_params):
        d = np.zeros(model.n_params)
        d[q] = 1e-6
        num[:, :, q] = (
            model.scoring_terms(phi + d, counts, n_u)[0] - model.scoring_terms(phi - d, counts, n_u)[0]
        ) / 2e-6
    assert np.abs(num - hess).max() <= 1e-7 * np.abs(hess).max()
    assert np.abs(model.scoring_terms(phi, counts, n_u)[1] - hess).max() > 1e-3 * np.abs(hess).max()


def _fisher_scoring(model, counts, phi, max_iter):
    """The solver the Newton fit replaced: Fisher scoring with backtracking (the reference)."""
    phi = phi.copy()
    n_u = counts.sum(axis=1)
    value = model.objective(phi, counts)
    for _ in range(max_iter):
        grad, info = model.scoring_terms(phi, counts, n_u)
        step = np.linalg.solve(info, grad[..., None])[..., 0]
        t = np.ones(len(phi))
        while True:
            trial = phi - t[:, None] * step
            new = model.objective(trial, counts)
            bad = (new > value) & (t >= 1e-8)
            if not bad.any():
                break
            t[bad] *= 0.5
        phi, value = trial, np.minimum(new, value)
    return phi


@pytest.mark.parametrize("family,n_folds", [("sticky_var", 16), ("sticky_stay_cat", 16), ("sticky_cat_var", 40)])
def test_newton_fit_reaches_the_fisher_scoring_optimum(family, n_folds):
    """On folds of study-sized sparse counts far from the family, the fit at the selection's
    tolerance (``FIT_TOL``) ends no higher than ``FIT_TOL`` x |objective| above where Fisher
    scoring (the solver it replaced) gets in 200 steps: the same local optimum.  (Fold 13 of the
    40 has two; Newton from the start, without the Fisher phase, took the one 0.92 nats worse.)"""
    from wbt_ros.fitting.estimators.family_tables import FIT_TOL

    model = parametric_for(W_SPEC, FAM.Candidate(family, W_SPEC.parents, "l2", 0.03))
    rng = np.random.default_rng(5)
    truth = rng.dirichlet(np.ones(6) * 0.7, size=model.x.shape[0]).T  # (K, U)
    n = rng.poisson(8.0, size=(n_folds, model.x.shape[0])) * (rng.random((n_folds, model.x.shape[0])) < 0.7)
    counts = np.stack([[rng.multinomial(m, truth[:, u]) for u, m in enumerate(row)] for row in n])
    counts = counts.transpose(0, 2, 1).astype(float)
    start = model.initial(counts)
    newton = model.objective(model.fit(counts, start, tol=FIT_TOL), counts)
    reference = model.objective(_fisher_scoring(model, counts, start, 200), counts)
    assert np.all(newton - reference <= FIT_TOL * np.abs(reference)), newton - reference
