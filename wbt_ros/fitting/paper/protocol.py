"""The paper's accuracy protocol, re-implemented (labelled as such wherever it is reported).

What the authors' script does (``kfold_2TBN.py``, read to understand it, not copied): for each
test fold, fit the scooter-contributor network, draw as many *forward samples* from it as the
fold has rows, **with no evidence** (no action, intention or previous state of the test rider
is used), sort the samples and the test values column by column, and count the positions
where the two sorted columns hold the same (rounded) bin.  Accuracy per column is averaged
over folds.

Sorting each column separately discards which sample belongs to which rider, so the score
only measures how well the *marginal histogram* of the model's samples matches the
fold's histogram; a model that ignored every input but had the right marginals would score
the same.  It is reported beside the honest per-event metrics for comparison only.

Because only the histograms matter, the sorted-column match count is computed exactly from
bin counts (:func:`sorted_match_count`) and the samples are drawn as a multinomial on the
network's exact marginals -- the same distribution as sorting ``n`` forward samples.

The sampled network is the authors' two-slice one: roots ``P(t[k-1]) P(w[k-1] | t[k-1])``
fitted on the states the training scooter events start from, ``aR`` uniform (the study is
balanced; the authors fit it), then ``i``, ``al``, ``t``, ``w`` of the R-DBN.  Test values are
every scooter event with a previous event (two per rider in this data; the authors used one
row per rider, the first ride).
"""

from __future__ import annotations

import numpy as np

from ...model.definition import N_BINS
from ..estimators.structures import ROOTS, CountLayout, Prior, cpd_from_counts


def sorted_match_count(counts_a: np.ndarray, counts_b: np.ndarray) -> int:
    """Positions where two sorted sequences with these bin counts (same length) agree."""
    ca = np.concatenate([[0], np.cumsum(counts_a)])
    cb = np.concatenate([[0], np.cumsum(counts_b)])
    if ca[-1] != cb[-1]:
        raise ValueError("sequences must have the same length")
    overlap = np.minimum(ca[1:], cb[1:]) - np.maximum(ca[:-1], cb[:-1])
    return int(np.clip(overlap, 0, None).sum())


def sorted_match_accuracy(samples: np.ndarray, values: np.ndarray) -> float:
    """The literal protocol on one column: sort both, round, count equal positions."""
    a, b = np.sort(np.round(samples)), np.sort(np.round(values))
    return float(np.mean(a == b))


def network_marginals(train_counts: np.ndarray, layout: CountLayout, prior: Prior, cm) -> dict[str, np.ndarray]:
    """Exact no-evidence marginals of w[k], t[k] and i[k] of the fold's scooter network."""

    def entry(spec):
        n = layout.index_of("r", spec)
        return cpd_from_counts(train_counts[layout.offsets[n] : layout.offsets[n + 1]], spec, prior)

    p_t0 = entry(ROOTS[0])  # (t,)
    p_w0 = entry(ROOTS[1])  # (w, t)
    joint_prev = (p_w0 * p_t0[None, :]).reshape(-1)  # index w * 6 + t
    step = 0.5 * (cm.r_joint_marg[0] + cm.r_joint_marg[1])
    joint_next = (joint_prev @ step).reshape(N_BINS, N_BINS)
    p_yes = float(joint_prev @ cm.intention_by_state[1])
    return {
        "wellbeing": joint_next.sum(axis=1),
        "trust": joint_next.sum(axis=0),
        "intention": np.array([1.0 - p_yes, p_yes]),
    }


def fold_accuracy(train_counts, layout, prior, cm, ev, test_rows, rng) -> dict[str, float]:
    """Protocol accuracy per column on one test fold (NaN if the fold has no such values)."""
    marg = network_marginals(train_counts, layout, prior, cm)
    out = {}
    for name, values, card in (
        ("wellbeing", ev.w[test_rows], N_BINS),
        ("trust", ev.t[test_rows], N_BINS),
        ("intention", ev.intention[test_rows], 2),
    ):
        values = values[values >= 0]
        if len(values) == 0:
            out[name] = float("nan")
            continue
        test_counts = np.bincount(values, minlength=card)
        p = np.clip(marg[name], 0.0, None)
        sample_counts = rng.multinomial(len(values), p / p.sum())
        out[name] = sorted_match_count(sample_counts, test_counts) / len(values)
    return out
