"""Held-out selection of structure x family x prior, CPD by CPD, and the model it picks.

Why CPD by CPD: with every variable of a transition measured, the log-likelihood of a
two-slice network is a sum over its CPDs, and each CPD is fitted on its own; so the best
network under grouped cross-validation is the best candidate of every CPD.  Candidates
(:func:`wbt_ros.fitting.estimators.families.candidates_for`) drop any subset of the engine's parents (a sub-structure of
the paper's networks, compiled into the same table shape), use one of three families and one
of several priors; the intention may also depend on the rider's previous stated intention
``ip[k]`` (:data:`~wbt_ros.model.definition.INTENTION_WITH_PREVIOUS`).

Folds are grouped by rider (no rider in both train and test), ``folds`` x ``repeats`` random
splits; the score of a candidate is its held-out log-likelihood summed over a repeat's test
folds, averaged over repeats.  For ``w[k]`` that is the log-likelihood of the measured w[k]
given what the node knows before it sees t[k] (t[k] marginalised through the t[k] CPD chosen
first, :data:`PREDICTIVE`): the CPD-level score given the measured t[k] rewards dropping
parents (e.g. alignment) whose effect the node then misses when it predicts w[k] -- both are
reported.  Caveat, said in the report: the model is then evaluated on
splits of the same riders, so its held-out scores carry a selection optimism (the best of
~20-70 low-dimensional candidates per CPD) that is not small: nested cross-validation
(:mod:`.nested`) measures it, and on the study it is larger than the non-nested margin over
logistic regression for w (``wbt report --nested``, section 7).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ...model.definition import INTENTION_WITH_PREVIOUS, WIDE_SPECS, CPDSpec, widen_for
from ...model.model_file import WBTModel
from ..crossval.folds import fold_test_counts, grouped_folds
from ..estimators import families as FAM
from ..estimators.family_tables import EXACT_TOL, FIT_TOL, FitCache, expand_table, fit_tables, reduce_counts
from ..estimators.logit_family import fit_pooled, unpack_logit, unpack_pooled
from ..estimators.parametric import parametric_for
from ..estimators.structures import CountLayout, count_matrix, loglik_of_tables

#: (model section, row-set key, the engine's spec) of every CPD the selection chooses.
TARGETS: tuple[tuple[str, str, CPDSpec], ...] = (
    ("initial", "initial", CPDSpec("t[k-1]", ())),
    ("initial", "initial", CPDSpec("w[k-1]", ("t[k-1]",))),
    ("r_dbn", "r", INTENTION_WITH_PREVIOUS),
    ("r_dbn", "r", CPDSpec("t[k]", ("t[k-1]", "aR[k]", "al[k]"))),
    ("r_dbn", "r", CPDSpec("w[k]", ("w[k-1]", "al[k]", "t[k]"))),
    ("o_dbn", "o", CPDSpec("t[k]", ("t[k-1]",))),
    ("o_dbn", "o", CPDSpec("w[k]", ("w[k-1]", "aO[k]", "t[k]"))),
)
#: Counts of w[k] against everything the node knows *before* it observes t[k] (the previous
#: measured state and the event): the w[k] CPDs are chosen by the held-out log-likelihood of
#: these rows with t[k] marginalised through the chosen t[k] CPD -- the quantity the node
#: predicts and decides on -- rather than given the measured t[k].
PREDICTIVE: dict[str, tuple[str, CPDSpec]] = {
    "r_dbn": ("r", CPDSpec("w[k]", ("w[k-1]", "t[k-1]", "aR[k]", "al[k]"))),
    "o_dbn": ("o", CPDSpec("w[k]", ("w[k-1]", "t[k-1]", "aO[k]"))),
}
#: The paper's choice per CPD (tabular, all its parents, BDeu ESS 20; intention without ip).
PAPER_PARENTS = {("r_dbn", "i[k]"): ("w[k-1]",)}


def paper_candidate(section: str, spec: CPDSpec, ess: float = 20.0) -> FAM.Candidate:
    return FAM.Candidate("tabular", PAPER_PARENTS.get((section, spec.variable), spec.parents), "bdeu", ess)


#: Row-set key of each section's transitions.
SECTION_KEY = {"initial": "initial", "r_dbn": "r", "o_dbn": "o"}


def selection_layout() -> CountLayout:
    wide = tuple((SECTION_KEY[section], spec) for (section, _), spec in WIDE_SPECS.items())
    return CountLayout(tuple((key, spec) for _, key, spec in TARGETS) + tuple(PREDICTIVE.values()) + wide)


def candidate_spec(section: str, spec: CPDSpec, cand: FAM.Candidate) -> CPDSpec:
    """The spec a candidate is fitted and stored in: the engine's, or the filter's wide spec
    (``definition.WIDE_SPECS``) when it uses a parent the engine's spec lacks (e.g. the ``logit``
    family on the logistic baseline's inputs)."""
    if set(cand.parents) <= set(spec.parents):
        return spec
    wide = WIDE_SPECS.get((section, spec.variable))
    if wide is None or not set(cand.parents) <= set(wide.parents):
        raise ValueError(f"{section}/{spec.variable}: candidate parents {cand.parents} are not carried by the filter")
    return wide


def section_of(spec: CPDSpec) -> str:
    """The model section of one of :data:`TARGETS`' specs (for a ``candidates(spec)`` function that
    also offers a section's ``logit`` candidates)."""
    return next(section for section, _, s in TARGETS if s == spec)


def fit_candidate(train: np.ndarray, layout: CountLayout, section: str, spec: CPDSpec, cand, cache=None):
    """``cand`` fitted on fold counts ``train`` (folds, cells of :func:`selection_layout`): tables in
    :func:`candidate_spec`'s layout and the parameters (or None).  A ``logit_pooled`` candidate
    reads both networks' counts (one fit, shared through ``cache`` by the two networks' CPDs)."""
    cspec = candidate_spec(section, spec, cand)
    if cand.family != "logit_pooled":
        return fit_tables(train[:, layout.bounds(SECTION_KEY[section], cspec)], cspec, cand, cache=cache)
    key = (spec.variable, cand.strength)
    hit = cache.pooled.get(key) if cache is not None else None
    if hit is None:
        reduced = {}
        for sec, parents in FAM.POOLED_LOGIT[spec.variable].items():
            wide = WIDE_SPECS[(sec, spec.variable)]
            reduced[sec] = reduce_counts(train[:, layout.bounds(SECTION_KEY[sec], wide)], wide, parents)
        tol = cache.tol if cache is not None else EXACT_TOL
        warm = cache.pooled.get((spec.variable, "warm")) if cache is not None else None
        p_r, p_o, theta = fit_pooled(reduced["r_dbn"], reduced["o_dbn"], spec.variable, cand.strength, warm, tol)
        hit = {"r_dbn": p_r, "o_dbn": p_o, "theta": theta}
        if cache is not None:
            cache.pooled[key] = hit
            cache.pooled[(spec.variable, "warm")] = theta
    else:
        cache.hits += 1
    return expand_table(hit[section], cspec, cand.parents), hit["theta"]


def _candidates(section: str, spec: CPDSpec, candidates) -> list[FAM.Candidate]:
    if candidates:
        return list(candidates(spec))
    return FAM.candidates_for(spec) + FAM.logit_candidates(section, spec.variable)


def predictive_w(t_tables: np.ndarray, w_tables: np.ndarray, section: str) -> np.ndarray:
    """P(w[k] | w[k-1], t[k-1], action[, al]) = sum over t[k] of P(t[k] | ...) P(w[k] | ..., t[k]),
    in the layout of :data:`PREDICTIVE` (fold axis first).  Tables of the engine's specs take the
    matmul path (the numbers of every earlier selection); a wide table (``definition.WIDE_SPECS``)
    widens both and sums with einsum."""
    t_spec, w_spec = (_spec_of_shape(section, v, tab) for v, tab in (("t[k]", t_tables), ("w[k]", w_tables)))
    if t_spec in _TARGET_SPECS and w_spec in _TARGET_SPECS:
        return _predictive_paper(t_tables, w_tables, section)
    tw = widen_for(section, t_tables, t_spec, lead=1)
    ww = widen_for(section, w_tables, w_spec, lead=1)
    if section == "r_dbn":  # t: (F, t', t, aR, al, w); w: (F, w', w, al, t', t, aR) -> (F, w', w, t, aR, al)
        return np.ascontiguousarray(np.einsum("fqtraw,fvwaqtr->fvwtra", tw, ww))
    # t: (F, t', t, w, aO); w: (F, w', w, aO, t', t) -> (F, w', w, t, aO)
    return np.ascontiguousarray(np.einsum("fqtwa,fvwaqt->fvwta", tw, ww))


_TARGET_SPECS = {spec for _, _, spec in TARGETS}


def _spec_of_shape(section: str, variable: str, tables: np.ndarray) -> CPDSpec:
    """The engine's or the wide spec of fold tables ``(F, card, *parents)``, told apart by shape."""
    paper = next(spec for sec, _, spec in TARGETS if sec == section and spec.variable == variable)
    for spec in (paper, WIDE_SPECS[(section, variable)]):
        if tables.shape[1:] == spec.tensor_shape:
            return spec
    raise ValueError(f"{section}/{variable}: table shape {tables.shape[1:]} is neither the engine's nor the wide one")


def _predictive_paper(t_tables: np.ndarray, w_tables: np.ndarray, section: str) -> np.ndarray:
    n, c = w_tables.shape[0], w_tables.shape[1]
    if section == "r_dbn":  # t: (F, t', t, aR, al); w: (F, w', w, al, t') -- a batched matmul per al
        # (the einsum "fqtra,fvwaq->fvwtra", as matmuls: einsum's own loop was 7 % of a selection)
        tq = np.moveaxis(t_tables, 4, 1).reshape(n, t_tables.shape[4], c, -1)  # (F, al, t', t*aR)
        wq = np.moveaxis(w_tables, 3, 1).reshape(n, w_tables.shape[3], c * c, c)  # (F, al, w'*w, t')
        out = (wq @ tq).reshape(n, w_tables.shape[3], c, c, c, t_tables.shape[3])  # (F, al, w', w, t, aR)
        return np.ascontiguousarray(np.moveaxis(out, 1, 5))
    # t: (F, t', t); w: (F, w', w, aO, t') -- "fqt,fvwaq->fvwta"
    out = (w_tables.reshape(n, -1, c) @ t_tables).reshape(n, c, c, w_tables.shape[3], c)  # (F, w', w, aO, t)
    return np.ascontiguousarray(np.swapaxes(out, 3, 4))


def fold_counts(ev, folds: int, repeats: int, seed: int):
    """``(train, test)`` count matrices (repeats * folds, cells) of :func:`selection_layout`."""
    layout = selection_layout()
    per_group = count_matrix(layout, ev.row_sets(), ev.n_groups)
    rng = np.random.default_rng(seed)
    tests = []
    for _ in range(repeats):
        fold = grouped_folds(ev.n_groups, folds, rng)
        tests.append(fold_test_counts(fold, folds, per_group))
    test = np.concatenate(tests)
    train = per_group.sum(axis=0)[None, :] - test
    return layout, train, test


@dataclass
class CPDSelection:
    section: str
    spec: CPDSpec
    #: (candidate, mean over repeats of the summed held-out log-likelihood, 2.5 %, 97.5 %)
    scores: list
    best: FAM.Candidate
    paper: FAM.Candidate
    #: what ``scores`` rank by: "cpd" (the CPD's own held-out log-likelihood) or "predictive"
    #: (w[k] with t[k] marginalised, see :data:`PREDICTIVE`)
    criterion: str = "cpd"
    #: for "predictive": candidate -> its CPD-level held-out log-likelihood (shown beside)
    cpd_scores: dict | None = None

    def score_of(self, cand: FAM.Candidate) -> float:
        for c, mean, _, _ in self.scores:
            if c == cand:
                return mean
        raise KeyError(cand)


def select(ev, folds: int = 5, repeats: int = 20, seed: int = 1, candidates=None, tol: float = FIT_TOL) -> dict:
    """Score every candidate of every CPD; returns ``{"cpds": [CPDSelection], "meta": {...}}``.

    ``tol``: the parametric fits' convergence tolerance (:data:`.family_tables.FIT_TOL`); the fits
    several candidates share are made once (:class:`.family_tables.FitCache`)."""
    started = time.perf_counter()
    layout, train, test = fold_counts(ev, folds, repeats, seed)
    cache = FitCache(tol)
    out = []
    chosen_t: dict[str, np.ndarray] = {}
    summary = lambda v: (float(v.mean()), float(np.percentile(v, 2.5)), float(np.percentile(v, 97.5)))  # noqa: E731
    for section, key, spec in TARGETS:
        cands = _candidates(section, spec, candidates)
        paper = paper_candidate(section, spec)
        if paper not in cands:
            cands.append(paper)
        predictive = spec.variable == "w[k]" and section in chosen_t
        scores, cpd_scores = [], {}
        for cand in cands:
            cspec = candidate_spec(section, spec, cand)
            te = test[:, layout.bounds(key, cspec)]
            tables, _ = fit_candidate(train, layout, section, spec, cand, cache)
            per_repeat = loglik_of_tables(tables, te).reshape(repeats, folds).sum(axis=1)
            cpd_scores[cand] = float(per_repeat.mean())
            if predictive:
                pkey, pspec = PREDICTIVE[section]
                pred = predictive_w(chosen_t[section], tables, section)
                per_repeat = (
                    loglik_of_tables(pred, test[:, layout.bounds(pkey, pspec)]).reshape(repeats, folds).sum(axis=1)
                )
            scores.append((cand, *summary(per_repeat)))
        scores.sort(key=lambda row: -row[1])
        if spec.variable == "t[k]":
            chosen_t[section] = fit_candidate(train, layout, section, spec, scores[0][0], cache)[0]
        out.append(
            CPDSelection(
                section,
                spec,
                scores,
                scores[0][0],
                paper,
                "predictive" if predictive else "cpd",
                cpd_scores if predictive else None,
            )
        )
    meta = {
        "folds": folds,
        "repeats": repeats,
        "seed": seed,
        "participants": ev.n_groups,
        "seconds": round(time.perf_counter() - started, 2),
        "tolerance": tol,
        "shared_fits": cache.hits,
    }
    return {"cpds": out, "meta": meta}


def choices_of(selection: dict) -> dict[str, FAM.Candidate]:
    """``"section/variable"`` -> the chosen candidate."""
    return {f"{c.section}/{c.spec.variable}": c.best for c in selection["cpds"]}


def selection_table(selection: dict) -> list[dict]:
    """JSON-ready rows of the whole comparison (every candidate of every CPD)."""
    rows = []
    for c in selection["cpds"]:
        for cand, mean, lo, hi in c.scores:
            rows.append(
                {
                    "cpd": f"{c.section}/{c.spec.variable}",
                    **cand.as_dict(),
                    "label": cand.label(),
                    "criterion": c.criterion,
                    "loglik": mean,
                    "ci_low": lo,
                    "ci_high": hi,
                    "cpd_loglik": c.cpd_scores[cand] if c.cpd_scores else mean,
                    "delta_vs_paper": mean - c.score_of(c.paper),
                    "chosen": cand == c.best,
                    "paper": cand == c.paper,
                }
            )
    return rows


def fit_chosen(ev, choices: dict[str, FAM.Candidate], other_wellbeing: WBTModel) -> WBTModel:
    """The model with every rider CPD fitted on all riders by its chosen candidate.

    ``other_wellbeing``: a model whose wO tables (role swap, see :mod:`wbt_ros.fitting.estimators.transitions`) are
    copied unchanged -- wO is never measured, so nothing can be selected for it.
    """
    layout = selection_layout()
    total = count_matrix(layout, ev.row_sets(), ev.n_groups).sum(axis=0)[None, :]
    cpds: dict[str, dict[str, np.ndarray]] = {"initial": {}, "r_dbn": {}, "o_dbn": {}}
    families = {}
    for section, key, spec in TARGETS:
        cand = choices[f"{section}/{spec.variable}"]
        # the paper's intention CPD has no ip parent: store it in the definition's layout
        target = source = candidate_spec(section, spec, cand)
        if spec == INTENTION_WITH_PREVIOUS and "ip[k]" not in cand.parents:
            target = CPDSpec("i[k]", ("w[k-1]",))
        if target is not source:
            counts = reduce_counts(total[:, layout.bounds(key, source)], source, target.parents).reshape(1, -1)
            tables, phi = fit_tables(counts, target, cand)
        else:
            tables, phi = fit_candidate(total, layout, section, spec, cand)
        cpds[section][spec.variable] = tables[0]
        record = cand.as_dict()
        if phi is not None and cand.family == "logit":
            record["parameters"] = unpack_logit(phi[0], cand.parents)
        elif phi is not None and cand.family == "logit_pooled":
            record["parameters"] = unpack_pooled(phi[0])
        elif phi is not None:
            # a shrunk family's parameters are those of its prior mean's parametric fit
            inner = FAM.shrink_inner(cand) if cand.family in FAM.SHRUNK else cand
            record["parameters"] = parametric_for(target, inner).unpack(phi[0])
            if inner is not cand:
                record["prior_mean"] = inner.as_dict()
        families[f"{section}/{spec.variable}"] = record
    cpds["initial"]["wO[k-1]"] = other_wellbeing.tensor("initial", "wO[k-1]").copy()
    cpds["r_dbn"]["wO[k]"] = other_wellbeing.tensor("r_dbn", "wO[k]").copy()
    cpds["o_dbn"]["wO[k]"] = other_wellbeing.tensor("o_dbn", "wO[k]").copy()
    return WBTModel(cpds=cpds, metadata={}, families=families)


def fold_tables(
    train: np.ndarray, layout: CountLayout, choices: dict[str, FAM.Candidate], test: np.ndarray | None = None
):
    """The rider tables of one model per row of ``train`` (fold counts of :func:`selection_layout`),
    batched fits: ``{(section, variable): (n, card, *parent_cards)}``.

    With ``test`` also returns the held-out log-likelihood per fold: ``{"total": (n,), cpd: (n,)}``.
    """
    n = train.shape[0]
    per = {}
    loglik = {}
    for section, key, spec in TARGETS:
        cand = choices[f"{section}/{spec.variable}"]
        target = source = candidate_spec(section, spec, cand)
        if spec == INTENTION_WITH_PREVIOUS and "ip[k]" not in cand.parents:
            target = CPDSpec("i[k]", ("w[k-1]",))
            counts = reduce_counts(train[:, layout.bounds(key, source)], source, target.parents).reshape(n, -1)
            tables = fit_tables(counts, target, cand)[0]
        else:
            tables = fit_candidate(train, layout, section, spec, cand)[0]
        per[(section, spec.variable)] = tables
        if test is not None:
            t = test[:, layout.bounds(key, source)]
            if target is not source:
                t = reduce_counts(t, source, target.parents).reshape(n, -1)
            with np.errstate(divide="ignore"):
                logp = np.log(tables.reshape(n, -1))
            loglik[f"{section}/{spec.variable}"] = np.where(t > 0, t * logp, 0.0).sum(axis=1)
    if test is None:
        return per
    loglik["total"] = sum(loglik.values())
    return per, loglik


def choices_from_model(model: WBTModel) -> dict[str, FAM.Candidate]:
    """The candidates recorded in a model file's ``family`` entries (a model from ``wbt select``).

    Raises ValueError naming the first rider CPD without a family record.
    """
    out = {}
    for section, _, spec in TARGETS:
        key = f"{section}/{spec.variable}"
        record = model.families.get(key)
        if not record:
            raise ValueError(f"CPD {key} has no family record (not a model written by `wbt select`)")
        try:
            out[key] = FAM.Candidate.from_dict(record)
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"CPD {key}: bad family record ({exc})") from None
    return out
