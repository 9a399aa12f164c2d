"""Cross-validation: grouped folds, count refits pinned to the fitting code, engine-equal
predictions, known answers on synthetic data, the JSON contract and the real study."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")
pytest.importorskip("pgmpy", reason="pgmpy (optional group 'fit') is not installed")
import pandas as pd  # noqa: E402 -- after the importorskip

from fold_reference import model_from_counts
from wbt_ros.cli import main
from wbt_ros.engine import BeliefTracker, CompiledModel
from wbt_ros.engine import belief as B
from wbt_ros.fitting.crossval import metrics as M
from wbt_ros.fitting.crossval.fold_models import count_layout
from wbt_ros.fitting.crossval.folds import grouped_folds
from wbt_ros.fitting.crossval.one_step import one_step
from wbt_ros.fitting.crossval.open_loop import open_loop
from wbt_ros.fitting.crossval.predictions import ScoredRows
from wbt_ros.fitting.data.event_arrays import EventArrays
from wbt_ros.fitting.data.event_log import write_event_log
from wbt_ros.fitting.data.synthetic import sample_event_log
from wbt_ros.fitting.estimators.fit import fit_counts, log_likelihood
from wbt_ros.fitting.estimators.structures import O_DBN, R_DBN, Prior, count_matrix, loglik_from_counts
from wbt_ros.fitting.evaluation.evaluate import DOCUMENTED_KEYS, EvaluationConfig, evaluate
from wbt_ros.model import load_model, random_model
from wbt_ros.paths import DEFAULT_MODEL, REPO_ROOT
from wbt_ros.riders.counts import PERSONALISED_CPDS


def study_dir() -> Path | None:
    value = os.environ.get("WBT_STUDY_DATA")
    return Path(value) if value and (Path(value) / "main_survey_done.csv").is_file() else None


needs_study = pytest.mark.skipif(
    study_dir() is None, reason="study data not available: set $WBT_STUDY_DATA to the study2023 folder"
)


def with_gaps(df: pd.DataFrame, rng: np.random.Generator, share: float = 0.08) -> pd.DataFrame:
    """Blank some answers and intentions: the count path must skip them like the fitting code."""
    df = df.copy()
    for col in ("wellbeing", "trust"):
        df.loc[rng.uniform(size=len(df)) < share, col] = np.nan
    scooter = (df["contributor"] == "scooter").to_numpy()
    df.loc[scooter & (rng.uniform(size=len(df)) < share), "intention"] = pd.NA
    return df


@pytest.fixture(scope="module")
def gappy_log():
    rng = np.random.default_rng(11)
    return with_gaps(sample_event_log(random_model(rng), 120, rng), rng)


# --- folds ------------------------------------------------------------------------------


@pytest.mark.parametrize("n, folds", [(299, 5), (10, 3), (7, 7)])
def test_grouped_folds_put_every_participant_in_exactly_one_balanced_fold(n, folds):
    rng = np.random.default_rng(n)
    seen = set()
    for _ in range(20):
        fold = grouped_folds(n, folds, rng)
        assert fold.shape == (n,) and set(fold) == set(range(folds))
        sizes = np.bincount(fold)
        assert sizes.max() - sizes.min() <= 1
        seen.add(tuple(fold))
    assert len(seen) > 1  # repeats reshuffle


def test_grouped_folds_refuse_impossible_fold_counts():
    with pytest.raises(ValueError, match="folds must be between 2"):
        grouped_folds(4, 5, np.random.default_rng(0))


def test_fold_refit_sees_only_training_participants_and_equals_fit_counts(gappy_log):
    """Train counts of a fold = the fitting helper's fit on a log without the test riders."""
    ev = EventArrays.from_log(gappy_log)
    layout = count_layout()
    per_group = count_matrix(layout, ev.row_sets(), ev.n_groups)
    fold = grouped_folds(ev.n_groups, 5, np.random.default_rng(3))
    for prior, kw in ((Prior("bdeu", ess=20.0), {"ess": 20.0}), (Prior("dirichlet", alpha=0.5), {"alpha": 0.5})):
        for f in (0, 3):
            train_ids = [p for p, k in zip(ev.participants, fold) if k != f]
            train_df = gappy_log[gappy_log["participant"].isin(train_ids)].reset_index(drop=True)
            ours = model_from_counts(per_group[fold != f].sum(axis=0), layout, prior)
            theirs = fit_counts(train_df, prior=prior.kind, **kw)
            for section, variable in PERSONALISED_CPDS:
                np.testing.assert_allclose(
                    ours.tensor(section, variable),
                    theirs.tensor(section, variable),
                    rtol=0,
                    atol=1e-12,
                    err_msg=f"{section}/{variable} fold {f}",
                )


def test_structure_loglik_equals_the_fitting_helpers_log_likelihood(gappy_log):
    ev = EventArrays.from_log(gappy_log)
    layout = count_layout()
    per_group = count_matrix(layout, ev.row_sets(), ev.n_groups)
    fold = grouped_folds(ev.n_groups, 4, np.random.default_rng(5))
    test_mask = fold == 1
    prior = Prior("bdeu", ess=20.0)
    train, test = per_group[~test_mask].sum(axis=0)[None], per_group[test_mask].sum(axis=0)[None]
    train_df = gappy_log[gappy_log["participant"].isin(np.array(ev.participants)[~test_mask])]
    test_df = gappy_log[gappy_log["participant"].isin(np.array(ev.participants)[test_mask])]
    ll = log_likelihood(fit_counts(train_df, prior="bdeu", ess=20.0), test_df)
    for structure, key, section in ((R_DBN, "r", "r_dbn"), (O_DBN, "o", "o_dbn")):
        transition_keys = [(key, s) for s in structure.cpds[2:]]  # without the slice-(k-1) roots
        ours = loglik_from_counts(train, test, layout, transition_keys, prior)[0]
        theirs = sum(v for k, v in ll.by_cpd.items() if k.startswith(section) and "wO" not in k)
        assert ours == pytest.approx(theirs, rel=1e-12)


# --- predictions = engine ---------------------------------------------------------------


def test_open_loop_batch_equals_a_belief_tracker_per_rider(gappy_log):
    model = random_model(np.random.default_rng(21))
    cm = CompiledModel.from_model(model)
    ev = EventArrays.from_log(gappy_log)
    groups = np.arange(0, ev.n_groups, 3)
    rows, pw, pt, pi = open_loop(cm, ev, groups, ev.sequence_matrix())
    by_row = {int(r): n for n, r in enumerate(rows)}
    df = gappy_log.sort_values(["participant", "event"]).reset_index(drop=True)
    checked = 0
    for g in groups:
        tracker = BeliefTracker(model)  # the prior is the state after event 0
        for r in np.flatnonzero(ev.group == g)[1:]:
            row = df.iloc[r]
            if row["contributor"] == "scooter":
                tracker.contributor("scooter")
                assert pi[by_row[r]] == pytest.approx(tracker.summary().p_intention_yield, abs=1e-12)
                if not pd.isna(row["intention"]):
                    tracker.rider_intention(int(row["intention"]))
                tracker.scooter_action(int(row["scooter_action"]))
            else:
                tracker.contributor("robot")
                tracker.robot_action(int(row["robot_action"]))
            np.testing.assert_allclose(pw[by_row[r]], tracker.belief.w, atol=1e-12)
            np.testing.assert_allclose(pt[by_row[r]], tracker.belief.t, atol=1e-12)
            checked += 1
    assert checked > 50


def test_one_step_batch_equals_engine_steps_from_the_measured_state(gappy_log):
    model = random_model(np.random.default_rng(22))
    cm = CompiledModel.from_model(model)
    ev = EventArrays.from_log(gappy_log)
    scored = ScoredRows.of(ev)
    pw, pt, pi = one_step(cm, ev, scored.w, scored.w, scored.w[ev.scooter[scored.w] & (ev.intention[scored.w] >= 0)])
    n_i = 0
    for n, r in enumerate(scored.w):
        start = np.zeros(36)
        start[ev.w_prev[r] * 6 + ev.t_prev[r]] = 1.0
        b = B.Belief(start, cm.prior_wo.copy())
        if ev.scooter[r]:
            intention = int(ev.intention[r]) if ev.intention[r] >= 0 else None
            if intention is not None:
                assert pi[n_i] == pytest.approx(B.p_intention_yield(cm, b), abs=1e-12)
                n_i += 1
                b = B.condition_on_intention(cm, b, intention)
            b = B.scooter_step(cm, b, int(ev.action[r]), intention)
        else:
            b = B.robot_step(cm, b, int(ev.action[r]))
        np.testing.assert_allclose(pw[n], b.w, atol=1e-12)
        np.testing.assert_allclose(pt[n], b.t, atol=1e-12)
    assert n_i == len(pi) > 20


# --- known answers on data sampled from a known model -----------------------------------


@pytest.fixture(scope="module")
def synthetic_run():
    rng = np.random.default_rng(7)
    truth = random_model(rng, concentration=0.3)  # peaked CPDs: far from chance, so accuracies can differ
    df = sample_event_log(truth, 2500, rng, validate=False)
    result = evaluate(df, EvaluationConfig(folds=5, repeats=2, seed=1, baselines=False))
    return truth, df, result


def test_true_structure_has_the_best_held_out_likelihood_on_its_own_data(synthetic_run):
    _, _, result = synthetic_run
    ll = result["loglik"]
    for wrong in ("r_no_al", "r_no_t_to_w", "r_no_aR_to_t", "r_intention_root"):
        assert ll["r_dbn"]["mean"] > ll["alternatives"][wrong]["mean"], wrong
    for wrong in ("o_no_t_to_w", "o_no_aO"):
        assert ll["o_dbn"]["mean"] > ll["alternatives"][wrong]["mean"], wrong


def test_one_step_accuracy_approaches_the_known_models_own_accuracy(synthetic_run):
    truth, df, result = synthetic_run
    ev = EventArrays.from_log(df)
    scored = ScoredRows.of(ev)
    pw, pt, pi = one_step(CompiledModel.from_model(truth), ev, scored.w, scored.t, scored.i)
    bayes = {
        "wellbeing": M.accuracy(pw, ev.w[scored.w]),
        "trust": M.accuracy(pt, ev.t[scored.t]),
        "intention": M.binary_accuracy(pi, ev.intention[scored.i]),
    }
    for target, optimum in bayes.items():
        got = result["one_step"][target]["accuracy"]["mean"]
        assert got <= optimum + 0.015, target  # cannot beat the generating model by more than noise
        assert got >= optimum - 0.03, target  # and a fitted model gets close to it
    # the generating model itself is far better than chance here (the check has teeth)
    assert bayes["wellbeing"] > 0.4 and bayes["trust"] > 0.4


def test_paper_protocol_is_near_perfect_on_data_from_the_model_itself(synthetic_run):
    _, _, result = synthetic_run
    protocol = result["paper_protocol"]
    assert protocol["wellbeing"]["mean"] > 0.9
    assert protocol["trust"]["mean"] > 0.9
    assert protocol["intention"]["mean"] > 0.97


# --- the CLI and its JSON ---------------------------------------------------------------


def _get(doc, dotted):
    node = doc
    for part in dotted.split("."):
        node = node[part]
    return node


def test_wbt_evaluate_writes_json_with_the_documented_keys_and_refuses_to_overwrite(tmp_path, capsys):
    rng = np.random.default_rng(31)
    log = tmp_path / "events.csv"
    write_event_log(sample_event_log(random_model(rng), 60, rng), log)
    out = tmp_path / "eval.json"
    argv = [
        "evaluate",
        "--data",
        str(log),
        "--folds",
        "3",
        "--repeats",
        "2",
        "--seed",
        "4",
        "--json",
        str(out),
        "--quiet",
    ]
    assert main(argv) == 0
    doc = json.loads(out.read_text())
    for key in DOCUMENTED_KEYS:
        _get(doc, key)
    assert doc["meta"]["repeats"] == 2 and doc["meta"]["folds"] == 3 and doc["meta"]["seed"] == 4
    assert doc["paper_protocol"]["trust"]["paper"] == 0.67
    assert "wbt evaluate --data" in doc["meta"]["command"]
    text = capsys.readouterr().out
    assert "Paper's protocol" in text and "beta_reputation" in text
    assert main(argv) == 2
    assert "exists; pass --force" in capsys.readouterr().err


def test_wbt_evaluate_is_reproducible_for_a_seed(tmp_path):
    rng = np.random.default_rng(32)
    df = sample_event_log(random_model(rng), 40, rng)
    a = evaluate(df, EvaluationConfig(folds=4, repeats=2, seed=9))
    b = evaluate(df, EvaluationConfig(folds=4, repeats=2, seed=9))
    a["meta"].pop("seconds"), b["meta"].pop("seconds")
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def test_wbt_evaluate_bad_input_is_one_line(tmp_path, capsys):
    assert main(["evaluate", "--data", str(tmp_path / "missing"), "--repeats", "1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not found" in err[0]
    assert main(["evaluate", "--data", str(tmp_path), "--prior", "bdeu", "--alpha", "1", "--quiet"]) == 2
    assert "--alpha applies to --prior dirichlet" in capsys.readouterr().err


# --- the real study ---------------------------------------------------------------------


@needs_study
def test_study_evaluation_scores_every_event_with_a_previous_state_and_names_its_data():
    from wbt_ros.fitting.data.study_data import load_study

    df = load_study(study_dir())
    result = evaluate(df, EvaluationConfig(repeats=3, seed=0), data_path=str(study_dir()))
    meta = result["meta"]
    assert meta["participants"] == 299 and meta["events"] == 1196
    assert meta["scored_events"] == {"wellbeing": 897, "trust": 897, "intention": 598}
    shipped = load_model(DEFAULT_MODEL).metadata["data"]["sha256"]
    assert meta["data_sha256"] == shipped
    # the paper's distribution-level protocol flatters: far above the per-event accuracy
    for target in ("wellbeing", "trust"):
        assert result["paper_protocol"][target]["mean"] > result["one_step"][target]["accuracy"]["mean"] + 0.15
    assert result["paper_protocol"]["intention"]["mean"] > 0.9


@pytest.mark.parametrize("card", [6, 2])
def test_numpy_logistic_baseline_equals_scikit_learn(card):
    from sklearn.linear_model import LogisticRegression

    from wbt_ros.fitting.estimators.logistic_solver import class_probs, fit_logistic_folds, with_intercept

    rng = np.random.default_rng(card)
    n = 150
    x = np.zeros((n, 14))
    x[np.arange(n), rng.integers(0, 6, n)] = 1.0
    x[np.arange(n), 6 + rng.integers(0, 8, n)] = 1.0
    y = (rng.integers(0, card, n) + (x[:, 0] > 0) * 1) % card  # some signal in feature 0
    weight = rng.integers(1, 6, n).astype(float)
    reference = LogisticRegression(C=1.0, tol=1e-12, max_iter=20000).fit(x, y, sample_weight=weight)
    counts = np.zeros((1, n, card))  # one fold; rows as they are (repeated inputs are fine)
    counts[0, np.arange(n), y] = weight
    theta = fit_logistic_folds(x, counts)
    np.testing.assert_allclose(class_probs(with_intercept(x), theta[0], card), reference.predict_proba(x), atol=2e-6)
    # a warm start from another solution reaches the same optimum
    again = fit_logistic_folds(x, counts, theta=theta + rng.normal(0, 0.5, theta.shape))
    np.testing.assert_allclose(class_probs(with_intercept(x), again[0], card), reference.predict_proba(x), atol=2e-6)


def test_wbt_report_names_its_command_data_and_seed_and_refuses_to_overwrite(tmp_path, capsys):
    import hashlib

    from wbt_ros.model import save_model

    rng = np.random.default_rng(41)
    model = random_model(rng)
    model_path = save_model(model, tmp_path / "model.yaml")
    log = tmp_path / "events.csv"
    # 30 riders: section 9's per-rider study (three quarters of the report's time) grows with them
    write_event_log(sample_event_log(model, 30, rng), log)
    out = tmp_path / "docs" / "REPRODUCTION.md"
    # the shipped second model, its selection re-run (section 7) with 2 repeats, not 20: the report's
    # shape is what is tested, and 20 repeats cost a minute more (the file is otherwise byte-identical)
    shipped = (REPO_ROOT / "params" / "selected_model.yaml").read_text()
    assert shipped.count("\n    repeats: 20\n") == 1
    selected = tmp_path / "selected_model.yaml"
    selected.write_text(shipped.replace("\n    repeats: 20\n", "\n    repeats: 2\n"))
    argv = [
        "report",
        "--data",
        str(log),
        "--model",
        str(model_path),
        "--out",
        str(out),
        "--repeats",
        "2",
        "--seed",
        "5",
        "--selected",
        str(selected),
        "--quiet",
    ]
    assert main(argv) == 0
    text = out.read_text()
    assert f"wbt report --data {log}" in text and "--seed 5" in text
    assert hashlib.sha256(log.read_bytes()).hexdigest() in text
    for name in ("fig5_inference.png", "fig5_inference.csv", "fig6_policy.png", "fig6_policy.csv", "evaluation.json"):
        assert (out.parent / "figures" / name).exists(), name
        assert f"figures/{name}" in text, name
    doc = json.loads((out.parent / "figures" / "evaluation.json").read_text())
    for key in DOCUMENTED_KEYS:
        if key != "meta.seconds":  # left out of the committed JSON so it regenerates identically
            _get(doc, key)
    assert "histogram match" in text and "Why ours differ" in text
    # counts and conclusions come from this data set (30 riders), never the study's literals
    assert "30 riders" in text and "60 rides" in text
    for literal in ("598 rides", "598 transitions", "598 rows", "299 riders", "299 transitions", "(598"):
        assert literal not in text, literal
    assert "## 7. A second model" in text and "selection.json" in text and "targets met" in text
    before = out.read_text()
    assert main(argv) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert main(argv + ["--force"]) == 0
    assert out.read_text() == before  # same inputs, same report


def test_a_log_without_scooter_events_scores_w_and_t_only():
    rng = np.random.default_rng(51)
    df = sample_event_log(random_model(rng), 30, rng, sequence=("robot", "robot", "robot"))
    result = evaluate(df, EvaluationConfig(folds=3, repeats=2))
    assert "intention" not in result["one_step"] and result["meta"]["scored_events"]["intention"] == 0
    assert np.isnan(result["paper_protocol"]["wellbeing"]["mean"])
    assert 0.0 <= result["one_step"]["wellbeing"]["accuracy"]["mean"] <= 1.0
