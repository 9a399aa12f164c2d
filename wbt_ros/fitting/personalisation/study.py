"""Does a rider's first ride improve the prediction of their second?  Held out by rider.

For each of ``folds`` folds of riders (never in both train and test): the population model
is fitted on the other riders (counts, BDeu ESS 20 as the shipped model); each test rider's
first ride is smoothed under it (``observed``: actions and stated intentions only;
``measured``: also every measurement) and their model personalised at strength ``s``; the
second ride is scored one step ahead (given the measured previous state and the event's
action and stated intention, as ``wbt evaluate``'s one-step): log-loss and exact-bin accuracy
for ``w`` and ``t`` (both events) and the intention (the scooter event), against the
population model and per-rider persistence (the rider's own previous bin / intention, mixed
with uniform at the training fold's rate, as the evaluation's baseline).

``s`` is chosen **inside the training riders** (nested): an inner split of them, each inner
test rider personalised on ride 1 and the log-evidence of their whole second ride summed; the
best ``s`` of the grid (``inf`` = no personalisation) is used for the outer test riders.
Intervals: 95 % percentile intervals of the mean over riders resampled (rider bootstrap),
paired for differences.
"""

from __future__ import annotations

import math

import numpy as np

from ...engine.kernels import CompiledModel
from ...model.definition import N_BINS, alignment
from ...riders.posterior import rider_model
from ...riders.smoothing import smooth_trip
from ..baselines.simple import persistence_bins, persistence_intention
from ..crossval.folds import grouped_folds
from ..estimators.fit import fit_counts
from .fair_baselines import BASELINES, baseline_scores
from .study_riders import StudyRiders, study_riders

#: Strengths tried (pseudo-counts per CPD column); inf = the population model.
STRENGTH_GRID = (0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0, math.inf)
TARGETS = ("w", "t", "i")
#: The personalised variants: (model name, setting, how ride 1 starts; see :data:`.study_riders.STARTS`).
VARIANTS = (
    ("personalised_observed", "observed", "prior"),
    ("personalised_measured", "measured", "prior"),
    ("personalised_measured_start", "measured", "measured"),
)
MODELS = ("population", *(v[0] for v in VARIANTS), "persistence", *BASELINES)
_EPS = 1e-12


def _fit(df, riders: StudyRiders, rows: np.ndarray):
    keep = df["participant"].isin([riders.ids[r] for r in rows])
    return fit_counts(df[keep])


def _ride1_one_step(cm: CompiledModel, riders: StudyRiders, r: int) -> dict[str, list[tuple[np.ndarray, int]]]:
    """Per target: [(predicted distribution, truth)] over ride 1's scored events."""
    out: dict[str, list[tuple[np.ndarray, int]]] = {"w": [], "t": [], "i": []}
    for k in (2, 3):
        s_prev = riders.w[r, k - 1] * N_BINS + riders.t[r, k - 1]
        a = int(riders.action[r, k])
        if k == 2:
            row = cm.o_joint[a][s_prev]
        else:
            i = int(riders.intention[r, k])
            row = cm.r_joint[a, alignment(i, a)][s_prev]
            p_yes = float(cm.p_intention[1, riders.w[r, k - 1]])
            out["i"].append((np.array([1.0 - p_yes, p_yes]), i))
        joint = row.reshape(N_BINS, N_BINS)
        out["w"].append((joint.sum(axis=1), int(riders.w[r, k])))
        out["t"].append((joint.sum(axis=0), int(riders.t[r, k])))
    return out


def _scores(predictions) -> dict[str, tuple[float, float]]:
    """Per target: (mean log-loss, exact-bin accuracy) of one rider's predictions."""
    out = {}
    for target, pairs in predictions.items():
        losses = [-math.log(max(float(p[y]), _EPS)) for p, y in pairs]
        hits = [float(int(np.argmax(p)) == y) for p, y in pairs]
        out[target] = (float(np.mean(losses)), float(np.mean(hits)))
    return out


def _persistence(riders: StudyRiders, train: np.ndarray, r: int):
    """Per-rider persistence's predictions of ride 1 (mixing rates from the training riders)."""
    out: dict[str, list] = {"w": [], "t": [], "i": []}
    for target, bins in (("w", riders.w), ("t", riders.t)):
        prev = bins[train][:, 0:3].ravel()
        truth = bins[train][:, 1:4].ravel()
        for k in (2, 3):
            p = persistence_bins(np.array([bins[r, k - 1]]), prev, truth)[0]
            out[target].append((p, int(bins[r, k])))
    p_yes = float(
        persistence_intention(riders.intention[[r], 1], riders.intention[train, 1], riders.intention[train, 3])[0]
    )
    out["i"].append((np.array([1.0 - p_yes, p_yes]), int(riders.intention[r, 3])))
    return out


def choose_strength(
    df, riders: StudyRiders, train: np.ndarray, setting: str, inner_folds: int, rng, start: str = "prior"
) -> tuple:
    """The grid's ``s`` with the highest summed log-evidence of the second rides of inner
    held-out riders personalised on their first; returns (s, {s: summed log-evidence})."""
    fold = grouped_folds(len(train), inner_folds, rng)
    totals = dict.fromkeys(STRENGTH_GRID, 0.0)
    for f in range(inner_folds):
        population = _fit(df, riders, train[fold != f])
        cm = CompiledModel.from_model(population)
        for r in map(int, train[fold == f]):
            counts = smooth_trip(cm, riders.trip(r, 0, setting, start)).counts
            second = riders.trip(r, 1, "measured", start)
            for s in STRENGTH_GRID:
                model = rider_model(population, counts, s)
                totals[s] += smooth_trip(CompiledModel.from_model(model), second).log_evidence
    best = max(STRENGTH_GRID, key=lambda s: totals[s])
    return best, totals


def per_rider_scores(df, folds: int = 5, inner_folds: int = 5, seed: int = 0, progress=None) -> dict:
    """Scores of every rider under every model: ``scores[model][target]`` = (n, 2) array of
    (log-loss, accuracy); ``strengths[setting]`` = the ``s`` chosen in each outer fold."""
    riders = study_riders(df)
    rng = np.random.default_rng(seed)
    fold = grouped_folds(len(riders), folds, rng)
    scores = {m: {t: np.full((len(riders), 2), np.nan) for t in TARGETS} for m in MODELS}
    strengths: dict[str, list] = {v[0]: [] for v in VARIANTS}
    evidence: dict[str, list] = {v[0]: [] for v in VARIANTS}
    sigmas: list[dict] = []
    for f in range(folds):
        train, test = np.flatnonzero(fold != f), np.flatnonzero(fold == f)
        population = _fit(df, riders, train)
        cm = CompiledModel.from_model(population)
        chosen = {}
        for name, setting, start in VARIANTS:
            chosen[name], totals = choose_strength(df, riders, train, setting, inner_folds, rng, start)
            strengths[name].append(chosen[name])
            evidence[name].append({str(s): v for s, v in totals.items()})
        fair = baseline_scores(riders, train, test)
        sigmas.append(fair["sigma"])
        for r in map(int, test):
            _store(scores["population"], r, _scores(_ride1_one_step(cm, riders, r)))
            _store(scores["persistence"], r, _scores(_persistence(riders, train, r)))
            for name, setting, start in VARIANTS:
                counts = smooth_trip(cm, riders.trip(r, 0, setting, start)).counts
                rider_cm = CompiledModel.from_model(rider_model(population, counts, chosen[name]))
                _store(scores[name], r, _scores(_ride1_one_step(rider_cm, riders, r)))
            for name in BASELINES:
                _store(scores[name], r, {t: fair["scores"][name][t][r] for t in TARGETS})
        if progress:
            progress(f + 1, folds)
    return {
        "scores": scores,
        "strengths": strengths,
        "inner_evidence": evidence,
        "online_sigma": sigmas,
        "riders": len(riders),
    }


def _store(table, r: int, scored) -> None:
    for target, (loss, acc) in scored.items():
        table[target][r] = (loss, acc)


def _interval(samples: np.ndarray) -> dict[str, float]:
    return {
        "mean": float(samples[0]),
        "ci_low": float(np.percentile(samples[1:], 2.5)),
        "ci_high": float(np.percentile(samples[1:], 97.5)),
    }


def summarise(per_rider: dict, bootstrap: int = 2000, seed: int = 0) -> dict:
    """Means with rider-bootstrap intervals, and paired differences against the population."""
    scores = per_rider["scores"]
    n = per_rider["riders"]
    rng = np.random.default_rng(seed)
    draws = np.vstack([np.arange(n), rng.integers(0, n, size=(bootstrap, n))])  # row 0: the sample itself
    out: dict = {"metrics": {}, "difference_vs_population": {}}
    for model in MODELS:
        out["metrics"][model] = {}
        for target in TARGETS:
            values = scores[model][target]
            out["metrics"][model][target] = {
                metric: _interval(values[draws, j].mean(axis=1)) for j, metric in enumerate(("log_loss", "accuracy"))
            }
        if model == "population":
            continue
        out["difference_vs_population"][model] = {}
        for target in TARGETS:
            diff = scores[model][target] - scores["population"][target]
            out["difference_vs_population"][model][target] = {
                metric: _interval(diff[draws, j].mean(axis=1)) for j, metric in enumerate(("log_loss", "accuracy"))
            }
    out["difference_vs_baselines"] = {}
    for model in ("personalised_measured", "personalised_measured_start"):
        out["difference_vs_baselines"][model] = {}
        for base in BASELINES:
            out["difference_vs_baselines"][model][base] = {}
            for target in TARGETS:
                diff = scores[model][target] - scores[base][target]
                out["difference_vs_baselines"][model][base][target] = {
                    metric: _interval(diff[draws, j].mean(axis=1)) for j, metric in enumerate(("log_loss", "accuracy"))
                }
    out["strengths"] = {k: [None if math.isinf(s) else s for s in v] for k, v in per_rider["strengths"].items()}
    out["online_sigma"] = per_rider.get("online_sigma", [])
    out["riders"] = n
    return out
