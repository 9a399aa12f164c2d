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
  of :mod:`.off_policy_trip`.

Held out: riders are split into ``folds`` groups (seeded); the CIM policies and the outcome model
``Q`` for a rider come from a model fitted (count-based, the shipped model's prior) on the other
folds only.  ``Q(h, a)`` is the fold model's one-step prediction from the rider's *measured*
previous w and t, the action and the stated intention.  The policies see what the node sees:
its belief filtered from the prior on the logged robot and scooter actions and intentions so
far (no self-reports), and the stated intention.  Intervals: 2.5-97.5 percentiles of a
bootstrap over riders (fold models held fixed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..engine import batch
from ..engine.kernels import T_OF_STATE, W_OF_STATE, CompiledModel
from ..engine.lookahead import Planning
from ..model.definition import BIN_VALUES, N_BINS
from ..model.discretize import likert_to_bins
from ..model.model_file import WBTModel
from ..simulation.policies import DecisionContext, make_policy
from .batch_log import log_matrices
from .fit import fit_counts
from .off_policy_trip import trip_end_dr

STUDY_PROPENSITY = 0.5
OUTCOMES = ("wellbeing", "trust")


@dataclass(frozen=True)
class OPEConfig:
    folds: int = 5
    seed: int = 0
    bootstrap: int = 2000
    propensity: float = STUDY_PROPENSITY
    yield_cost: float = 0.0
    horizon: int = 3
    prior: str = "bdeu"
    ess: float = 20.0
    alpha: float | None = None


#: (name, description) of every policy evaluated, in report order.
POLICIES = (
    ("cim-wellbeing", "CIM, U = w (held-out model)"),
    ("cim-trust", "CIM, U = t (held-out model)"),
    ("cim-tradeoff", "CIM, U = w + wO - C (held-out model)"),
    ("lookahead", "look-ahead H events, U = w, study alternation, intentions stated (held-out model)"),
    ("follow-intention", "follow the stated intention"),
    ("always-yield", "always yield"),
    ("always-unyield", "always unyield"),
    ("study-random", "the study's own random assignment (P(yield) = 1/2): the logged data"),
    ("shipped-cim-wellbeing", "CIM, U = w, shipped model (fitted on all riders: in-sample)"),
)


@dataclass
class Decisions:
    """The study's scooter decisions, one entry per decision (trip = rider)."""

    trip: np.ndarray  # rider index 0..R-1
    k: np.ndarray  # event index
    action: np.ndarray  # logged scooter action
    intention: np.ndarray  # stated intention, -1 = not stated
    w_prev: np.ndarray  # measured bins before the decision (-1 = not measured)
    t_prev: np.ndarray
    y_w: np.ndarray  # measured outcome bins after it (-1 = not measured)
    y_t: np.ndarray
    last: np.ndarray  # True for each rider's last scooter decision
    n_trips: int
    context: np.ndarray  # the rider's previous stated intention before it, as an ip state (0 = none)


def _arrays(df):
    """Trips of the tidy log as (trips, events) arrays, answers as bins (-1 = not measured)."""
    m = log_matrices(df)
    bins = {}
    for name in ("wellbeing", "trust"):
        v = m[name]
        out = np.full(v.shape, -1, dtype=np.int64)
        ok = ~np.isnan(v)
        out[ok] = likert_to_bins(v[ok])
        bins[name] = out
    return m["participants"], m["kind"], m["action"], m["intention"], bins["wellbeing"], bins["trust"]


def decisions_of(df) -> tuple[Decisions, tuple]:
    pids, kind, action, intention, w, t = _arrays(df)
    rows, cols = np.nonzero(kind == batch.SCOOTER)
    prev = cols - 1
    has_prev = prev >= 0
    w_prev = np.where(has_prev, w[rows, np.maximum(prev, 0)], -1)
    t_prev = np.where(has_prev, t[rows, np.maximum(prev, 0)], -1)
    last = np.zeros(len(rows), dtype=bool)
    if len(rows):
        last[np.r_[np.flatnonzero(np.diff(rows)), len(rows) - 1]] = True
    context = np.zeros(len(rows), dtype=np.int64)
    for j in range(1, len(rows)):  # ip: the last intention stated at an earlier decision of the trip
        if rows[j] == rows[j - 1]:
            i_prev = intention[rows[j - 1], cols[j - 1]]
            context[j] = i_prev + 1 if i_prev >= 0 else context[j - 1]
    dec = Decisions(
        rows,
        cols,
        action[rows, cols],
        intention[rows, cols],
        w_prev,
        t_prev,
        w[rows, cols],
        t[rows, cols],
        last,
        len(pids),
        context,
    )
    return dec, (kind, action, intention)


def model_contexts(cm: CompiledModel, dec: Decisions) -> np.ndarray:
    """The decisions' ip states as ``cm`` uses them: 0 throughout for a model whose intention ignores ip."""
    return dec.context if cm.uses_previous_intention else np.zeros(len(dec.context), dtype=np.int64)


def every_decision_stated(df) -> bool:
    """Did every logged scooter decision come with a stated intention (as in the study, which asked)?"""
    dec, _ = decisions_of(df)
    return bool(np.all(dec.intention >= 0))


def node_beliefs(cm: CompiledModel, kind, action, intention, dec: Decisions) -> tuple[np.ndarray, np.ndarray]:
    """The node's belief at every decision (conditioned on the stated intention), on the logged past
    (with the rider's previous stated intention for a model whose intention depends on it)."""
    n, k_max = kind.shape
    wt, wo = batch.prior(cm, n)
    ctx = np.zeros(n, dtype=np.int64)
    out_wt = np.zeros((len(dec.trip), wt.shape[1]))
    out_wo = np.zeros((len(dec.trip), N_BINS))
    pos = {(r, k): j for j, (r, k) in enumerate(zip(dec.trip, dec.k))}
    for k in range(k_max):
        rob = np.flatnonzero(kind[:, k] == batch.ROBOT)
        if len(rob):
            wt[rob], wo[rob] = batch.robot_step(cm, wt[rob], wo[rob], action[rob, k])
        sc = np.flatnonzero(kind[:, k] == batch.SCOOTER)
        if len(sc):
            b = batch.condition_on_intention(cm, wt[sc], intention[sc, k], ctx[sc])
            idx = [pos[(r, k)] for r in sc]
            out_wt[idx], out_wo[idx] = b, wo[sc]
            wt[sc], wo[sc] = batch.scooter_step(cm, b, wo[sc], action[sc, k], intention[sc, k], None, ctx[sc])
            ctx[sc] = batch.next_context(cm, ctx[sc], intention[sc, k])
    return out_wt, out_wo


def outcome_model(cm: CompiledModel, dec: Decisions, rows: np.ndarray, wt: np.ndarray) -> dict[str, np.ndarray]:
    """``Q[outcome]`` (len(rows), 2): E[Y | measured previous state (else the belief), intention, a]."""
    out = {o: np.zeros((len(rows), 2)) for o in OUTCOMES}
    measured = (dec.w_prev[rows] >= 0) & (dec.t_prev[rows] >= 0)
    start = np.where(measured[:, None], 0.0, wt)
    s_prev = dec.w_prev[rows] * N_BINS + dec.t_prev[rows]
    start[np.flatnonzero(measured), s_prev[measured]] = 1.0
    i = dec.intention[rows]
    ctx = model_contexts(cm, dec)[rows]
    for o, u in (("wellbeing", W_OF_STATE), ("trust", T_OF_STATE)):
        for a in (0, 1):
            known = np.stack([cm.r_joint[a, al] @ u for al in (0, 1)])  # (al, 36)
            marg = np.stack([cm.r_joint_marg_by_context[c, a] @ u for c in range(3)])  # (ip, 36)
            al = (i == a).astype(np.int64)
            lik = np.where((i >= 0)[:, None], cm.intention_by_context[ctx, np.maximum(i, 0)], 1.0)
            b = start * lik
            b = b / b.sum(axis=1, keepdims=True)
            out[o][:, a] = np.where(i >= 0, np.einsum("nj,nj->n", b, known[al]), np.einsum("nj,nj->n", b, marg[ctx]))
    return out


def _policy_actions(name: str, cm: CompiledModel, wt, wo, intention, cfg: OPEConfig, context=None) -> np.ndarray:
    n = len(intention)
    if name in ("shipped-cim-wellbeing",):
        name = "cim-wellbeing"
    plan = Planning(cfg.horizon, schedule=("robot", "scooter"), intentions="stated")
    policy_name = f"lookahead-h{cfg.horizon}" if name == "lookahead" else name
    pol = make_policy(policy_name, cm, "wellbeing" if name == "lookahead" else "tradeoff", cfg.yield_cost, plan)
    zeros = np.zeros(n, dtype=np.int64)
    return pol(DecisionContext(wt, wo, intention, zeros, zeros, zeros, np.maximum(intention, 0), np.zeros(n), context))


def policy_probability(name: str, cm: CompiledModel, cfg: OPEConfig):
    """P(yield | node belief conditioned on the intention, wO belief, stated intention, ip state) of a policy."""
    if name == "study-random":
        return lambda wt, wo, i, ctx=None: np.full(len(i), 0.5)
    if name == "follow-intention":
        return lambda wt, wo, i, ctx=None: np.where(i >= 0, i, 1).astype(float)
    if name == "always-yield":
        return lambda wt, wo, i, ctx=None: np.ones(len(i))
    if name == "always-unyield":
        return lambda wt, wo, i, ctx=None: np.zeros(len(i))
    base = name[len("shipped-") :] if name.startswith("shipped-") else name
    plan = Planning(cfg.horizon, schedule=("robot", "scooter"), intentions="stated")
    pol = make_policy(
        f"lookahead-h{cfg.horizon}" if base == "lookahead" else base, cm, "wellbeing", cfg.yield_cost, plan
    )

    def prob(wt, wo, i, ctx=None):
        z = np.zeros(len(i), dtype=np.int64)
        return pol(DecisionContext(wt, wo, i, z, z, z, np.maximum(i, 0), np.zeros(len(i)), ctx)).astype(float)

    return prob


def evaluate_policies(df, shipped: WBTModel | None = None, cfg: OPEConfig = OPEConfig(), policies=None) -> dict:
    """Every policy's estimates, JSON-ready (see the module doc)."""
    dec, (kind, action, intention) = decisions_of(df)
    _, _, _, _, w_bins, t_bins = _arrays(df)
    if len(dec.trip) == 0:
        raise ValueError("off-policy evaluation: the log has no scooter decisions")
    names = [p for p, _ in POLICIES] if policies is None else list(policies)
    if shipped is None:
        names = [p for p in names if not p.startswith("shipped-")]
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
        cm = CompiledModel.from_model(fit_counts(train, cfg.prior, alpha=cfg.alpha, ess=cfg.ess))
        rows = np.flatnonzero(np.isin(dec.trip, test_trips))
        wt, wo = node_beliefs(cm, kind, action, intention, dec)
        qf = outcome_model(cm, dec, rows, wt[rows])
        for o in OUTCOMES:
            q[o][rows] = qf[o]
        for p in names:
            if p.startswith(("cim-", "lookahead")):
                ctx = model_contexts(cm, dec)[rows]
                chosen[p][rows] = _policy_actions(p, cm, wt[rows], wo[rows], dec.intention[rows], cfg, ctx)
            if not p.startswith("shipped-"):
                dr_end[p][test_trips] = trip_end_dr(
                    cm,
                    policy_probability(p, cm, cfg),
                    kind,
                    action,
                    intention,
                    w_bins,
                    t_bins,
                    test_trips,
                    cfg.propensity,
                )
    if shipped is not None and any(p.startswith("shipped-") for p in names):
        cm = CompiledModel.from_model(shipped)
        wt, wo = node_beliefs(cm, kind, action, intention, dec)
        for p in names:
            if p.startswith("shipped-"):
                chosen[p] = _policy_actions(p, cm, wt, wo, dec.intention, cfg, model_contexts(cm, dec))
                dr_end[p] = trip_end_dr(
                    cm,
                    policy_probability(p, cm, cfg),
                    kind,
                    action,
                    intention,
                    w_bins,
                    t_bins,
                    np.arange(dec.n_trips),
                    cfg.propensity,
                )
    for p in names:
        if p == "follow-intention":
            chosen[p] = np.where(dec.intention >= 0, dec.intention, 1)
        elif p == "always-yield":
            chosen[p] = np.ones(len(dec.trip), dtype=np.int64)
        elif p == "always-unyield":
            chosen[p] = np.zeros(len(dec.trip), dtype=np.int64)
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
    # paired differences (same resampled riders) against the logged random policy and against always-yield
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
    results = _strip(results)
    meta = {
        "riders": int(dec.n_trips),
        "decisions": int(len(dec.trip)),
        "propensity": e,
        "logged_yield_share": float(np.mean(dec.action == 1)),
        "folds": cfg.folds,
        "seed": cfg.seed,
        "bootstrap": cfg.bootstrap,
        "yield_cost": cfg.yield_cost,
        "horizon": cfg.horizon,
        "prior": {"type": cfg.prior, "ess": cfg.ess, "alpha": cfg.alpha},
        "outcome_scale": "bin value on [0, 1] of the answer after the scooter event",
    }
    return {"policies": results, "meta": meta}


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
