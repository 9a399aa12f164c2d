"""Nested cross-validation of ``wbt select``: the selection repeated inside every outer fold.

Why: ``wbt select`` chooses each CPD's family, parents and prior by held-out log-likelihood on
splits of *all* riders, and ``wbt evaluate`` then scores the chosen model on splits of the same
riders -- the test riders helped choose, so that score is optimistic (the best of ~20-70
candidates per CPD).  Here the outer folds hold riders out of the selection too: for every outer
fold the whole selection (inner grouped folds x repeats, the same settings as ``wbt select``)
runs on the outer-training riders only, the chosen families are fitted on those riders, and the
outer test riders are scored one step ahead -- the honest estimate of what the *procedure*
delivers on new riders.  On the same outer folds it scores the baselines the README compares
with (logistic regression for w and t, persistence of the stated intention for the intention),
the paper's DBN, and the shipped selection's families refitted per fold (the non-nested,
optimistic figure), and it records which family every outer fold chose (the spread).

Intervals: for a difference (nested selection minus a baseline) the per-row log-losses are
averaged over the outer repeats (every scored row is tested once per repeat), then riders are
resampled (bootstrap, 2.5-97.5 percentiles) with every outer fold's selection and fitted models
held fixed: the intervals leave out the variation of re-selecting and refitting on resampled
riders.  Per-repeat values are reported beside them.  A difference is ``better`` or ``worse``
only when its interval excludes zero, else a ``tie`` (:func:`claim_verdict`).

Cost: the outer selections run in worker processes (:mod:`.outer_runs`, ``processes``); the
time is in docs/performance.md (``benchmarks/bench_nested.py``).
Log-losses in nats per scored event (lower is better).
"""

from __future__ import annotations

import os
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from ...model.definition import widen_for
from ..baselines.features import Features
from ..baselines.held_out import repeat_predictions
from ..crossval import fold_kernels as FK
from ..crossval.fold_models import count_layout
from ..crossval.folds import fold_test_counts, grouped_folds
from ..crossval.metrics import EPS
from ..crossval.predictions import SETTINGS, Predictions, ScoredRows, scored_positions
from ..data.event_arrays import EventArrays
from ..estimators.structures import Prior, count_matrix
from . import cpd_selection as SEL
from . import outer_runs as OR

#: (target, the baseline the README's claim is against) of the headline comparison.
CLAIMS = (("wellbeing", "logistic"), ("trust", "logistic"), ("intention", "persistence"))
#: Every baseline each target is compared with (the issue's list: logistic regression,
#: persistence, majority, and the Beta reputation for trust, which predicts nothing else).
BASELINES = {
    "wellbeing": ("logistic", "persistence", "majority"),
    "trust": ("logistic", "persistence", "majority", "beta_reputation"),
    "intention": ("persistence", "logistic", "majority"),
}
#: The models beside the nested rules that every claim is also made for: the paper's DBN and the
#: shipped selection refitted per outer fold (optimistic: its choice saw the test riders).
OPTIMISTIC = "selected (not nested, optimistic)"
FIXED_MODELS = ("paper DBN", OPTIMISTIC)
SETTING = "one_step"
#: z of the 2.5-97.5 percentile spread over repeats (spread / (2 z) = one standard deviation).
Z95 = 1.959963984540054


def best_rule(selection: dict) -> dict:
    """``wbt select``'s rule: every CPD's best held-out candidate."""
    return SEL.choices_of(selection)


def toward_paper_rule(selection: dict) -> dict:
    """Keep the paper's CPD unless the best candidate beats it by more than one standard deviation
    of the best's score over the selection's repeats (a one-SD rule toward the paper's CPD).

    Applied to the scores as selected (w[k]'s are those given the best t[k] table)."""
    out = {}
    for c in selection["cpds"]:
        best, mean, lo, hi = c.scores[0]
        sd = (hi - lo) / (2 * Z95)
        out[f"{c.section}/{c.spec.variable}"] = c.paper if c.score_of(c.paper) >= mean - sd else best
    return out


#: Choice rules applied to the same inner selection of every outer fold (name -> rule).
RULES = {"best": best_rule, "toward paper": toward_paper_rule}
NESTED = "selected (nested)"


def nested_name(rule: str) -> str:
    return NESTED if rule == "best" else f"{NESTED}, {rule}"


@dataclass(frozen=True)
class NestedConfig:
    """Outer folds x repeats; the inner selection's folds x repeats (``wbt select``'s defaults)."""

    outer_folds: int = 5
    outer_repeats: int = 3
    inner_folds: int = 5
    inner_repeats: int = 20
    seed: int = 0
    inner_seed: int = 1
    bootstrap: int = 2000
    progress: bool = False
    #: worker processes for the outer selections (the result does not depend on it)
    processes: int = 1
    #: the inner selections' fit tolerance (``FIT_TOL``; ``bench_nested.py --tolerances --nested``)
    tol: float = SEL.FIT_TOL

    def problem(self) -> str | None:
        for name in ("outer_folds", "inner_folds"):
            if not 2 <= getattr(self, name) <= 20:
                return f"{name} must be in [2, 20], got {getattr(self, name)}"
        for name in ("outer_repeats", "inner_repeats"):
            if not 1 <= getattr(self, name) <= 100:
                return f"{name} must be in [1, 100], got {getattr(self, name)}"
        if not 10 <= self.bootstrap <= 100_000:
            return f"bootstrap must be in [10, 100000], got {self.bootstrap}"
        if not 1e-14 <= self.tol <= 1e-3:
            return f"tol must be in [1e-14, 1e-3], got {self.tol}"
        if not 1 <= self.processes <= OR.MAX_PROCESSES:
            return f"processes must be in [1, {OR.MAX_PROCESSES}], got {self.processes}"
        return None


def _row_losses(pred, ev, scored) -> dict[str, np.ndarray]:
    """Negative log-probability (nats) of every scored row's observed value, per target."""
    out = {}
    if pred.w is not None:
        out["wellbeing"] = -np.log(np.clip(pred.w[np.arange(len(scored.w)), ev.w[scored.w]], EPS, 1.0))
    if pred.t is not None:
        out["trust"] = -np.log(np.clip(pred.t[np.arange(len(scored.t)), ev.t[scored.t]], EPS, 1.0))
    if pred.i is not None:
        y = ev.intention[scored.i]
        out["intention"] = -np.log(np.clip(np.where(y == 1, pred.i, 1.0 - pred.i), EPS, 1.0))
    return out


def _with_ip_axis(tables: dict) -> dict:
    """The intention table with the ``ip`` axis (repeated when a fold's choice has no ip parent), so
    folds that chose differently stack into one batch."""
    out = dict(tables)
    p_i = out[("r_dbn", "i[k]")]
    if p_i.ndim == 3:  # (n, i, w)
        out[("r_dbn", "i[k]")] = np.repeat(p_i[..., None], 3, axis=-1)
    return out


def _stack(per_fold: list[dict]) -> dict:
    """Fold tables stacked per CPD; where folds chose tables of different specs (the engine's and
    the wide one), all are widened first (the same numbers, see ``definition.widen_for``)."""
    out = {}
    for k in per_fold[0]:
        tables = [t[k] for t in per_fold]
        if len({tab.shape for tab in tables}) > 1:
            section, variable = k
            tables = [widen_for(section, tab, SEL._spec_of_shape(section, variable, tab), lead=1) for tab in tables]
        out[k] = np.concatenate(tables)
    return out


def _inner_events(df, ev: EventArrays, groups: np.ndarray) -> EventArrays:
    keep = {ev.participants[g] for g in groups}
    return EventArrays.from_log(df[df["participant"].astype(str).isin(keep)])


def _predict(kernels, fold_of_group, n_folds, ev, scored, seq, kid, positions):
    preds = {s: Predictions.empty(scored) for s in SETTINGS}
    FK.predict_repeat(kernels, 0, n_folds, fold_of_group, ev, scored, seq, kid, positions, preds)
    return preds[SETTING]


def nested_selection(
    df, cfg: NestedConfig = NestedConfig(), shipped_choices: dict | None = None, candidates=None
) -> dict:
    """Run the nested evaluation on a tidy event log; JSON-ready (see the module doc).

    ``shipped_choices``: the selection made on all riders (``params/selected_model.yaml``'s
    families), refitted per outer fold as the non-nested, optimistic row; ``candidates``: as
    :func:`.selection.select` (None = every candidate of :func:`.families.candidates_for`).
    """
    problem = cfg.problem()
    if problem:
        raise ValueError(problem)
    with threadpool_limits(limits=1):  # thousands of tiny fits: a threaded BLAS spins more than it computes
        return _nested(df, cfg, shipped_choices, candidates)


def _nested(df, cfg: NestedConfig, shipped_choices: dict | None, candidates) -> dict:
    started, cpu0 = time.perf_counter(), OR.cpu_seconds()
    ev = EventArrays.from_log(df)
    scored = ScoredRows.of(ev)
    seq, kid = ev.sequence_matrix(), ev.context_kernel_ids()
    positions = tuple(scored_positions(len(ev.group), rows) for rows in (scored.w, scored.t, scored.i))
    sel_layout = SEL.selection_layout()
    sel_groups = count_matrix(sel_layout, ev.row_sets(), ev.n_groups)
    paper_layout = count_layout()
    paper_groups = count_matrix(paper_layout, ev.row_sets(), ev.n_groups)
    rng = np.random.default_rng(cfg.seed)
    losses: dict[str, dict[str, list[np.ndarray]]] = {}
    chosen: list[dict] = []
    folds_seen = []
    selection_seconds = []

    def keep(name, pred):
        for target, v in _row_losses(pred, ev, scored).items():
            losses.setdefault(name, {}).setdefault(target, []).append(v)

    tasks = []
    for r in range(cfg.outer_repeats):
        fold_of_group = grouped_folds(ev.n_groups, cfg.outer_folds, rng)
        folds_seen.append(fold_of_group)
        for f in range(cfg.outer_folds):
            inner = _inner_events(df, ev, np.flatnonzero(fold_of_group != f))
            task = OR.InnerTask(r, f, inner, cfg.inner_folds, cfg.inner_repeats, cfg.inner_seed, candidates, cfg.tol)
            tasks.append(task)
    results, cost = OR.run_all(tasks, RULES, cfg.processes, cfg.progress)
    cost["inner_tolerance"] = sorted({res.tolerance for res in results})  # one value: cfg.tol
    by_position = {(res.repeat, res.fold): res for res in results}
    for r, fold_of_group in enumerate(folds_seen):
        test = fold_test_counts(fold_of_group, cfg.outer_folds, sel_groups)
        train = sel_groups.sum(axis=0)[None, :] - test
        per_fold: dict[str, list] = {rule: [] for rule in RULES}
        for f in range(cfg.outer_folds):
            res = by_position[(r, f)]
            selection_seconds.append(res.seconds)
            for rule, choices in res.choices.items():
                chosen.append({"rule": rule, "repeat": r, "fold": f, **{k: c.label() for k, c in choices.items()}})
                per_fold[rule].append(_with_ip_axis(SEL.fold_tables(train[f : f + 1], sel_layout, choices)))
        for rule in RULES:
            kernels = FK.compile_folds(_stack(per_fold[rule]))
            keep(nested_name(rule), _predict(kernels, fold_of_group, cfg.outer_folds, ev, scored, seq, kid, positions))
        if shipped_choices:
            tables = _with_ip_axis(SEL.fold_tables(train, sel_layout, shipped_choices))
            keep(
                "selected (not nested, optimistic)",
                _predict(FK.compile_folds(tables), fold_of_group, cfg.outer_folds, ev, scored, seq, kid, positions),
            )
        p_test = fold_test_counts(fold_of_group, cfg.outer_folds, paper_groups)
        p_train = paper_groups.sum(axis=0)[None, :] - p_test
        kernels = FK.compile_folds(FK.count_tables(p_train, paper_layout, Prior()))
        keep("paper DBN", _predict(kernels, fold_of_group, cfg.outer_folds, ev, scored, seq, kid, positions))
    for store in repeat_predictions(Features.of(ev), ev, scored, folds_seen, cfg.outer_folds):
        for name in ("logistic", "persistence", "majority", "beta_reputation"):
            keep(name, store[(name, SETTING)])
    cost["wall_seconds_total"] = round(time.perf_counter() - started, 1)
    cost["cpu_seconds"] = round(OR.cpu_seconds() - cpu0, 1)
    return _summary(ev, scored, losses, chosen, cfg, selection_seconds, cost)


def _rows_group(ev, scored) -> dict[str, np.ndarray]:
    return {"wellbeing": ev.group[scored.w], "trust": ev.group[scored.t], "intention": ev.group[scored.i]}


def _bootstrap_mean(values: np.ndarray, group: np.ndarray, n_groups: int, boot: np.ndarray) -> tuple[float, float]:
    """2.5-97.5 percentiles of the mean of ``values`` over rider resamples (``boot``: (B, riders) counts)."""
    s = np.bincount(group, weights=values, minlength=n_groups)
    c = np.bincount(group, minlength=n_groups).astype(float)
    reps = (boot @ s) / (boot @ c)
    lo, hi = np.percentile(reps, [2.5, 97.5])
    return float(lo), float(hi)


def _summary(ev, scored, losses, chosen, cfg, selection_seconds, cost: dict) -> dict:
    groups = _rows_group(ev, scored)
    rng = np.random.default_rng([cfg.seed, 7])
    draws = rng.integers(0, ev.n_groups, size=(cfg.bootstrap, ev.n_groups))
    boot = np.stack([np.bincount(d, minlength=ev.n_groups) for d in draws]).astype(float)
    models: dict[str, dict[str, dict]] = {}
    for name, per_target in losses.items():
        models[name] = {}
        for target, reps in per_target.items():
            mean_rows = np.mean(reps, axis=0)
            lo, hi = _bootstrap_mean(mean_rows, groups[target], ev.n_groups, boot)
            models[name][target] = {
                "log_loss": float(mean_rows.mean()),
                "ci_low": lo,
                "ci_high": hi,
                "per_repeat": [float(v.mean()) for v in reps],
            }
    claims = _claims(losses, groups, ev.n_groups, boot)
    spread = _spread(chosen)
    return {
        "models": models,
        "claims": claims,
        "choices": chosen,
        "spread": spread,
        "meta": {
            "outer_folds": cfg.outer_folds,
            "outer_repeats": cfg.outer_repeats,
            "inner_folds": cfg.inner_folds,
            "inner_repeats": cfg.inner_repeats,
            "seed": cfg.seed,
            "inner_seed": cfg.inner_seed,
            "bootstrap": cfg.bootstrap,
            "participants": ev.n_groups,
            "setting": SETTING,
            "unit": "nats per scored event (lower is better)",
            "interval": "2.5-97.5 percentiles of a rider bootstrap of the repeat-averaged per-row losses",
            "seconds": cost["wall_seconds_total"],
            "seconds_per_selection": round(float(np.mean(selection_seconds)), 1) if selection_seconds else None,
            "selections_wall_seconds": cost["wall_seconds"],
            "cpu_seconds": cost["cpu_seconds"],
            "inner_tolerance": cost["inner_tolerance"],
            "processes": cost["processes"],
            "load_average": cost["load_average"],
        },
    }


def _claims(losses, groups, n_groups: int, boot) -> list[dict]:
    """Each (target, baseline) of :data:`CLAIMS` then :data:`BASELINES` for every nested rule, the
    paper's DBN and the optimistic refit:
    the paired difference of log-losses with its rider-bootstrap interval and per-repeat values."""
    claims = []
    pairs = list(CLAIMS) + [(t, b) for t, bases in BASELINES.items() for b in bases if (t, b) not in CLAIMS]
    for target, base in pairs:
        for name in [nested_name(rule) for rule in RULES] + list(FIXED_MODELS):
            if name not in losses or target not in losses[name] or target not in losses.get(base, {}):
                continue
            diff = [a - b for a, b in zip(losses[name][target], losses[base][target])]
            mean_rows = np.mean(diff, axis=0)
            lo, hi = _bootstrap_mean(mean_rows, groups[target], n_groups, boot)
            per_repeat = [float(d.mean()) for d in diff]
            claims.append(
                {
                    "target": target,
                    "model": name,
                    "baseline": base,
                    "difference": float(mean_rows.mean()),
                    "ci_low": lo,
                    "ci_high": hi,
                    "per_repeat": per_repeat,
                    "better_in_repeats": int(sum(d < 0 for d in per_repeat)),
                    # better only when the whole interval is below zero: a tie is a tie
                    "beats_baseline": bool(hi < 0),
                    "verdict": "better" if hi < 0 else ("worse" if lo > 0 else "tie"),
                }
            )
    return claims


def claim_verdict(claim: dict) -> str:
    """``better`` / ``worse`` when the rider-bootstrap interval of the difference excludes zero,
    ``tie`` when it spans it (whatever the point estimate's sign)."""
    if claim["ci_high"] < 0:
        return "better"
    return "worse" if claim["ci_low"] > 0 else "tie"


def _spread(chosen: list[dict]) -> dict:
    """Per rule and CPD: how many distinct candidates the outer folds chose, and how often each."""
    spread: dict = {}
    for rule in RULES:
        rows = [row for row in chosen if row["rule"] == rule]
        spread[rule] = {}
        for key in sorted({k for row in rows for k in row if k not in ("rule", "repeat", "fold")}):
            counts = Counter(row[key] for row in rows)
            ordered = dict(sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))
            spread[rule][key] = {"distinct": len(counts), "counts": ordered}
    return spread


def summary_lines(res: dict) -> list[str]:
    """Plain-text lines of a nested run (the CLI prints them)."""
    m = res["meta"]
    lines = [
        f"nested selection: {m['outer_folds']}-fold x {m['outer_repeats']} outer repeats (seed {m['seed']}), "
        f"inner {m['inner_folds']}-fold x {m['inner_repeats']} (seed {m['inner_seed']}), {m['participants']} riders; "
        "one-step log-loss, nats, 95 % rider-bootstrap intervals (the fold models held fixed)",
    ]
    for name, per_target in res["models"].items():
        parts = [f"{t} {v['log_loss']:.3f} [{v['ci_low']:.3f}, {v['ci_high']:.3f}]" for t, v in per_target.items()]
        lines.append(f"  {name}: " + "; ".join(parts))
    for c in res["claims"]:
        verdict = claim_verdict(c)
        lines.append(
            f"  {c['model']} - {c['baseline']}, {c['target']}: {c['difference']:+.4f} "
            f"[{c['ci_low']:+.4f}, {c['ci_high']:+.4f}] ({verdict}; better in {c['better_in_repeats']} of "
            f"{len(c['per_repeat'])} repeats)"
        )
    for rule, per_cpd in res["spread"].items():
        n = sum(1 for row in res["choices"] if row["rule"] == rule)
        for key, s in per_cpd.items():
            top = ", ".join(f"{label} x{c}" for label, c in list(s["counts"].items())[:3])
            lines.append(f"  rule {rule!r}, chosen for {key}: {s['distinct']} distinct over {n} outer folds ({top})")
    lines.append(
        f"took {m['seconds']:.1f} s wall ({m.get('cpu_seconds', float('nan')):.1f} s CPU, this process and its "
        f"{m.get('processes', 1)} worker process(es); {m['seconds_per_selection']} s per selection); load average "
        + " ".join(f"{x:.2f}" for x in m.get("load_average", []))
        + f" on {os.cpu_count()} CPUs"
    )
    return lines
