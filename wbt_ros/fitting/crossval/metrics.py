"""Per-event prediction metrics over bins and binary intentions (numpy only).

Every function takes a batch: ``probs`` is ``(n, n_bins)`` (rows are predictive
distributions over the 6 bins, summing to 1) and ``truth`` holds the observed bin indices.
Expected values and errors are on [0, 1] (bin values 0, 0.2, ..., 1.0), log-losses in nats
per event.  Probabilities are clipped at :data:`EPS` before the log so that one confident
miss costs ``-log(EPS)`` (about 23 nats), not infinity.
"""

from __future__ import annotations

import numpy as np

from ...model.definition import BIN_VALUES

EPS = 1e-10
#: Scores are ranked after rounding to this many decimals: predictions that are equal in exact
#: arithmetic but differ in the last bits (e.g. P(yield) of an intention CPD that ignores the
#: belief, times a belief summing to 1 +- 1 ulp) must tie, not be ordered by rounding noise.
AUC_DECIMALS = 12


def accuracy(probs: np.ndarray, truth: np.ndarray) -> float:
    """Share of events whose most likely bin is the observed one (ties: lowest bin)."""
    return float(np.mean(np.argmax(probs, axis=1) == truth))


def within_one_accuracy(probs: np.ndarray, truth: np.ndarray) -> float:
    """Share of events whose most likely bin is at most one bin away from the observed one."""
    return float(np.mean(np.abs(np.argmax(probs, axis=1) - truth) <= 1))


def expected_value(probs: np.ndarray, values: np.ndarray = BIN_VALUES) -> np.ndarray:
    """Mean of each predictive distribution on [0, 1]."""
    return probs @ values


def mae_expected(probs: np.ndarray, truth: np.ndarray, values: np.ndarray = BIN_VALUES) -> float:
    """Mean absolute error, on [0, 1], of the predictive mean against the observed bin value."""
    return float(np.mean(np.abs(expected_value(probs, values) - values[truth])))


def log_loss(probs: np.ndarray, truth: np.ndarray) -> float:
    """Mean negative log-probability (nats) of the observed bin."""
    p = probs[np.arange(len(truth)), truth]
    return float(-np.mean(np.log(np.clip(p, EPS, 1.0))))


def binary_log_loss(p_yes: np.ndarray, truth: np.ndarray) -> float:
    """Mean negative log-probability (nats) of a binary outcome given P(outcome = 1)."""
    p = np.where(truth == 1, p_yes, 1.0 - p_yes)
    return float(-np.mean(np.log(np.clip(p, EPS, 1.0))))


def binary_accuracy(p_yes: np.ndarray, truth: np.ndarray) -> float:
    """Share of correct calls predicting 1 when P(1) >= 0.5."""
    return float(np.mean((p_yes >= 0.5).astype(int) == truth))


def auc(score: np.ndarray, truth: np.ndarray) -> float:
    """Area under the ROC curve (Mann-Whitney U with mid-ranks for ties); NaN if one class.

    Scores are rounded to :data:`AUC_DECIMALS` decimals first (ties up to rounding noise tie).

    Equals ``sklearn.metrics.roc_auc_score(truth, score)``; written here so the evaluation's
    inner loop needs no sklearn call.
    """
    score = np.round(np.asarray(score, dtype=float), AUC_DECIMALS)
    truth = np.asarray(truth)
    n_pos = int(np.sum(truth == 1))
    n_neg = len(truth) - n_pos
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    order = np.argsort(score, kind="mergesort")
    sorted_scores = score[order]
    ranks = np.empty(len(score))
    # mid-ranks: every member of a run of equal scores gets the run's mean rank (1-based)
    _, first, counts = np.unique(sorted_scores, return_index=True, return_counts=True)
    mid = first + (counts + 1) / 2.0
    ranks[order] = np.repeat(mid, counts)
    rank_sum_pos = ranks[truth == 1].sum()
    return float((rank_sum_pos - n_pos * (n_pos + 1) / 2.0) / (n_pos * n_neg))


def auc_by_group(score: np.ndarray, truth: np.ndarray, group: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`auc` of every group at once (e.g. the folds of a repeat): ``(groups, auc)``, sorted groups.

    The same numbers as ``auc`` on each group's rows: mid-ranks are half-integers and their sums
    are exact in float64, so summing them in another order changes nothing.  Why: a 5 x 100
    evaluation asks for ~5000 per-fold AUCs.
    """
    score = np.round(np.asarray(score, dtype=float), AUC_DECIMALS)
    truth = np.asarray(truth)
    group = np.asarray(group)
    groups, g = np.unique(group, return_inverse=True)
    g = g.reshape(-1)
    if np.isnan(score).any():
        return groups, np.array([auc(score[g == n], truth[g == n]) for n in range(len(groups))])
    order = np.lexsort((score, g))
    gs, ss = g[order], score[order]
    new_run = np.concatenate([[True], (gs[1:] != gs[:-1]) | (ss[1:] != ss[:-1])]) if len(ss) else np.zeros(0, bool)
    run_start = np.flatnonzero(new_run)
    run_len = np.diff(np.concatenate([run_start, [len(ss)]]))
    group_first = np.searchsorted(gs, np.arange(len(groups)))
    mid = (run_start - group_first[gs[run_start]]) + (run_len + 1) / 2.0
    ranks = np.empty(len(ss))
    ranks[order] = np.repeat(mid, run_len)
    pos = truth == 1
    n_pos = np.bincount(g, weights=pos, minlength=len(groups)).astype(np.int64)
    n_all = np.bincount(g, minlength=len(groups))
    n_neg = n_all - n_pos
    rank_sum = np.bincount(g[pos], weights=ranks[pos], minlength=len(groups))
    out = np.full(len(groups), np.nan)
    for n in range(len(groups)):
        if n_pos[n] and n_neg[n]:
            out[n] = float((rank_sum[n] - n_pos[n] * (n_pos[n] + 1) / 2.0) / (n_pos[n] * n_neg[n]))
    return groups, out


def bin_metrics(probs: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """The four metrics reported for well-being and trust."""
    return {
        "accuracy": accuracy(probs, truth),
        "within_one": within_one_accuracy(probs, truth),
        "mae": mae_expected(probs, truth),
        "log_loss": log_loss(probs, truth),
    }


def intention_metrics(p_yield: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """The three metrics reported for the rider's intention (1 = yield)."""
    return {
        "accuracy": binary_accuracy(p_yield, truth),
        "log_loss": binary_log_loss(p_yield, truth),
        "auc": auc(p_yield, truth),
    }


def per_fold_auc(p_yes: np.ndarray, truth: np.ndarray, fold: np.ndarray) -> float:
    """Mean over folds of the AUC within each fold (folds with one class only are skipped).

    Why per fold: pooling the scores of different fold models on one scale biases a ranking
    metric downwards.
    """
    values = [v for v in auc_by_group(p_yes, truth, fold)[1] if np.isfinite(v)]
    return float(np.mean(values)) if values else float("nan")


def interval(values, level: float = 0.95) -> dict[str, float]:
    """Mean and central percentile interval of a metric over CV repeats (NaNs ignored)."""
    arr = np.asarray(values, dtype=float)
    arr = arr[np.isfinite(arr)]
    if arr.size == 0:
        return {"mean": float("nan"), "ci_low": float("nan"), "ci_high": float("nan")}
    tail = (1.0 - level) / 2.0 * 100.0
    return {
        "mean": float(arr.mean()),
        "ci_low": float(np.percentile(arr, tail)),
        "ci_high": float(np.percentile(arr, 100.0 - tail)),
    }
