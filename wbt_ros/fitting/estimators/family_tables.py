"""Any candidate of :mod:`.families` fitted on every fold's counts and compiled into full tables.

Why full tables: whatever the family, the result is exactly the 6-bin table the engine, the
node, the policies and the exports use (constant along the parents a candidate drops), so
nothing downstream depends on how a CPD was fitted.
"""

from __future__ import annotations

import numpy as np

from ...model.definition import CPDSpec, card
from .families import SHRUNK, Candidate, shrink_inner
from .parametric import parametric_for
from .structures import Prior, loglik_of_tables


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


def fit_tables(counts: np.ndarray, spec: CPDSpec, cand: Candidate, warm: np.ndarray | None = None):
    """Fit ``cand`` on every fold's counts of ``spec`` (F, cells) and compile to full tables.

    Returns ``(tables (F, card, *parent_cards), params (F, n) or None)``.
    """
    reduced = reduce_counts(counts, spec, cand.parents)
    if cand.family in SHRUNK:
        inner = shrink_inner(cand)
        mean, phi = fit_tables(counts, spec, inner, warm)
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
    model = parametric_for(spec, cand)
    if warm is None and reduced.shape[0] > 1:
        # every fold starts from the fit on all folds' counts pooled (close to each fold's optimum)
        pooled = model.fit(reduced.mean(axis=0, keepdims=True))
        warm = np.repeat(pooled, reduced.shape[0], axis=0)
    phi = model.fit(reduced, warm)
    table, _ = model.probs_and_jacobian(phi, jacobian=False)
    return expand_table(table, spec, cand.parents), phi


def heldout_loglik(train: np.ndarray, test: np.ndarray, spec: CPDSpec, cand: Candidate) -> np.ndarray:
    """Held-out log-likelihood (nats) per fold of ``test`` counts under the ``train`` fit."""
    tables, _ = fit_tables(train, spec, cand)
    return loglik_of_tables(tables, test)
