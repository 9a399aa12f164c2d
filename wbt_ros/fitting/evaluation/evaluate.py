"""Repeated, participant-grouped cross-validation of the fitted model and its baselines: the run.

One repeat shuffles the riders into ``folds`` groups (``crossval.folds``); every rider is in
exactly one test fold, so every scored event is predicted exactly once per repeat, by a model
fitted on the other riders only.  Metrics are pooled over a repeat's test folds and reported as
mean and 95% percentile interval over repeats (``crossval.scoring``; the interval shows the
spread due to the fold assignment, not the sampling uncertainty of the riders).

The pieces, each in its module of ``wbt_ros.fitting``: the event log as arrays
(``data.event_arrays``), the per-fold count tables and models (``crossval.fold_models``, batched
in ``crossval.fold_kernels``), the held-out predictions (``crossval.predictions``:
``crossval.one_step``, ``crossval.open_loop``), the authors' protocol (``paper.protocol``), the
structures' held-out log-likelihood (``selection.structure_loglik``), the baselines
(``baselines.held_out``, one module per baseline in ``baselines/``) and the text of the result
(:mod:`.summary`).  This module draws the folds, runs every piece on them and
assembles the JSON-ready result.

Speed (5 folds x 100 repeats in seconds): the model is refitted with the count-based
estimator (fold counts = total - test counts, the formula of pgmpy's ``BayesianEstimator``;
tests pin it to the fitting helper's ``fit_counts``, which its own tests pin to pgmpy), and
predictions use the engine's compiled transition matrices, batched over events and folds.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from ..baselines.features import Features
from ..baselines.held_out import repeat_predictions
from ..crossval import fold_kernels as FK
from ..crossval.fold_models import count_layout
from ..crossval.folds import fold_test_counts, grouped_folds
from ..crossval.predictions import SETTINGS, TARGETS, Predictions, ScoredRows, scored_positions
from ..crossval.scoring import collect, flatten, score, summarise
from ..data.event_arrays import EventArrays
from ..data.study_data import data_sha256
from ..estimators.structures import (
    CountLayout,
    Prior,
    count_matrix,
)
from ..paper.protocol import fold_accuracy
from ..paper.reported import PAPER_ACCURACY
from ..selection import cpd_selection as SEL
from ..selection.structure_loglik import structure_loglik

if TYPE_CHECKING:  # annotations only
    import pandas as pd

#: JSON keys every result has (dotted paths; ``{mean, ci_low, ci_high}`` below each metric).
#: Documented in docs/REPRODUCTION.md and docs/fitting.md ("Evaluation"); tests check them.
DOCUMENTED_KEYS = (
    "paper_protocol.wellbeing.mean",
    "paper_protocol.wellbeing.ci_low",
    "paper_protocol.wellbeing.ci_high",
    "paper_protocol.wellbeing.paper",
    "paper_protocol.trust.mean",
    "paper_protocol.intention.mean",
    "one_step.wellbeing.accuracy.mean",
    "one_step.wellbeing.within_one.mean",
    "one_step.wellbeing.mae.mean",
    "one_step.wellbeing.log_loss.mean",
    "one_step.trust.accuracy.mean",
    "one_step.intention.accuracy.mean",
    "one_step.intention.log_loss.mean",
    "one_step.intention.auc.mean",
    "open_loop.wellbeing.accuracy.mean",
    "open_loop.trust.log_loss.mean",
    "open_loop.intention.auc.mean",
    "baselines.persistence.one_step.wellbeing.accuracy.mean",
    "baselines.majority.one_step.trust.accuracy.mean",
    "baselines.majority.open_loop.intention.auc.mean",
    "baselines.logistic.one_step.wellbeing.log_loss.mean",
    "baselines.logistic.open_loop.trust.mae.mean",
    "baselines.beta_reputation.one_step.trust.accuracy.mean",
    "baselines.beta_reputation.open_loop.trust.log_loss.mean",
    "loglik.r_dbn.mean",
    "loglik.r_dbn.paper",
    "loglik.o_dbn.mean",
    "loglik.o_dbn.paper",
    "loglik.alternatives.r_no_t_to_w.mean",
    "loglik.alternatives.r_no_al.mean",
    "loglik.alternatives.o_aO_to_t.mean",
    "loglik.winner.r_dbn",
    "loglik.winner.o_dbn",
    "meta.seed",
    "meta.folds",
    "meta.repeats",
    "meta.data_sha256",
    "meta.seconds",
    "meta.prior",
    "meta.participants",
    "meta.scored_events",
)


# --------------------------------------------------------------------------------------------
# The event log as flat arrays


# --------------------------------------------------------------------------------------------
# Folds and per-fold models


# --------------------------------------------------------------------------------------------
# Predictions


# --------------------------------------------------------------------------------------------
# The run


@dataclass
class EvaluationConfig:
    folds: int = 5
    repeats: int = 100
    seed: int = 0
    prior: Prior = field(default_factory=Prior)
    baselines: bool = True
    progress: bool = False
    #: ``"section/variable"`` -> :class:`~wbt_ros.fitting.estimators.families.Candidate`: a second
    #: model (e.g. the one in ``params/selected_model.yaml``) refitted on the same folds and scored
    #: as "model (selected)".
    selected: dict | None = None


def evaluate(df: pd.DataFrame, config: EvaluationConfig | None = None, data_path: str | None = None) -> dict:
    """Run the whole evaluation on a tidy event log; returns the JSON-ready result dict.

    BLAS is held to one thread: the work is thousands of tiny fits, for which a threaded BLAS
    spins more than it computes (measured: 10x slower on the shared 2-core machine).
    """
    config = config or EvaluationConfig()
    if config.baselines:
        # local imports, on purpose: load every BLAS first (threadpool_limits only reaches libraries
        # already loaded), and only when baselines run -- sklearn alone takes ~2 s to import
        import scipy.optimize  # noqa: F401
        import scipy.special  # noqa: F401
        import sklearn.linear_model  # noqa: F401
    with threadpool_limits(limits=1):
        return _evaluate(df, config, data_path)


@dataclass
class _Events:
    """What every repeat reads: the log as arrays, its count tables, the scored rows and their positions."""

    ev: EventArrays
    layout: CountLayout
    per_group: np.ndarray
    total: np.ndarray
    scored: ScoredRows
    seq: np.ndarray
    kid: np.ndarray
    positions: tuple[np.ndarray, np.ndarray, np.ndarray]
    paper_rows: np.ndarray

    @classmethod
    def of(cls, df: pd.DataFrame) -> _Events:
        ev = EventArrays.from_log(df)
        layout = count_layout()
        per_group = count_matrix(layout, ev.row_sets(), ev.n_groups)
        scored = ScoredRows.of(ev)
        # position of every event row inside the scored arrays (for the open-loop scatter)
        n = len(ev.group)
        positions = (scored_positions(n, scored.w), scored_positions(n, scored.t), scored_positions(n, scored.i))
        paper_rows = np.flatnonzero(ev.scooter & (ev.prev >= 0))
        return cls(
            ev,
            layout,
            per_group,
            per_group.sum(axis=0),
            scored,
            ev.sequence_matrix(),
            ev.context_kernel_ids(),
            positions,
            paper_rows,
        )


def _evaluate(df: pd.DataFrame, config: EvaluationConfig | None, data_path: str | None) -> dict:
    config = config or EvaluationConfig()
    started = time.perf_counter()
    d = _Events.of(df)
    metric_store: dict = {}
    protocol_store: dict = {}
    folds_seen, tests_seen = _model_repeats(d, config, metric_store, protocol_store)
    baseline_store = _baseline_scores(d, folds_seen, config) if config.baselines else {}
    selected_store: dict = {}
    if config.selected:
        pos_w, pos_t, pos_i = d.positions
        _evaluate_selected(d.ev, d.scored, d.seq, d.kid, folds_seen, config, selected_store, pos_w, pos_t, pos_i)
    result = _result(config, protocol_store, metric_store, baseline_store, selected_store)
    rows_per_network = {"r_dbn": int(len(d.paper_rows)), "o_dbn": int(np.sum(~d.ev.scooter & (d.ev.prev >= 0)))}
    result["loglik"] = structure_loglik(tests_seen, d.total, d.layout, config.prior, config.folds, rows_per_network)
    result["meta"] = _meta(d, config, data_path, started)
    return result


def _model_repeats(d: _Events, config: EvaluationConfig, metric_store: dict, protocol_store: dict):
    """Every repeat: draw the folds, refit and predict all folds at once, score; the paper's protocol
    per fold.  Returns the folds and test counts of every repeat (the baselines and the structures
    are scored on the same ones)."""
    ev, scored = d.ev, d.scored
    rng = np.random.default_rng(config.seed)
    row_fold_i = ev.group[scored.i]
    folds_seen: list = []
    tests_seen: list = []
    iterator = range(config.repeats)
    if config.progress:
        iterator = tqdm(iterator, desc="wbt evaluate", unit="repeat", file=sys.stderr)
    for _ in iterator:
        fold_of_group = grouped_folds(ev.n_groups, config.folds, rng)
        test_counts = fold_test_counts(fold_of_group, config.folds, d.per_group)
        train_counts = d.total[None, :] - test_counts
        tests_seen.append(test_counts)
        preds = {s: Predictions.empty(scored) for s in SETTINGS}
        fold_kernels = FK.compile_folds(FK.count_tables(train_counts, d.layout, config.prior))
        FK.predict_repeat(fold_kernels, 0, config.folds, fold_of_group, ev, scored, d.seq, d.kid, d.positions, preds)
        fold_acc = _protocol_accuracy(d, config, fold_kernels, fold_of_group, train_counts, rng)
        fold_i = fold_of_group[row_fold_i]
        folds_seen.append(fold_of_group)
        for setting in SETTINGS:
            for path, value in flatten(score(preds[setting], ev, scored, fold_i)):
                collect(metric_store, (setting,) + path, value)
        for k in TARGETS:
            accs = np.asarray(fold_acc[k], dtype=float)
            collect(
                protocol_store, (k,), float(accs[np.isfinite(accs)].mean()) if np.isfinite(accs).any() else float("nan")
            )
    return folds_seen, tests_seen


def _protocol_accuracy(d: _Events, config, fold_kernels, fold_of_group, train_counts, rng) -> dict:
    """The paper's accuracy protocol on each fold of one repeat (target -> per-fold accuracies)."""
    fold_acc: dict = {k: [] for k in TARGETS}
    for f in range(config.folds):
        cm = fold_kernels.fold(f)
        test_paper = d.paper_rows[fold_of_group[d.ev.group[d.paper_rows]] == f]
        acc = fold_accuracy(train_counts[f], d.layout, config.prior, cm, d.ev, test_paper, rng)
        for k in TARGETS:
            fold_acc[k].append(acc[k])
    return fold_acc


def _baseline_scores(d: _Events, folds_seen: list, config: EvaluationConfig) -> dict:
    """Every baseline scored on the model's folds and events."""
    store: dict = {}
    row_fold_i = d.ev.group[d.scored.i]
    # all repeats' folds are drawn first: the logistic fits of all 500 folds run batched
    repeats = repeat_predictions(Features.of(d.ev), d.ev, d.scored, folds_seen, config.folds)
    for fold_of_group, base_preds in zip(folds_seen, repeats):
        for (name, setting), p in base_preds.items():
            for path, value in flatten(score(p, d.ev, d.scored, fold_of_group[row_fold_i])):
                collect(store, (name, setting) + path, value)
    return store


def _result(config: EvaluationConfig, protocol_store, metric_store, baseline_store, selected_store) -> dict:
    """The summaries over repeats, JSON-ready (the structures' log-likelihood and meta are added after)."""
    result: dict = {}
    protocol = summarise(protocol_store)
    for k in TARGETS:
        protocol[k]["paper"] = PAPER_ACCURACY[k]
    protocol["description"] = (
        "the authors' protocol: forward-sample the fitted scooter network with no evidence, as many "
        "samples as the test fold has scooter events; sort samples and test values per column and count "
        "equal bins (a match of marginal distributions, not per-event prediction)"
    )
    result["paper_protocol"] = protocol
    summary = summarise(metric_store)
    result["one_step"], result["open_loop"] = summary["one_step"], summary["open_loop"]
    result["baselines"] = summarise(baseline_store) if config.baselines else {}
    if config.selected:
        sel = summarise(selected_store)
        result["selected"] = {
            "one_step": sel["one_step"],
            "open_loop": sel["open_loop"],
            "loglik": sel["loglik"],
            "choices": {k: c.as_dict() for k, c in config.selected.items()},
        }
    return result


def _meta(d: _Events, config: EvaluationConfig, data_path, started: float) -> dict:
    ev, scored = d.ev, d.scored
    return {
        "seed": config.seed,
        "folds": config.folds,
        "repeats": config.repeats,
        "prior": config.prior.as_dict(),
        "prior_description": config.prior.describe(),
        "data": str(data_path) if data_path is not None else None,
        "data_sha256": data_sha256(data_path) if data_path is not None else None,
        "participants": ev.n_groups,
        "events": int(len(ev.group)),
        "scored_events": {
            "wellbeing": int(len(scored.w)),
            "trust": int(len(scored.t)),
            "intention": int(len(scored.i)),
        },
        "estimator": "count-based posterior mean (= pgmpy BayesianEstimator, pinned in tests)",
        "interval": "2.5th-97.5th percentile over repeats",
        "seconds": round(time.perf_counter() - started, 3),
    }


def _evaluate_selected(ev, scored, seq, kid, folds_seen, config, store, pos_w, pos_t, pos_i) -> None:
    """Refit the selected families on every fold of every repeat (one batched fit per CPD) and
    score them exactly as the DBN: same folds, same events, same metrics."""
    layout = SEL.selection_layout()
    per_group = count_matrix(layout, ev.row_sets(), ev.n_groups)
    total = per_group.sum(axis=0)
    n_folds = config.folds
    tests = []
    for fold_of_group in folds_seen:
        tests.append(fold_test_counts(fold_of_group, n_folds, per_group))
    test = np.concatenate(tests)
    train = total[None, :] - test
    tables, loglik = SEL.fold_tables(train, layout, config.selected, test)
    kernels = FK.compile_folds(tables)
    row_fold = {k: ev.group[getattr(scored, k)] for k in ("w", "t", "i")}
    for r, fold_of_group in enumerate(folds_seen):
        preds = {s: Predictions.empty(scored) for s in SETTINGS}
        FK.predict_repeat(
            kernels, r * n_folds, n_folds, fold_of_group, ev, scored, seq, kid, (pos_w, pos_t, pos_i), preds
        )
        fold_i = fold_of_group[row_fold["i"]]
        for setting in SETTINGS:
            for path, value in flatten(score(preds[setting], ev, scored, fold_i)):
                collect(store, (setting,) + path, value)
        for name, values in loglik.items():
            collect(store, ("loglik", name), float(values[r * n_folds : (r + 1) * n_folds].sum()))


# --------------------------------------------------------------------------------------------
# Text output
