"""Off-policy evaluation on the study: what would riders' well-being and trust have been under
another scooter policy?  The real-data answer to "does the recommendation help?".

Why it is possible: the study assigned the scooter's action by design -- every ride's
``drive_name`` digit 3 is one of the balanced conditions, independent of the rider and of the
stated intention -- so each scooter decision has a known propensity ``P(yield) = 1/2``
(``propensity``; the data's share is printed beside it).  For a policy ``pi`` that is a function
of what the node would have known at the decision, the importance weight of a logged decision
is ``rho = pi(a_logged | h) / 1/2``; for a deterministic policy 2 when it agrees, else 0.

Estimands (outcomes are the rider's answers after the scooter event, binned, on [0, 1]):

* **per decision**: mean over the study's scooter decisions of ``E[Y | h, a = pi(h)]`` with the
  rider's real history ``h`` -- one decision changed, everything before it as it happened;
  estimators: IS ``mean(rho Y)``, self-normalised WIS ``sum(rho Y) / sum(rho)``, doubly robust
  ``mean(Q(h, pi(h)) + rho (Y - Q(h, a)))``, and the model alone (DM, ``mean Q(h, pi(h))``);
* **trip end**: the answer after a rider's last scooter event with ``pi`` taking *every* scooter
  decision of the trip: sequential IS with the product of the trip's weights (0 or 4 for the
  study's two decisions), its self-normalised form, and the sequential doubly robust estimate
  of :mod:`.trip`.

Held out: riders are split into ``folds`` groups (seeded); the CIM policies and the outcome model
``Q`` for a rider come from a model fitted on the other folds only: the shipped model's own
CPD families refitted (a model from ``wbt select``, whose file records them), else count-based
with the shipped model's prior.  ``Q(h, a)`` is the fold model's one-step prediction from the rider's *measured*
previous w and t, the action and the stated intention.  The policies see what the node sees:
its belief filtered from the prior on the logged robot and scooter actions and intentions so
far (no self-reports), and the stated intention.  Intervals: 2.5-97.5 percentiles of a
bootstrap over riders (fold models held fixed).

The parts: the logged decisions (:mod:`.decisions`), the node's beliefs and the outcome model
(:mod:`.outcome`), the policies (:mod:`.policies`), the settings (:mod:`.config`) and the
sequential doubly robust estimate at the trip end (:mod:`.trip`); this module fits the fold
models, runs the estimators and assembles the JSON-ready result.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from ...engine.kernels import CompiledModel
from ...model.definition import BIN_VALUES
from ...model.model_file import WBTModel
from ..data.event_arrays import EventArrays
from ..estimators.fit import fit_counts
from ..selection.cpd_selection import choices_from_model, fit_chosen
from .config import POLICIES, OPEConfig
from .decisions import Decisions, decisions_of, log_arrays, model_contexts
from .outcome import OUTCOMES, node_beliefs, outcome_model
from .policies import policy_actions, policy_probability
from .trip import trip_end_dr

if TYPE_CHECKING:  # annotations only
    import pandas as pd

#: (kind, action, intention) of the logged trips, and the (wellbeing, trust) answers as bins
Arrays3 = tuple[np.ndarray, np.ndarray, np.ndarray]
Arrays2 = tuple[np.ndarray, np.ndarray]


def evaluate_policies(
    df: pd.DataFrame, shipped: WBTModel | None = None, cfg: OPEConfig | None = None, policies=None
) -> dict:
    """Every policy's estimates, JSON-ready (see the module doc); ``cfg`` defaults to ``OPEConfig()``."""
    cfg = OPEConfig() if cfg is None else cfg
    dec, logged = decisions_of(df)
    _, _, _, _, w_bins, t_bins = log_arrays(df)
    if len(dec.trip) == 0:
        raise ValueError("off-policy evaluation: the log has no scooter decisions")
    names = [p for p, _ in POLICIES] if policies is None else list(policies)
    if shipped is None:
        names = [p for p in names if not p.startswith("shipped-")]
    answers = (w_bins, t_bins)
    chosen, q, dr_end = _held_out(df, dec, logged, answers, names, cfg, _fold_fitter(shipped, cfg))
    if shipped is not None and any(p.startswith("shipped-") for p in names):
        _in_sample(shipped, dec, logged, answers, names, cfg, chosen, dr_end)
    _fixed_actions(names, dec, chosen)
    results = _policy_results(names, dec, chosen, q, dr_end, cfg)
    _paired_differences(results)
    meta = _meta(dec, cfg)
    meta["fold_models"] = "the shipped model's families, refitted" if _families_of(shipped) else "counts"
    return {"policies": _strip(results), "meta": meta}


def _families_of(shipped: WBTModel | None) -> dict | None:
    """The CPD choices a ``wbt select`` model file records (None for a count-fitted model)."""
    if shipped is None or not shipped.families:
        return None
    try:
        return choices_from_model(shipped)
    except ValueError:
        return None


def _fold_fitter(shipped: WBTModel | None, cfg: OPEConfig):
    """``train log -> fold model``: the shipped model's families refitted on the training riders
    when its file records them (so the held-out rows are scored by the model that was chosen),
    else the count fit with ``cfg``'s prior."""
    choices = _families_of(shipped)
    if choices is None or shipped is None:
        return lambda train: fit_counts(train, cfg.prior, alpha=cfg.alpha, ess=cfg.ess)
    return lambda train: fit_chosen(EventArrays.from_log(train), choices, shipped)


def _held_out(
    df: pd.DataFrame,
    dec: Decisions,
    logged: Arrays3,
    answers: Arrays2,
    names: list[str],
    cfg: OPEConfig,
    fit_fold: Callable[[pd.DataFrame], Any],
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Fold by fold, a model fitted without the fold's riders: their model-based policies' actions,
    the outcome model ``Q`` and the trip-end doubly robust estimate of every policy."""
    kind, action, intention = logged
    rng = np.random.default_rng(cfg.seed)
    fold_of_trip = np.empty(dec.n_trips, dtype=np.int64)
    fold_of_trip[rng.permutation(dec.n_trips)] = np.arange(dec.n_trips) % cfg.folds
    pids = np.unique(df["participant"].astype(str).to_numpy())
    chosen = {p: np.zeros(len(dec.trip), dtype=np.int64) for p in names}
    q = {o: np.zeros((len(dec.trip), 2)) for o in OUTCOMES}
    dr_end = {p: np.full((dec.n_trips, 2), np.nan) for p in names}
    for f in range(cfg.folds):
        test_trips = np.flatnonzero(fold_of_trip == f)
        train = df[~df["participant"].astype(str).isin(set(pids[test_trips]))]
        cm = CompiledModel.from_model(fit_fold(train))
        rows = np.flatnonzero(np.isin(dec.trip, test_trips))
        wt, wo = node_beliefs(cm, kind, action, intention, dec)
        qf = outcome_model(cm, dec, rows, wt[rows])
        for o in OUTCOMES:
            q[o][rows] = qf[o]
        for p in names:
            if p.startswith(("cim-", "lookahead")):
                ctx = model_contexts(cm, dec)[rows]
                chosen[p][rows] = policy_actions(p, cm, wt[rows], wo[rows], dec.intention[rows], cfg, ctx)
            if not p.startswith("shipped-"):
                dr_end[p][test_trips] = trip_end_dr(
                    cm, policy_probability(p, cm, cfg), *logged, *answers, test_trips, cfg.propensity
                )
    return chosen, q, dr_end


def _in_sample(
    shipped: WBTModel,
    dec: Decisions,
    logged: Arrays3,
    answers: Arrays2,
    names: list[str],
    cfg: OPEConfig,
    chosen: dict[str, np.ndarray],
    dr_end: dict[str, np.ndarray],
) -> None:
    """The ``shipped-*`` policies: the shipped model (fitted on every rider) on every trip."""
    cm = CompiledModel.from_model(shipped)
    wt, wo = node_beliefs(cm, *logged, dec)
    for p in names:
        if p.startswith("shipped-"):
            chosen[p] = policy_actions(p, cm, wt, wo, dec.intention, cfg, model_contexts(cm, dec))
            dr_end[p] = trip_end_dr(
                cm, policy_probability(p, cm, cfg), *logged, *answers, np.arange(dec.n_trips), cfg.propensity
            )


def _fixed_actions(names, dec: Decisions, chosen) -> None:
    """The actions of the policies that need no model."""
    for p in names:
        if p == "follow-intention":
            chosen[p] = np.where(dec.intention >= 0, dec.intention, 1)
        elif p == "always-yield":
            chosen[p] = np.ones(len(dec.trip), dtype=np.int64)
        elif p == "always-unyield":
            chosen[p] = np.zeros(len(dec.trip), dtype=np.int64)


def _policy_results(names, dec: Decisions, chosen, q, dr_end, cfg: OPEConfig) -> dict:
    """Per policy: the estimates with rider-bootstrap intervals, its yield share and agreement."""
    e = cfg.propensity
    p_logged = np.where(dec.action == 1, e, 1 - e)
    boot = np.random.default_rng([cfg.seed, 1]).integers(0, dec.n_trips, size=(cfg.bootstrap, dec.n_trips))
    boot_counts = np.stack([np.bincount(b, minlength=dec.n_trips) for b in boot])  # (B, trips)
    results = {}
    for p in names:
        if p == "study-random":
            pi_logged = np.full(len(dec.trip), 0.5)
            pi_yield = np.full(len(dec.trip), 0.5)
        else:
            pi_logged = (chosen[p] == dec.action).astype(float)
            pi_yield = (chosen[p] == 1).astype(float)
        rho = pi_logged / p_logged
        results[p] = _estimates(dec, rho, pi_yield, q, boot_counts)
        for n_o, o in enumerate(OUTCOMES):
            v = dr_end[p][:, n_o]
            ok = ~np.isnan(v)
            results[p]["trip_end"][o]["dr"] = _ratio_with_ci(
                np.arange(dec.n_trips), np.where(ok, v, 0.0), ok.astype(float), boot_counts, dec.n_trips
            )
        results[p]["yield_share"] = float(pi_yield.mean())
        results[p]["agreement_with_logged"] = float(np.mean(pi_logged))
        results[p]["description"] = dict(POLICIES).get(p, p).replace("H events", f"H = {cfg.horizon}")
        if "follow-intention" in chosen and p != "study-random":
            results[p]["same_actions_as_follow_intention"] = bool((chosen[p] == chosen["follow-intention"]).all())
    return results


def _paired_differences(results: dict) -> None:
    """Every policy against the logged (random) one and against always-yield, on the same resampled riders."""
    for base_name, key in (("study-random", "vs_study_random"), ("always-yield", "vs_always_yield")):
        if base_name not in results:
            continue
        base = results[base_name]
        for r in results.values():
            r[key] = {
                "per_decision_dr": {
                    o: _difference(r["per_decision"][o]["dr"], base["per_decision"][o]["dr"]) for o in OUTCOMES
                },
                "trip_end_wis": {o: _difference(r["trip_end"][o]["wis"], base["trip_end"][o]["wis"]) for o in OUTCOMES},
                "trip_end_dr": {o: _difference(r["trip_end"][o]["dr"], base["trip_end"][o]["dr"]) for o in OUTCOMES},
            }


def _meta(dec: Decisions, cfg: OPEConfig) -> dict:
    return {
        "riders": int(dec.n_trips),
        "decisions": int(len(dec.trip)),
        "propensity": cfg.propensity,
        "logged_yield_share": float(np.mean(dec.action == 1)),
        "folds": cfg.folds,
        "seed": cfg.seed,
        "bootstrap": cfg.bootstrap,
        "yield_cost": cfg.yield_cost,
        "horizon": cfg.horizon,
        "prior": {"type": cfg.prior, "ess": cfg.ess, "alpha": cfg.alpha},
        "outcome_scale": "bin value on [0, 1] of the answer after the scooter event",
    }


def _estimates(dec: Decisions, rho, pi_yield, q, boot_counts) -> dict:
    """IS / WIS / DR / DM per decision and sequential IS / WIS at the trip end, with bootstrap intervals."""
    n_trips = dec.n_trips
    out: dict = {"per_decision": {}, "trip_end": {}}
    seq = np.ones(len(dec.trip))
    for j in range(len(dec.trip)):  # product of the trip's weights up to and including decision j
        seq[j] = rho[j] * (seq[j - 1] if j > 0 and dec.trip[j - 1] == dec.trip[j] else 1.0)
    ess = float(rho.sum() ** 2 / (rho**2).sum()) if (rho > 0).any() else 0.0
    out["effective_sample_size"] = ess
    for o, ycol in (("wellbeing", dec.y_w), ("trust", dec.y_t)):
        ok = ycol >= 0
        y = np.where(ok, BIN_VALUES[np.maximum(ycol, 0)], 0.0)
        qo = q[o]
        q_pi = qo[:, 1] * pi_yield + qo[:, 0] * (1 - pi_yield)
        q_a = qo[np.arange(len(ycol)), dec.action]
        terms = {
            "is": (rho * y, ok.astype(float)),
            "wis": (rho * y, rho * ok),
            "dr": (q_pi + rho * (y - q_a), ok.astype(float)),
            "dm": (q_pi, ok.astype(float)),
        }
        per = {}
        for name, (num, den) in terms.items():
            per[name] = _ratio_with_ci(dec.trip, num * ok, den, boot_counts, n_trips)
        out["per_decision"][o] = per
        end = dec.last & ok
        out["trip_end"][o] = {
            "is": _ratio_with_ci(dec.trip, seq * y * end, end.astype(float), boot_counts, n_trips),
            "wis": _ratio_with_ci(dec.trip, seq * y * end, seq * end, boot_counts, n_trips),
        }
    out["trip_end"]["effective_sample_size"] = (
        float((seq[dec.last]).sum() ** 2 / (seq[dec.last] ** 2).sum()) if (seq[dec.last] > 0).any() else 0.0
    )
    return out


def _ratio_with_ci(trip, num, den, boot_counts, n_trips) -> dict:
    """sum(num) / sum(den) over decisions, and over bootstrap resamples of riders."""
    num_t = np.bincount(trip, weights=num, minlength=n_trips)
    den_t = np.bincount(trip, weights=den, minlength=n_trips)
    est = float(num_t.sum() / den_t.sum()) if den_t.sum() > 0 else float("nan")
    bn, bd = boot_counts @ num_t, boot_counts @ den_t
    with np.errstate(invalid="ignore", divide="ignore"):
        vals = bn / bd
    vals = vals[np.isfinite(vals)]
    lo, hi = np.percentile(vals, [2.5, 97.5]) if len(vals) else (np.nan, np.nan)
    return {"mean": est, "ci_low": float(lo), "ci_high": float(hi), "_replicates": bn / np.where(bd > 0, bd, np.nan)}


def _difference(a: dict, b: dict) -> dict:
    """a - b with the interval of the paired bootstrap (same resampled riders)."""
    d = a["_replicates"] - b["_replicates"]
    d = d[np.isfinite(d)]
    lo, hi = np.percentile(d, [2.5, 97.5]) if len(d) else (np.nan, np.nan)
    return {"mean": a["mean"] - b["mean"], "ci_low": float(lo), "ci_high": float(hi)}


def _strip(tree):
    if isinstance(tree, dict):
        return {k: _strip(v) for k, v in tree.items() if k != "_replicates"}
    return tree
