"""Repeated, participant-grouped cross-validation of the fitted model and its baselines.

One repeat shuffles the riders into ``folds`` groups; every rider is in exactly one test fold,
so every scored event is predicted exactly once per repeat, by a model fitted on the other
riders only.  Metrics are pooled over a repeat's test folds and reported as mean and 95%
percentile interval over repeats (the interval shows the spread due to the fold assignment,
not the sampling uncertainty of the 299 riders).

Speed (5 folds x 100 repeats in seconds): the model is refitted with the count-based
estimator (:mod:`.structures`: fold counts = total - test counts, the formula of pgmpy's
``BayesianEstimator``; tests pin it to the fitting helper's ``fit_counts``, which its own tests
pin to pgmpy).  Predictions use the engine's compiled transition matrices, batched over
events (``tests/test_evaluate.py`` checks them against :class:`~wbt_ros.engine.BeliefTracker`).

Scored events are those with a previous event (the first event of a rider has no measured
previous state, see :mod:`.transitions`), with the target measured:

* **one-step**: given the measured (w, t) after the previous event and this event's action
  (and intention, when asked), predict (w, t) after it; intention from the measured w[k-1];
* **open loop**: from the model's prior (the initial slice, i.e. the state after event 0),
  with only the actions and intentions so far as evidence (the rider's answers are never
  fed back); intention is predicted before it is observed, then conditioned on.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from ..engine.kernel_layout import context_kernel_ids, context_kernel_stack, kernel_ids
from ..files import file_sha256
from ..model.definition import ALIGNED, N_BINS, NOT_ALIGNED
from ..model.discretize import likert_to_bins
from ..model.model_file import WBTModel
from . import baselines as BL
from . import fold_kernels as FK
from . import metrics as M
from . import selection as SEL
from .folds import grouped_folds
from .paper_figures import PAPER_ACCURACY, PAPER_LOGLIK
from .paper_protocol import fold_accuracy
from .structures import (
    ALL_STRUCTURES,
    ALTERNATIVES,
    O_DBN,
    R_DBN,
    ROOTS,
    CountLayout,
    Prior,
    count_matrix,
    cpd_from_counts,
    entry_logliks,
    loglik_from_counts,
)
from .study_data import data_source

ROW_KEY = {"r_dbn": "r", "o_dbn": "o"}
TARGETS = ("wellbeing", "trust", "intention")
SETTINGS = ("one_step", "open_loop")

#: JSON keys every result has (dotted paths; ``{mean, ci_low, ci_high}`` below each metric).
#: Documented in docs/REPRODUCTION.md and the README; tests check them.
DOCUMENTED_KEYS = (
    "paper_protocol.wellbeing.mean", "paper_protocol.wellbeing.ci_low", "paper_protocol.wellbeing.ci_high",
    "paper_protocol.wellbeing.paper", "paper_protocol.trust.mean", "paper_protocol.intention.mean",
    "one_step.wellbeing.accuracy.mean", "one_step.wellbeing.within_one.mean", "one_step.wellbeing.mae.mean",
    "one_step.wellbeing.log_loss.mean", "one_step.trust.accuracy.mean", "one_step.intention.accuracy.mean",
    "one_step.intention.log_loss.mean", "one_step.intention.auc.mean",
    "open_loop.wellbeing.accuracy.mean", "open_loop.trust.log_loss.mean", "open_loop.intention.auc.mean",
    "baselines.persistence.one_step.wellbeing.accuracy.mean", "baselines.majority.one_step.trust.accuracy.mean",
    "baselines.majority.open_loop.intention.auc.mean", "baselines.logistic.one_step.wellbeing.log_loss.mean",
    "baselines.logistic.open_loop.trust.mae.mean", "baselines.beta_reputation.one_step.trust.accuracy.mean",
    "baselines.beta_reputation.open_loop.trust.log_loss.mean",
    "loglik.r_dbn.mean", "loglik.r_dbn.paper", "loglik.o_dbn.mean", "loglik.o_dbn.paper",
    "loglik.alternatives.r_no_t_to_w.mean", "loglik.alternatives.r_no_al.mean",
    "loglik.alternatives.o_aO_to_t.mean", "loglik.winner.r_dbn", "loglik.winner.o_dbn",
    "meta.seed", "meta.folds", "meta.repeats", "meta.data_sha256", "meta.seconds", "meta.prior",
    "meta.participants", "meta.scored_events",
)


# --------------------------------------------------------------------------------------------
# The event log as flat arrays


@dataclass(frozen=True)
class EventArrays:
    """The tidy event log as integer arrays, one entry per event, sorted by (rider, event).

    States are bin indices 0..5, actions/intentions 0 (unyield) / 1 (yield); -1 = not
    measured (or, for intention, not asked / robot event).  ``prev`` is the row of the
    previous event of the same rider, -1 for a rider's first event.
    """

    participants: tuple[str, ...]
    group: np.ndarray
    event: np.ndarray
    scooter: np.ndarray
    action: np.ndarray
    intention: np.ndarray
    w: np.ndarray
    t: np.ndarray
    prev: np.ndarray
    #: ``ip`` state of the rider's last stated intention before this event (0 none, 1 + intention)
    prev_intention: np.ndarray

    @classmethod
    def from_log(cls, df) -> EventArrays:

        df = df.sort_values(["participant", "event"], kind="mergesort").reset_index(drop=True)
        participants, group = np.unique(df["participant"].astype(str).to_numpy(), return_inverse=True)
        scooter = (df["contributor"] == "scooter").to_numpy()
        robot_a = pd.to_numeric(df["robot_action"], errors="coerce").to_numpy(dtype=float, na_value=np.nan)
        scooter_a = pd.to_numeric(df["scooter_action"], errors="coerce").to_numpy(dtype=float, na_value=np.nan)
        action = np.where(scooter, scooter_a, robot_a)
        if np.isnan(action).any():
            raise ValueError("event log: an event has no action for its contributor")
        intention = pd.to_numeric(df["intention"], errors="coerce").to_numpy(dtype=float, na_value=np.nan)

        def bins(col):
            v = df[col].to_numpy(dtype=float)
            out = np.full(len(v), -1, dtype=np.int64)
            ok = ~np.isnan(v)
            out[ok] = likert_to_bins(v[ok])
            return out

        event = df["event"].to_numpy(dtype=np.int64)
        rows = np.arange(len(df))
        prev = np.where(event > 0, rows - 1, -1)
        if len(df) and ((event[prev >= 0] - 1 != event[prev[prev >= 0]]).any()
                        or (group[prev >= 0] != group[prev[prev >= 0]]).any()):
            raise ValueError("event log: events of a participant must be 0, 1, 2, ... (validate it first)")
        stated = np.where(np.isnan(intention) | ~scooter, -1, intention).astype(np.int64)
        ip = np.zeros(len(df), dtype=np.int64)
        for n in range(1, len(df)):
            if prev[n] >= 0:
                ip[n] = 1 + stated[n - 1] if stated[n - 1] >= 0 else ip[n - 1]
        return cls(tuple(participants), group.astype(np.int64), event, scooter, action.astype(np.int64),
                   stated, bins("wellbeing"), bins("trust"), prev, ip)

    @property
    def n_groups(self) -> int:
        return len(self.participants)

    def _prev_of(self, values: np.ndarray) -> np.ndarray:
        return np.where(self.prev >= 0, values[np.maximum(self.prev, 0)], -1)

    @property
    def w_prev(self) -> np.ndarray:
        return self._prev_of(self.w)

    @property
    def t_prev(self) -> np.ndarray:
        return self._prev_of(self.t)

    @property
    def alignment(self) -> np.ndarray:
        return np.where(self.intention >= 0, np.where(self.intention == self.action, ALIGNED, NOT_ALIGNED), -1)

    def row_sets(self) -> dict[str, tuple[dict[str, np.ndarray], np.ndarray]]:
        """The rows every CPD is counted from, as :func:`.structures.count_matrix` wants them."""
        first = self.prev < 0
        r = self.scooter & ~first
        o = ~self.scooter & ~first
        wp, tp, al = self.w_prev, self.t_prev, self.alignment
        rows_r = {"t[k-1]": tp[r], "w[k-1]": wp[r], "i[k]": self.intention[r], "aR[k]": self.action[r],
                  "al[k]": al[r], "t[k]": self.t[r], "w[k]": self.w[r], "ip[k]": self.prev_intention[r]}
        rows_o = {"t[k-1]": tp[o], "w[k-1]": wp[o], "aO[k]": self.action[o], "t[k]": self.t[o], "w[k]": self.w[o]}
        rows_i = {"t[k-1]": self.t[first], "w[k-1]": self.w[first]}
        return {"initial": (rows_i, self.group[first]), "r": (rows_r, self.group[r]), "o": (rows_o, self.group[o])}

    def kernel_ids(self) -> np.ndarray:
        """Each event's transition in :func:`~wbt_ros.engine.kernel_layout.kernel_stack`."""
        return kernel_ids(self.scooter, self.action, self.alignment)

    def context_kernel_ids(self) -> np.ndarray:
        """Each event's transition in :func:`~wbt_ros.engine.kernel_layout.context_kernel_stack`."""
        return context_kernel_ids(self.scooter, self.action, self.alignment, self.prev_intention)

    def sequence_matrix(self) -> np.ndarray:
        """``(n_groups, max_events)`` row index of each rider's k-th event, -1 past its end."""
        n_max = int(self.event.max()) + 1 if len(self.event) else 0
        out = np.full((self.n_groups, n_max), -1, dtype=np.int64)
        out[self.group, self.event] = np.arange(len(self.group))
        return out


def data_sha256(path: str | os.PathLike) -> str:
    """SHA-256 of the data file actually read (``main_survey_done.csv`` for the study folder)."""
    file, _ = data_source(path)
    return file_sha256(file)


# --------------------------------------------------------------------------------------------
# Folds and per-fold models


def count_layout() -> CountLayout:
    """Every table the evaluation counts: the model's CPDs and every candidate structure's."""
    entries = [("initial", s) for s in ROOTS]
    for structure in ALL_STRUCTURES:
        for spec in structure.cpds:
            entry = (ROW_KEY[structure.network], spec)
            if entry not in entries:
                entries.append(entry)
    return CountLayout(tuple(entries))


def model_from_counts(counts: np.ndarray, layout: CountLayout, prior: Prior) -> WBTModel:
    """The rider part of a fitted model from one count vector; wO tables are uniform.

    wO is not evaluated (never measured), so the fold models do not need the role-swapped
    wO tables of the shipped model.
    """
    def cpd(key, spec):
        return cpd_from_counts(counts[slice(*_entry_bounds(layout, key, spec))], spec, prior)

    uniform = np.full
    cpds = {
        "initial": {"t[k-1]": cpd("initial", ROOTS[0]), "w[k-1]": cpd("initial", ROOTS[1]),
                    "wO[k-1]": uniform(N_BINS, 1.0 / N_BINS)},
        "r_dbn": {s.variable: cpd("r", s) for s in R_DBN.cpds[2:]},
        "o_dbn": {s.variable: cpd("o", s) for s in O_DBN.cpds[2:]},
    }
    cpds["r_dbn"]["wO[k]"] = uniform((N_BINS, N_BINS, 2), 1.0 / N_BINS)
    cpds["o_dbn"]["wO[k]"] = uniform((N_BINS, N_BINS), 1.0 / N_BINS)
    return WBTModel(cpds=cpds, metadata={"origin": "evaluation fold (counts)", "prior": prior.as_dict()})


def _entry_bounds(layout: CountLayout, key: str, spec) -> tuple[int, int]:
    n = layout.index_of(key, spec)
    offs = layout.offsets
    return int(offs[n]), int(offs[n + 1])


# --------------------------------------------------------------------------------------------
# Predictions


@dataclass
class Predictions:
    """Predictive distributions for the scored rows of one setting (filled fold by fold)."""

    w: np.ndarray   # (n_rows_w, 6)
    t: np.ndarray   # (n_rows_t, 6)
    i: np.ndarray   # (n_rows_i,) P(intention = yield)

    @classmethod
    def empty(cls, scored: ScoredRows) -> Predictions:
        return cls(np.zeros((len(scored.w), N_BINS)), np.zeros((len(scored.t), N_BINS)), np.zeros(len(scored.i)))


@dataclass(frozen=True)
class ScoredRows:
    """Row indices of the events scored for each target (a previous measured state exists)."""

    w: np.ndarray
    t: np.ndarray
    i: np.ndarray

    @classmethod
    def of(cls, ev: EventArrays) -> ScoredRows:
        base = (ev.prev >= 0) & (ev.w_prev >= 0) & (ev.t_prev >= 0)
        return cls(np.flatnonzero(base & (ev.w >= 0)), np.flatnonzero(base & (ev.t >= 0)),
                   np.flatnonzero(base & ev.scooter & (ev.intention >= 0)))


def one_step(cm, ev: EventArrays, rows_w, rows_t, rows_i, kernels=None, kid=None):
    """P(w[k]), P(t[k]) given the measured previous state and this event; P(i[k]=yield | w[k-1])."""
    kernels = context_kernel_stack(cm) if kernels is None else kernels
    kid = ev.context_kernel_ids() if kid is None else kid
    s_prev = ev.w_prev * N_BINS + ev.t_prev
    out = []
    for rows, axis in ((rows_w, 2), (rows_t, 1)):
        joint = kernels[kid[rows], s_prev[rows]].reshape(len(rows), N_BINS, N_BINS)
        out.append(joint.sum(axis=axis))
    p_i = cm.p_intention_by_context[ev.prev_intention[rows_i], 1, ev.w_prev[rows_i]]
    return out[0], out[1], p_i


def open_loop(cm, ev: EventArrays, groups: np.ndarray, seq: np.ndarray, kernels=None, kid=None):
    """Beliefs of every event of ``groups`` riders filtered from the prior on actions/intentions only.

    Returns ``(rows, p_w, p_t, p_i_yield)``: for each event of those riders after their first
    (``rows``), the marginals of w and t after it and P(intention = yield) before it (NaN for
    robot events).  Event 0's state is the prior itself (the initial slice is fitted on it).
    """
    kernels = context_kernel_stack(cm) if kernels is None else kernels
    kid = ev.context_kernel_ids() if kid is None else kid
    by_context = cm.intention_by_context                     # (ip, i, 36)
    belief = np.tile(cm.prior_wt, (len(groups), 1))
    sub = seq[groups]
    out_rows, out_w, out_t, out_i = [], [], [], []
    for k in range(1, sub.shape[1]):
        rows = sub[:, k]
        live = rows >= 0
        if not live.any():
            break
        r = rows[live]
        b = belief[live]
        p_yes = np.full(len(r), np.nan)
        sc = ev.scooter[r]
        if sc.any():
            # a model whose intention ignores ip: one matrix product (as before ip existed, so the
            # paper model's figures stay bit-identical); otherwise per-row context columns
            ctx = ev.prev_intention[r] if cm.uses_previous_intention else np.zeros(len(r), dtype=np.int64)
            if cm.uses_previous_intention:
                p_yes[sc] = np.einsum("ns,ns->n", b[sc], by_context[ctx[sc], 1])
            else:
                p_yes[sc] = b[sc] @ by_context[0, 1]
            known = sc & (ev.intention[r] >= 0)
            if known.any():
                lik = by_context[ctx[known], ev.intention[r[known]]]
                post = b[known] * lik
                b[known] = post / post.sum(axis=1, keepdims=True)
        b = np.einsum("ni,nij->nj", b, kernels[kid[r]])
        belief[live] = b
        joint = b.reshape(len(r), N_BINS, N_BINS)
        out_rows.append(r)
        out_w.append(joint.sum(axis=2))
        out_t.append(joint.sum(axis=1))
        out_i.append(p_yes)
    if not out_rows:
        z = np.zeros((0, N_BINS))
        return np.zeros(0, dtype=np.int64), z, z, np.zeros(0)
    return np.concatenate(out_rows), np.concatenate(out_w), np.concatenate(out_t), np.concatenate(out_i)


def score(pred: Predictions, ev: EventArrays, scored: ScoredRows, fold_i: np.ndarray | None = None
          ) -> dict[str, dict[str, float]]:
    """Metrics pooled over a repeat's test folds; ``fold_i`` (fold of each scored intention row)
    adds ``auc_per_fold``, the mean of the folds' own AUCs (pooling scores of different fold
    models biases a ranking metric)."""
    out = {"wellbeing": M.bin_metrics(pred.w, ev.w[scored.w]), "trust": M.bin_metrics(pred.t, ev.t[scored.t])}
    if len(scored.i):
        out["intention"] = M.intention_metrics(pred.i, ev.intention[scored.i])
        if fold_i is not None:
            out["intention"]["auc_per_fold"] = M.per_fold_auc(pred.i, ev.intention[scored.i], fold_i)
    return out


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
    #: ``"section/variable"`` -> :class:`~.families.Candidate`: a second model (e.g. the one in
    #: ``params/selected_model.yaml``) refitted on the same folds and scored as "model (selected)".
    selected: dict | None = None


def _collect(store: dict, path: tuple, value: float) -> None:
    node = store
    for p in path[:-1]:
        node = node.setdefault(p, {})
    node.setdefault(path[-1], []).append(value)


def _flatten(d: dict, prefix=()):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _flatten(v, prefix + (k,))
        else:
            yield prefix + (k,), v


def _summarise(store: dict) -> dict:
    """Lists of per-repeat values -> {mean, ci_low, ci_high} (same nesting)."""
    out: dict = {}
    for key, values in store.items():
        out[key] = _summarise(values) if isinstance(values, dict) else M.interval(values)
    return out


def evaluate(df, config: EvaluationConfig | None = None, data_path: str | None = None) -> dict:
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


def _positions(n_rows: int, rows: np.ndarray) -> np.ndarray:
    """Index of each event row inside ``rows`` (-1 where absent): maps rows to scored arrays."""
    out = np.full(n_rows, -1)
    out[rows] = np.arange(len(rows))
    return out


def _predict_fold(cm, ev: EventArrays, scored: ScoredRows, seq, kid, test_group: np.ndarray, row_groups,
                  positions, preds: dict) -> None:
    """Write ``cm``'s one-step and open-loop predictions for one fold's held-out riders into ``preds``.

    ``test_group``: boolean per rider (in the test fold); ``row_groups``: the rider of each scored
    w, t, i row; ``positions``: event row -> position among the scored w, t, i rows (-1 = not scored).
    """
    kernels = context_kernel_stack(cm)
    mw, mt, mi = (np.flatnonzero(test_group[g]) for g in row_groups)
    pw, pt, pi = one_step(cm, ev, scored.w[mw], scored.t[mt], scored.i[mi], kernels, kid)
    preds["one_step"].w[mw], preds["one_step"].t[mt], preds["one_step"].i[mi] = pw, pt, pi
    rows, ow, ot, oi = open_loop(cm, ev, np.flatnonzero(test_group), seq, kernels, kid)
    for target, pos, values in zip("wti", positions, (ow, ot, oi)):
        sel = pos[rows] >= 0
        getattr(preds["open_loop"], target)[pos[rows[sel]]] = values[sel]


def _evaluate(df, config: EvaluationConfig | None, data_path: str | None) -> dict:
    config = config or EvaluationConfig()
    started = time.perf_counter()
    ev = EventArrays.from_log(df)
    rng = np.random.default_rng(config.seed)
    layout = count_layout()
    per_group = count_matrix(layout, ev.row_sets(), ev.n_groups)
    total = per_group.sum(axis=0)
    scored = ScoredRows.of(ev)
    seq = ev.sequence_matrix()
    kid = ev.context_kernel_ids()
    row_fold_w, row_fold_t, row_fold_i = (ev.group[r] for r in (scored.w, scored.t, scored.i))
    # position of every event row inside the scored arrays (for the open-loop scatter)
    pos_w, pos_t, pos_i = (_positions(len(ev.group), rows) for rows in (scored.w, scored.t, scored.i))
    paper_rows = np.flatnonzero(ev.scooter & (ev.prev >= 0))

    metric_store: dict = {}
    folds_seen: list = []
    tests_seen: list = []
    protocol_store: dict = {}
    loglik_store: dict = {}
    baseline_store: dict = {}
    structure_keys = {s.name: [(ROW_KEY[s.network], spec) for spec in s.cpds] for s in ALL_STRUCTURES}
    rows_per_network = {"r_dbn": int(len(paper_rows)),
                        "o_dbn": int(np.sum(~ev.scooter & (ev.prev >= 0)))}

    iterator = range(config.repeats)
    if config.progress:
        iterator = tqdm(iterator, desc="wbt evaluate", unit="repeat", file=sys.stderr)
    for _ in iterator:
        fold_of_group = grouped_folds(ev.n_groups, config.folds, rng)
        onehot = np.zeros((config.folds, ev.n_groups))
        onehot[fold_of_group, np.arange(ev.n_groups)] = 1.0
        test_counts = onehot @ per_group
        train_counts = total[None, :] - test_counts
        tests_seen.append(test_counts)
        preds = {s: Predictions.empty(scored) for s in SETTINGS}
        fold_acc = {k: [] for k in TARGETS}
        fold_kernels = FK.compile_folds(FK.count_tables(train_counts, layout, config.prior))
        FK.predict_repeat(fold_kernels, 0, config.folds, fold_of_group, ev, scored, seq, kid, (pos_w, pos_t, pos_i),
                          preds)
        for f in range(config.folds):
            cm = fold_kernels.fold(f)
            test_paper = paper_rows[fold_of_group[ev.group[paper_rows]] == f]
            acc = fold_accuracy(train_counts[f], layout, config.prior, cm, ev, test_paper, rng)
            for k in TARGETS:
                fold_acc[k].append(acc[k])
        fold_i = fold_of_group[row_fold_i]
        folds_seen.append(fold_of_group)
        for setting in SETTINGS:
            for path, value in _flatten(score(preds[setting], ev, scored, fold_i)):
                _collect(metric_store, (setting,) + path, value)
        for k in TARGETS:
            accs = np.asarray(fold_acc[k], dtype=float)
            _collect(protocol_store, (k,), float(accs[np.isfinite(accs)].mean()) if np.isfinite(accs).any()
                     else float("nan"))
    # every structure's held-out log-likelihood, all repeats at once (each CPD's once)
    test_all = np.concatenate(tests_seen)
    per_entry = entry_logliks(total[None, :] - test_all, test_all, layout, config.prior)
    for r in range(config.repeats):
        fold_ll = {e: v[r * config.folds:(r + 1) * config.folds] for e, v in per_entry.items()}
        for name, keys in structure_keys.items():
            _collect(loglik_store, (name,), float(loglik_from_counts(None, test_all[:config.folds], layout, keys,
                                                                     config.prior, fold_ll).sum()))
    if config.baselines:
        # all repeats' folds are drawn first: the logistic fits of all 500 folds run batched
        repeats = BL.repeat_predictions(BL.Features.of(ev), ev, scored, folds_seen, config.folds)
        for fold_of_group, base_preds in zip(folds_seen, repeats):
            for (name, setting), p in base_preds.items():
                for path, value in _flatten(BL.score_partial(p, ev, scored, fold_of_group[row_fold_i])):
                    _collect(baseline_store, (name, setting) + path, value)
    selected_store: dict = {}
    if config.selected:
        _evaluate_selected(ev, scored, seq, kid, folds_seen, config, selected_store, pos_w, pos_t, pos_i)

    result: dict = {}
    protocol = _summarise(protocol_store)
    for k in TARGETS:
        protocol[k]["paper"] = PAPER_ACCURACY[k]
    protocol["description"] = (
        "the authors' protocol: forward-sample the fitted scooter network with no evidence, as many "
        "samples as the test fold has scooter events; sort samples and test values per column and count "
        "equal bins (a match of marginal distributions, not per-event prediction)")
    result["paper_protocol"] = protocol
    summary = _summarise(metric_store)
    result["one_step"], result["open_loop"] = summary["one_step"], summary["open_loop"]
    result["baselines"] = _summarise(baseline_store) if config.baselines else {}
    if config.selected:
        sel = _summarise(selected_store)
        result["selected"] = {"one_step": sel["one_step"], "open_loop": sel["open_loop"],
                              "loglik": sel["loglik"],
                              "choices": {k: c.as_dict() for k, c in config.selected.items()}}
    ll = _summarise(loglik_store)
    loglik = {"r_dbn": {**ll["r_dbn"], "paper": PAPER_LOGLIK["r_dbn"], "transitions": rows_per_network["r_dbn"]},
              "o_dbn": {**ll["o_dbn"], "paper": PAPER_LOGLIK["o_dbn"], "transitions": rows_per_network["o_dbn"]},
              "alternatives": {}}
    for s in ALTERNATIVES:
        loglik["alternatives"][s.name] = {**ll[s.name], "network": s.network, "description": s.description,
                                          "delta_vs_paper_structure": ll[s.name]["mean"] - ll[s.network]["mean"]}
    winners = {}
    for network in ("r_dbn", "o_dbn"):
        candidates = {network: ll[network]["mean"]}
        candidates.update({s.name: ll[s.name]["mean"] for s in ALTERNATIVES if s.network == network})
        winners[network] = max(candidates, key=candidates.get)
    loglik["winner"] = winners
    loglik["description"] = ("held-out log-likelihood (nats) of the rider variables (t[k-1], w[k-1] roots, i[k], "
                             "t[k], w[k]) summed over the test folds of one repeat; mean and 95% interval over "
                             "repeats")
    result["loglik"] = loglik
    result["meta"] = {
        "seed": config.seed, "folds": config.folds, "repeats": config.repeats,
        "prior": config.prior.as_dict(), "prior_description": config.prior.describe(),
        "data": str(data_path) if data_path is not None else None,
        "data_sha256": data_sha256(data_path) if data_path is not None else None,
        "participants": ev.n_groups, "events": int(len(ev.group)),
        "scored_events": {"wellbeing": int(len(scored.w)), "trust": int(len(scored.t)),
                          "intention": int(len(scored.i))},
        "estimator": "count-based posterior mean (= pgmpy BayesianEstimator, pinned in tests)",
        "interval": "2.5th-97.5th percentile over repeats",
        "seconds": round(time.perf_counter() - started, 3),
    }
    return result


def _evaluate_selected(ev, scored, seq, kid, folds_seen, config, store, pos_w, pos_t, pos_i) -> None:
    """Refit the selected families on every fold of every repeat (one batched fit per CPD) and
    score them exactly as the DBN: same folds, same events, same metrics."""
    layout = SEL.selection_layout()
    per_group = count_matrix(layout, ev.row_sets(), ev.n_groups)
    total = per_group.sum(axis=0)
    n_folds = config.folds
    tests = []
    for fold_of_group in folds_seen:
        onehot = np.zeros((n_folds, ev.n_groups))
        onehot[fold_of_group, np.arange(ev.n_groups)] = 1.0
        tests.append(onehot @ per_group)
    test = np.concatenate(tests)
    train = total[None, :] - test
    tables, loglik = SEL.fold_tables(train, layout, config.selected, test)
    kernels = FK.compile_folds(tables)
    row_fold = {k: ev.group[getattr(scored, k)] for k in ("w", "t", "i")}
    for r, fold_of_group in enumerate(folds_seen):
        preds = {s: Predictions.empty(scored) for s in SETTINGS}
        FK.predict_repeat(kernels, r * n_folds, n_folds, fold_of_group, ev, scored, seq, kid, (pos_w, pos_t, pos_i),
                          preds)
        fold_i = fold_of_group[row_fold["i"]]
        for setting in SETTINGS:
            for path, value in _flatten(score(preds[setting], ev, scored, fold_i)):
                _collect(store, (setting,) + path, value)
        for name, values in loglik.items():
            _collect(store, ("loglik", name), float(values[r * n_folds:(r + 1) * n_folds].sum()))


# --------------------------------------------------------------------------------------------
# Text output


def _fmt(entry: dict, digits: int = 3) -> str:
    return f"{entry['mean']:.{digits}f} [{entry['ci_low']:.{digits}f}, {entry['ci_high']:.{digits}f}]"


BIN_METRICS = ("accuracy", "within_one", "mae", "log_loss")
SELECTED_LABEL = "model (selected)"
INTENTION_METRICS = ("accuracy", "log_loss", "auc")


def metric_rows(result: dict) -> list[tuple[str, str, str, dict]]:
    """(method, setting, target, metrics) for the model and every baseline."""
    rows = []
    for setting in SETTINGS:
        for target in TARGETS:
            if target in result[setting]:
                rows.append(("model (DBN)", setting, target, result[setting][target]))
    for setting in SETTINGS:
        for target in TARGETS:
            if target in result.get("selected", {}).get(setting, {}):
                rows.append((SELECTED_LABEL, setting, target, result["selected"][setting][target]))
    for name, by_setting in result.get("baselines", {}).items():
        for setting, by_target in by_setting.items():
            for target, metrics in by_target.items():
                rows.append((name, setting, target, metrics))
    return rows


def format_summary(result: dict) -> str:
    """The human-readable report of :func:`evaluate` (what ``wbt evaluate`` prints)."""
    meta = result["meta"]
    lines = [f"data: {meta['data']}  sha256 {str(meta['data_sha256'])[:16]}...  "
             f"{meta['participants']} participants, {meta['events']} events",
             f"{meta['folds']}-fold CV grouped by participant x {meta['repeats']} repeats, seed {meta['seed']}, "
             f"prior {meta['prior_description']}; mean [2.5%, 97.5%] over repeats; {meta['seconds']:.1f} s", ""]
    lines.append("1. Paper's protocol (forward samples, no evidence, sorted per column; a distribution match):")
    for k in TARGETS:
        e = result["paper_protocol"][k]
        lines.append(f"   {k:<10} ours {_fmt(e)}   paper {e['paper']:.2f}")
    lines.append("")
    lines.append("2./3. Per-event prediction (model and baselines, same folds and events):")
    header = f"   {'method':<16} {'setting':<9} {'target':<10} " + "  ".join(
        f"{m:<21}" for m in ("accuracy", "within_one / -", "mae / log_loss", "log_loss / auc"))
    lines.append(header)
    for method, setting, target, m in metric_rows(result):
        names = BIN_METRICS if target != "intention" else ("accuracy", None, "log_loss", "auc")
        cells = [(_fmt(m[n]) if n else "-") for n in names]
        lines.append(f"   {method:<16} {setting:<9} {target:<10} " + "  ".join(f"{c:<21}" for c in cells))
    lines.append("")
    ll = result["loglik"]
    lines.append("4. Held-out log-likelihood (nats, rider variables, summed over test folds):")
    lines.append(f"   {'r_dbn (paper structure)':<26} {_fmt(ll['r_dbn'], 1)}   paper {ll['r_dbn']['paper']:.2f}")
    lines.append(f"   {'o_dbn (paper structure)':<26} {_fmt(ll['o_dbn'], 1)}   paper {ll['o_dbn']['paper']:.2f}")
    for name, e in ll["alternatives"].items():
        lines.append(f"   {name:<26} {_fmt(e, 1)}   ({e['delta_vs_paper_structure']:+.1f} vs {e['network']})")
    lines.append(f"   best: scooter network {ll['winner']['r_dbn']}, robot network {ll['winner']['o_dbn']}")
    if "selected" in result:
        sel = result["selected"]["loglik"]
        lines.append(f"   selected families, all rider CPDs (initial slice from first measurements): "
                     f"{_fmt(sel['total'], 1)}")
    return "\n".join(lines)
