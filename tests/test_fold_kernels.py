"""The evaluation's batched fast paths give the numbers of the one-fold-at-a-time code they replace.

Bit for bit where the arithmetic is the same (compiled fold matrices, fold predictions, per-fold
AUC, the Beta baseline's finite-difference trials); to the solver's tolerance where it is not (the
logistic regression, now solved more tightly than before).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")
pytest.importorskip("scipy", reason="scipy (optional group 'fit') is not installed")

from fold_reference import logistic_repeat, model_from_counts, predict_fold
from wbt_ros.engine import CompiledModel
from wbt_ros.fitting.baselines import beta_reputation as BR
from wbt_ros.fitting.baselines.features import Features
from wbt_ros.fitting.baselines.logistic import LogisticBaseline
from wbt_ros.fitting.crossval import fold_kernels as FK
from wbt_ros.fitting.crossval import metrics as M
from wbt_ros.fitting.crossval.fold_models import count_layout
from wbt_ros.fitting.crossval.folds import grouped_folds
from wbt_ros.fitting.crossval.predictions import SETTINGS, Predictions, ScoredRows, scored_positions
from wbt_ros.fitting.data.event_arrays import EventArrays
from wbt_ros.fitting.data.synthetic import sample_event_log
from wbt_ros.fitting.estimators import logistic_solver as LS
from wbt_ros.fitting.estimators.families import Candidate
from wbt_ros.fitting.estimators.structures import Prior, count_matrix
from wbt_ros.fitting.selection import cpd_selection as SEL
from wbt_ros.model import random_model
from wbt_ros.model.model_file import WBTModel

COMPILED_FIELDS = (
    "prior_wt",
    "p_intention_by_context",
    "intention_by_context",
    "r_joint",
    "r_joint_marg_by_context",
    "o_joint",
    "r_joint_marg",
    "intention_by_state",
)
#: a choice per rider CPD with a previous-intention context and parametric families
CHOICES = {
    "initial/t[k-1]": Candidate("tabular", (), "bdeu", 20.0),
    "initial/w[k-1]": Candidate("tabular", ("t[k-1]",), "dirichlet", 0.5),
    "r_dbn/i[k]": Candidate("tabular", ("w[k-1]", "ip[k]"), "bdeu", 5.0),
    "r_dbn/t[k]": Candidate("sticky_var", ("t[k-1]", "aR[k]", "al[k]"), "l2", 0.3),
    "r_dbn/w[k]": Candidate("shrunk_sticky", ("w[k-1]", "al[k]", "t[k]"), "column", 10.0),
    "o_dbn/t[k]": Candidate("sticky", ("t[k-1]",), "l2", 0.3),
    "o_dbn/w[k]": Candidate("ordinal", ("w[k-1]", "aO[k]", "t[k]"), "l2", 3.0),
}


@pytest.fixture(scope="module")
def log_and_folds():
    rng = np.random.default_rng(5)
    df = sample_event_log(random_model(rng), 150, rng)
    ev = EventArrays.from_log(df)
    folds = [grouped_folds(ev.n_groups, 5, rng) for _ in range(3)]
    return ev, folds


def _train_counts(ev, layout, fold_of_group, n_folds=5):
    per_group = count_matrix(layout, ev.row_sets(), ev.n_groups)
    onehot = np.zeros((n_folds, ev.n_groups))
    onehot[fold_of_group, np.arange(ev.n_groups)] = 1.0
    return per_group.sum(axis=0)[None, :] - onehot @ per_group


def _fold_models(tables, n):
    """One WBTModel per fold from batched tables (wO uniform, as the evaluation's fold models)."""
    models = []
    for f in range(n):
        cpds = {
            "initial": {"wO[k-1]": np.full(6, 1 / 6)},
            "r_dbn": {"wO[k]": np.full((6, 6, 2), 1 / 6)},
            "o_dbn": {"wO[k]": np.full((6, 6), 1 / 6)},
        }
        for (section, variable), t in tables.items():
            cpds[section][variable] = t[f]
        models.append(WBTModel(cpds=cpds))
    return models


def _assert_compiled_equal(view, cm):
    for name in COMPILED_FIELDS:
        np.testing.assert_array_equal(getattr(view, name), getattr(cm, name), err_msg=name)
    assert view.uses_previous_intention == cm.uses_previous_intention


def test_batched_compile_equals_compiled_model_bit_for_bit_for_the_paper_structure(log_and_folds):
    ev, folds = log_and_folds
    layout, prior = count_layout(), Prior()
    train = _train_counts(ev, layout, folds[0])
    kernels = FK.compile_folds(FK.count_tables(train, layout, prior))
    for f in range(len(train)):
        _assert_compiled_equal(kernels.fold(f), CompiledModel.from_model(model_from_counts(train[f], layout, prior)))


def test_batched_compile_equals_compiled_model_for_a_previous_intention_model(log_and_folds):
    ev, folds = log_and_folds
    layout = SEL.selection_layout()
    tables = SEL.fold_tables(_train_counts(ev, layout, folds[0]), layout, CHOICES)
    kernels = FK.compile_folds(tables)
    assert kernels.uses_previous_intention
    for f, model in enumerate(_fold_models(tables, 5)):
        _assert_compiled_equal(kernels.fold(f), CompiledModel.from_model(model))


@pytest.mark.parametrize("with_ip", [False, True])
def test_predictions_of_all_folds_at_once_equal_fold_by_fold(log_and_folds, with_ip):
    ev, folds = log_and_folds
    scored, seq, kid = ScoredRows.of(ev), ev.sequence_matrix(), ev.context_kernel_ids()
    positions = tuple(scored_positions(len(ev.group), rows) for rows in (scored.w, scored.t, scored.i))
    row_groups = tuple(ev.group[rows] for rows in (scored.w, scored.t, scored.i))
    for fold_of_group in folds:
        if with_ip:
            layout = SEL.selection_layout()
            tables = SEL.fold_tables(_train_counts(ev, layout, fold_of_group), layout, CHOICES)
        else:
            layout = count_layout()
            tables = FK.count_tables(_train_counts(ev, layout, fold_of_group), layout, Prior())
        kernels = FK.compile_folds(tables)
        batched = {s: Predictions.empty(scored) for s in SETTINGS}
        FK.predict_repeat(kernels, 0, 5, fold_of_group, ev, scored, seq, kid, positions, batched)
        reference = {s: Predictions.empty(scored) for s in SETTINGS}
        for f, model in enumerate(_fold_models(tables, 5)):
            predict_fold(
                CompiledModel.from_model(model),
                ev,
                scored,
                seq,
                kid,
                fold_of_group == f,
                row_groups,
                positions,
                reference,
            )
        for s in SETTINGS:
            for target in "wti":
                np.testing.assert_array_equal(
                    getattr(batched[s], target), getattr(reference[s], target), err_msg=f"{s} {target}"
                )


def test_auc_of_all_groups_at_once_equals_auc_group_by_group():
    rng = np.random.default_rng(3)
    score = np.round(rng.uniform(size=400), 1)  # many ties
    truth = (rng.uniform(size=400) < 0.6).astype(int)
    group = rng.integers(0, 6, 400)
    truth[group == 4] = 1  # one group with a single class: NaN
    groups, values = M.auc_by_group(score, truth, group)
    assert list(groups) == list(range(6))
    for g, v in zip(groups, values):
        expected = M.auc(score[group == g], truth[group == g])
        assert (np.isnan(v) and np.isnan(expected)) or v == expected


def test_beta_trial_bins_equal_bins_of_every_trial():
    rng = np.random.default_rng(4)
    a = rng.uniform(0.5, 8, size=(4, 5, 7))
    b = rng.uniform(0.5, 8, size=(4, 5, 7))
    a[2, :, :3], b[2, :, :3] = a[0, :, :3], b[0, :, :3]  # trials that leave some groups unchanged
    b[3, :, 4:] = b[0, :, 4:]
    a[3, :, 4:] = a[0, :, 4:]
    np.testing.assert_array_equal(BR._trial_beta_bins(a, b), BR._beta_bins(a, b))


def test_logistic_of_all_repeats_at_once_matches_repeat_by_repeat_and_is_converged(log_and_folds):
    ev, folds = log_and_folds
    scored = ScoredRows.of(ev)
    feats = Features.of(ev)
    batched = LogisticBaseline(feats, ev, scored).fit_all(folds, 5, chunk=4)
    one_by_one = LogisticBaseline(feats, ev, scored)
    for r, fold_of_group in enumerate(folds):
        reference = logistic_repeat(one_by_one, fold_of_group, 5)
        assert set(reference) == set(batched[r])
        for (key, setting), p in batched[r].items():
            np.testing.assert_allclose(p, reference[(key, setting)], atol=1e-7, err_msg=f"{key} {setting}")
    # the batched fit's optimum: the objective's gradient vanishes (to rounding) on every fold
    key, setting, card, x, inverse, y, group = LogisticBaseline(feats, ev, scored).parts[0]
    test = np.zeros((5, len(x), card))
    np.add.at(test, (folds[0][group], inverse, y), 1.0)
    train = test.sum(axis=0, keepdims=True) - test
    start = LS.fit_logistic_folds(x, test.sum(axis=0, keepdims=True) * 4 / 5)
    theta = LS.fit_logistic_folds(
        x,
        train,
        theta=np.repeat(start, 5, axis=0),
        tol=1e-14,
        chord_counts=test.sum(axis=0, keepdims=True) * 4 / 5,
        chord_steps=6,
    )
    xd = LS.with_intercept(x)
    penal = np.ones(xd.shape[1])
    penal[-1] = 0.0
    for f in range(5):
        p = LS.class_probs(xd, theta[f], card)
        grad = xd.T @ (train[f].sum(axis=1)[:, None] * p - train[f]) + penal[:, None] * theta[f]
        assert np.abs(grad).max() < 1e-8
