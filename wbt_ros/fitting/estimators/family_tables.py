"""Any candidate of :mod:`.families` fitted on every fold's counts and compiled into full tables.

Why full tables: whatever the family, the result is exactly the 6-bin table the engine, the
node, the policies and the exports use (constant along the parents a candidate drops), so
nothing downstream depends on how a CPD was fitted.
"""

from __future__ import annotations

import numpy as np

from ...model.definition import CPDSpec, card
from .families import SHRUNK, Candidate, shrink_inner
from .logit_family import fit_logit, logit_tables
from .parametric import parametric_for
from .structures import Prior


def reduce_counts(counts: np.ndarray, spec: CPDSpec, used: tuple[str, ...]) -> np.ndarray:
    """(F, card, *parent_cards) or (F, cells) counts of ``spec`` -> (F, card, n_used_configs)."""
    counts = counts.reshape(counts.shape[0], *spec.tensor_shape)
    drop = tuple(2 + n for n, p in enumerate(spec.parents) if p not in used)  # axes: fold, state, parents
    reduced = counts.sum(axis=drop) if drop else counts
    return reduced.reshape(counts.shape[0], spec.card, -1)


def expand_table(table: np.ndarray, spec: CPDSpec, used: tuple[str, ...]) -> np.ndarray:
    """(F, card, n_used_configs) -> (F, card, *parent_cards): constant along dropped parents."""
    shape = [table.shape[0], spec.card] + [card(p) if p in used else 1 for p in spec.parents]
    out = table.reshape(shape)
    return np.ascontiguousarray(np.broadcast_to(out, (table.shape[0], *spec.tensor_shape)))


def _reduce_table(tables: np.ndarray, spec: CPDSpec, used: tuple[str, ...]) -> np.ndarray:
    """(F, card, *parent_cards) tables constant along dropped parents -> (F, card, n_used_configs)."""
    index = tuple([slice(None), slice(None)] + [slice(None) if p in used else 0 for p in spec.parents])
    return tables[index].reshape(tables.shape[0], spec.card, -1)


#: Convergence tolerance of the parametric fits of a selection (relative objective change per
#: Fisher-scoring step).  Why 1e-8 and not 1e-10: on the study (``benchmarks/bench_nested.py
#: --tolerances 1e-6 1e-7 1e-8 1e-10``, docs/performance.md) it moves no choice, no score of a
#: CPD's five best candidates by more than 0.005 nats per repeat (the smallest margin of a best
#: candidate over its runner-up is 0.10), and costs 25 % less CPU than 1e-10; 1e-7 and 1e-6 are
#: cheaper still but move those scores by 0.03 and 0.06 nats, within a factor 2-4 of that margin.
#: (Measured with the Fisher-scoring solver; the Newton steps of :mod:`.parametric_fit` stop on
#: the decrement, so a fit ends well inside it: a CPD's top-5 scores within 1.1e-3 nats per repeat
#: of a 1e-13 reference, docs/performance.md.)  The whole nested run (``bench_nested.py --tolerances
#: ... --nested``, Newton solver) gives the same 210 outer-fold choices and nested log-losses at
#: 1e-7, 1e-8 and 1e-10; 1e-6 changes two choices (docs/performance.md).
FIT_TOL = 1e-8
#: The tolerance of a single model's fit (``wbt select``'s final fit, ``wbt evaluate``'s refits).
EXACT_TOL = 1e-10


class FitCache:
    """Fits shared by the candidates of one selection, on one set of fold counts.

    Why: every ``shrunk_*`` candidate's prior mean is the fit of an inner parametric candidate that
    is itself scored (e.g. ``sticky``, lam 0.3), and the penalties of one (family, parents) differ
    only in lam, so the previous penalty's per-fold optimum is a close start for the next one (one
    warm start per family and parent set instead of a pooled fit per candidate).  Keyed by the CPD
    and the candidate: a cache must only ever see one set of counts per CPD (one per ``select``).
    Deterministic: what is cached depends only on the order of the candidates, never on timing.
    """

    def __init__(self, tol: float = FIT_TOL) -> None:
        self.tol = tol
        self.fits: dict[tuple[CPDSpec, Candidate], tuple[np.ndarray, np.ndarray | None]] = {}
        self.warm: dict[tuple[CPDSpec, str, tuple[str, ...]], np.ndarray] = {}
        self.hits = 0
        #: ``logit_pooled`` fits (both networks at once), keyed by (variable, lam)
        self.pooled: dict = {}
        self._counts: dict[CPDSpec, np.ndarray] = {}

    def get(self, spec: CPDSpec, cand: Candidate, counts: np.ndarray):
        seen = self._counts.setdefault(spec, counts)
        if seen is not counts and not np.array_equal(seen, counts):
            raise ValueError(f"FitCache: {spec.variable} fitted on two different sets of counts")
        hit = self.fits.get((spec, cand))
        if hit is not None:
            self.hits += 1
        return hit


def fit_tables(
    counts: np.ndarray,
    spec: CPDSpec,
    cand: Candidate,
    warm: np.ndarray | None = None,
    cache: FitCache | None = None,
    tol: float = EXACT_TOL,
):
    """Fit ``cand`` on every fold's counts of ``spec`` (F, cells) and compile to full tables.

    ``cache``: shared fits and warm starts of one selection (see :class:`FitCache`; its ``tol``
    then applies).  Returns ``(tables (F, card, *parent_cards), params (F, n) or None)``.
    """
    if cache is not None:
        hit = cache.get(spec, cand, counts)
        if hit is not None:
            return hit
        tol = cache.tol
    out = _fit_tables(counts, spec, cand, warm, cache, tol)
    if cache is not None:
        cache.fits[(spec, cand)] = out
    return out


def _fit_tables(counts, spec: CPDSpec, cand: Candidate, warm, cache: FitCache | None, tol: float):
    reduced = reduce_counts(counts, spec, cand.parents)
    if cand.family in SHRUNK:
        inner = shrink_inner(cand)
        mean, phi = fit_tables(counts, spec, inner, warm, cache, tol)
        mean = _reduce_table(mean, spec, cand.parents)
        post = reduced + cand.strength * mean
        table = post / post.sum(axis=1, keepdims=True)
        return expand_table(table, spec, cand.parents), phi
    if cand.family == "tabular":
        used = CPDSpec(spec.variable, cand.parents)
        prior = (
            Prior("bdeu", ess=cand.strength) if cand.prior_kind == "bdeu" else Prior("dirichlet", alpha=cand.strength)
        )
        post = reduced + prior.pseudo_count(used)
        table = post / post.sum(axis=1, keepdims=True)
        return expand_table(table, spec, cand.parents), None
    family_key = (spec, cand.family, cand.parents)
    if cand.family == "logit":
        # one warm start per (CPD, parent set): the previous penalty's per-fold optimum
        start = warm if warm is not None else (cache.warm.get(family_key) if cache is not None else None)
        theta = fit_logit(reduced, cand.parents, cand.strength, start, tol)
        if cache is not None:
            cache.warm[family_key] = theta
        return expand_table(logit_tables(theta, cand.parents, spec.card), spec, cand.parents), theta
    model = parametric_for(spec, cand)
    family_key = (spec, cand.family, cand.parents)
    if warm is None and cache is not None and family_key in cache.warm:
        warm = cache.warm[family_key]
    if warm is None and reduced.shape[0] > 1:
        # every fold starts from the fit on all folds' counts pooled (close to each fold's optimum)
        pooled = model.fit(reduced.mean(axis=0, keepdims=True), tol=tol)
        warm = np.repeat(pooled, reduced.shape[0], axis=0)
    phi = model.fit(reduced, warm, tol=tol)
    if cache is not None:
        cache.warm[family_key] = phi
    table, _ = model.probs_and_jacobian(phi, jacobian=False)
    return expand_table(table, spec, cand.parents), phi
