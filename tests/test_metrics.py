"""Evaluation metrics on inputs small enough to check by hand, and the paper protocol's match count."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("sklearn", reason="scikit-learn (optional group 'fit') is not installed")
from sklearn.metrics import roc_auc_score

from wbt_ros.fitting.crossval import metrics as M
from wbt_ros.fitting.paper.protocol import sorted_match_accuracy, sorted_match_count


def one_hot(bins, card=6):
    out = np.zeros((len(bins), card))
    out[np.arange(len(bins)), bins] = 1.0
    return out


PROBS = np.array(
    [
        [0.1, 0.6, 0.3, 0.0, 0.0, 0.0],  # argmax 1, mean 0.2*0.6 + 0.4*0.3 = 0.24
        [0.0, 0.0, 0.2, 0.2, 0.6, 0.0],  # argmax 4, mean 0.08 + 0.12 + 0.48 = 0.68
        [0.5, 0.5, 0.0, 0.0, 0.0, 0.0],  # tie 0/1 -> lowest (0), mean 0.1
    ]
)
TRUTH = np.array([1, 2, 3])


def test_accuracy_counts_most_likely_bin_hits():
    assert M.accuracy(PROBS, TRUTH) == pytest.approx(1 / 3)


def test_within_one_accepts_neighbouring_bins_only():
    # |1-1| = 0 ok, |4-2| = 2 no, |0-3| = 3 no
    assert M.within_one_accuracy(PROBS, TRUTH) == pytest.approx(1 / 3)
    assert M.within_one_accuracy(one_hot([2, 3, 5]), np.array([3, 3, 3])) == pytest.approx(2 / 3)


def test_mae_uses_the_predictive_mean_on_unit_interval():
    # truths 0.2, 0.4, 0.6 vs means 0.24, 0.68, 0.1
    expected = (0.04 + 0.28 + 0.5) / 3
    assert M.mae_expected(PROBS, TRUTH) == pytest.approx(expected)


def test_log_loss_is_mean_negative_log_probability_with_clipping():
    # p(truth) = 0.6, 0.2, 0.0 -> clipped at EPS
    expected = -(math.log(0.6) + math.log(0.2) + math.log(M.EPS)) / 3
    assert M.log_loss(PROBS, TRUTH) == pytest.approx(expected)
    assert M.log_loss(one_hot([0, 5]), np.array([0, 5])) == pytest.approx(0.0)


def test_binary_metrics_by_hand():
    p = np.array([0.9, 0.4, 0.5, 0.2])
    y = np.array([1, 1, 0, 0])
    assert M.binary_accuracy(p, y) == pytest.approx(0.5)  # 0.5 counts as yield
    expected = -(math.log(0.9) + math.log(0.4) + math.log(0.5) + math.log(0.8)) / 4
    assert M.binary_log_loss(p, y) == pytest.approx(expected)


@pytest.mark.parametrize("seed", range(5))
def test_auc_matches_sklearn_including_ties(seed):
    rng = np.random.default_rng(seed)
    y = rng.integers(0, 2, 200)
    score = np.round(rng.uniform(size=200) + 0.3 * y, 1)  # rounding makes many ties
    assert M.auc(score, y) == pytest.approx(roc_auc_score(y, score), abs=1e-12)


def test_auc_is_nan_with_one_class_and_one_for_perfect_ranking():
    assert math.isnan(M.auc(np.array([0.1, 0.2]), np.array([1, 1])))
    assert M.auc(np.array([0.1, 0.2, 0.8, 0.9]), np.array([0, 0, 1, 1])) == 1.0
    assert M.auc(np.array([0.5, 0.5]), np.array([0, 1])) == 0.5


def test_interval_is_mean_and_central_percentiles():
    values = np.arange(1, 101, dtype=float)
    out = M.interval(values)
    assert out["mean"] == pytest.approx(50.5)
    assert out["ci_low"] == pytest.approx(np.percentile(values, 2.5))
    assert out["ci_high"] == pytest.approx(np.percentile(values, 97.5))
    assert math.isnan(M.interval([float("nan")])["mean"])


def test_sorted_match_count_by_hand():
    # sorted a = 0 0 1 2, sorted b = 0 1 1 2 -> positions 0, 2 and 3 agree
    assert sorted_match_count(np.array([2, 1, 1]), np.array([1, 2, 1])) == 3
    assert sorted_match_count(np.array([0, 4]), np.array([4, 0])) == 0


@pytest.mark.parametrize("seed", range(10))
def test_sorted_match_count_equals_sorting_and_comparing(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 60))
    a = rng.integers(0, 6, n)
    b = rng.choice(6, n, p=rng.dirichlet(np.ones(6)))
    counted = sorted_match_count(np.bincount(a, minlength=6), np.bincount(b, minlength=6)) / n
    assert counted == pytest.approx(sorted_match_accuracy(a.astype(float), b.astype(float)))


def test_protocol_marginals_equal_brute_force_enumeration_of_the_scooter_network():
    """The protocol samples from P(w[k]), P(t[k]), P(i[k]) of the 2-slice network with aR uniform."""
    from wbt_ros.engine import CompiledModel
    from wbt_ros.fitting.crossval.fold_models import count_layout
    from wbt_ros.fitting.data.event_arrays import EventArrays
    from wbt_ros.fitting.data.synthetic import sample_event_log
    from wbt_ros.fitting.estimators.structures import ROOTS, Prior, count_matrix, cpd_from_counts
    from wbt_ros.fitting.paper.protocol import network_marginals
    from wbt_ros.model import random_model

    rng = np.random.default_rng(3)
    model = random_model(rng)
    ev = EventArrays.from_log(sample_event_log(model, 50, rng))
    layout = count_layout()
    counts = count_matrix(layout, ev.row_sets(), ev.n_groups).sum(axis=0)
    prior = Prior("bdeu", ess=20.0)
    got = network_marginals(counts, layout, prior, CompiledModel.from_model(model))

    def root(spec):
        n = layout.index_of("r", spec)
        return cpd_from_counts(counts[layout.offsets[n] : layout.offsets[n + 1]], spec, prior)

    p_t0, p_w0 = root(ROOTS[0]), root(ROOTS[1])
    p_i = model.tensor("r_dbn", "i[k]")
    p_t = model.tensor("r_dbn", "t[k]")  # (t', t, a, al)
    p_w = model.tensor("r_dbn", "w[k]")  # (w', w, al, t')
    pw, pt, pi = np.zeros(6), np.zeros(6), np.zeros(2)
    for t0 in range(6):
        for w0 in range(6):
            for i in range(2):
                for a in range(2):
                    al = int(i == a)
                    q = p_t0[t0] * p_w0[w0, t0] * p_i[i, w0] * 0.5
                    pi[i] += q
                    for t1 in range(6):
                        for w1 in range(6):
                            r = q * p_t[t1, t0, a, al] * p_w[w1, w0, al, t1]
                            pw[w1] += r
                            pt[t1] += r
    np.testing.assert_allclose(got["wellbeing"], pw, atol=1e-12)
    np.testing.assert_allclose(got["trust"], pt, atol=1e-12)
    np.testing.assert_allclose(got["intention"], pi, atol=1e-12)
