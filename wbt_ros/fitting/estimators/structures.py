"""Candidate two-slice structures and their count-based, vectorised scoring.

Why counts: a cross-validation repeat refits every CPD on four fifths of the riders.  With
discrete variables a fitted CPD is a function of its count table only, and the count table
of a fold is the sum of its riders' tables.  So every rider's tables are counted once
(:func:`count_matrix`), a fold's training counts are ``total - test``, and a CPD is
``(N + a) / sum(N + a)`` with the Dirichlet pseudo-count ``a`` of :class:`Prior` -- the
formula of pgmpy's ``BayesianEstimator`` (pinned against the fitting helper's pgmpy fit in
``tests/test_evaluate.py``).  Held-out log-likelihood is then ``sum(test_counts * log CPD)``.

The paper's structures are not restated here: :data:`R_DBN`, :data:`O_DBN` and :data:`ROOTS`
are the scored CPDs of ``wbt_ros/model/definition.py`` (the one definition the engine and node
use), and every alternative is that structure with named edges removed or added.

Scored variables are the rider's: the slice-(k-1) roots ``t[k-1]``, ``w[k-1] | t[k-1]``
(fitted, as in the authors' scripts, on the states the transitions start from), ``i[k]``,
``t[k]`` and ``w[k]``.  ``aR``/``aO`` (fixed uniform roots) and ``al`` (deterministic) add
the same constant to every structure; ``wO`` is not measured in the study (see
docs/REPRODUCTION.md) and is left out.
"""

from __future__ import annotations

import builtins
import functools
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ...model.definition import INITIAL_CPDS, O_DBN_CPDS, R_DBN_CPDS, CPDSpec, base_name, card
from .fit import pseudo_count

#: Variables the study never measures (the other road user's well-being).
UNMEASURED = ("wO",)


@dataclass(frozen=True)
class Prior:
    """Dirichlet pseudo-counts per cell.

    ``bdeu``: ``ess / (card * parent_configs)`` (pgmpy ``prior_type="BDeu"``,
    ``equivalent_sample_size=ess``); ``dirichlet``: ``alpha`` in every cell (the paper's
    equation); ``k2``: 1 in every cell.
    """

    kind: str = "bdeu"
    ess: float = 20.0
    alpha: float = 1.0

    def __post_init__(self):
        if self.kind not in ("bdeu", "dirichlet", "k2"):
            raise ValueError(f"prior must be bdeu, dirichlet or k2, got {self.kind!r}")
        if not (self.ess > 0 and self.alpha >= 0):
            raise ValueError("prior ess must be > 0 and alpha >= 0")

    def pseudo_count(self, spec: CPDSpec) -> float:
        """The fitting helper's per-cell pseudo-count (``fit.pseudo_count``), so both agree by construction."""
        return _pseudo_count(self, spec)

    def describe(self) -> str:
        return {
            "bdeu": f"BDeu, equivalent sample size {self.ess:g}",
            "dirichlet": f"Dirichlet, alpha = {self.alpha:g} per cell",
            "k2": "K2 (alpha = 1 per cell)",
        }[self.kind]

    def as_dict(self) -> dict:
        return {"kind": self.kind, "ess": self.ess, "alpha": self.alpha}


@functools.lru_cache(maxsize=1024)
def _pseudo_count(prior: Prior, spec: CPDSpec) -> float:
    """Cached: a cross-validation asks for the same few (prior, CPD) pairs ~10^4 times."""
    if prior.kind == "k2":
        return 1.0
    return pseudo_count(
        spec,
        prior.kind,
        alpha=prior.alpha if prior.kind == "dirichlet" else None,
        ess=prior.ess if prior.kind == "bdeu" else None,
    )


@dataclass(frozen=True)
class Structure:
    """The scored CPDs of one candidate network (``network``: which transitions it scores)."""

    name: str
    network: str  # "r_dbn" (scooter events) or "o_dbn" (robot events)
    cpds: tuple[CPDSpec, ...]
    description: str


def scored_cpds(specs: tuple[CPDSpec, ...]) -> tuple[CPDSpec, ...]:
    """The CPDs of a model-definition section that the held-out score counts, in their order.

    Fixed tables (action roots, deterministic alignment) add the same constant to every
    structure; wO is never measured in the study, so nothing can score it.
    """
    return tuple(s for s in specs if s.fitted and base_name(s.variable) not in UNMEASURED)


def edit_edges(
    base: tuple[CPDSpec, ...], remove: tuple[tuple[str, str], ...] = (), add: tuple[tuple[str, str], ...] = ()
) -> tuple[CPDSpec, ...]:
    """``base`` with edges ``(parent, child)`` removed or added; an added parent goes last.

    Parent order fixes the count layout (and so the order of floating-point sums), so the
    remaining parents keep theirs.
    """
    known = {(p, s.variable) for s in base for p in s.parents}
    for edge in remove:
        if edge not in known:
            raise ValueError(f"edge {edge[0]} -> {edge[1]} is not in the structure")
    out = []
    for s in base:
        parents = tuple(p for p in s.parents if (p, s.variable) not in remove)
        parents += tuple(p for p, child in add if child == s.variable and p not in parents)
        out.append(CPDSpec(s.variable, parents, s.fitted))
    return tuple(out)


#: Slice-(k-1) roots, fitted on the states the transitions start from (the model's initial slice).
ROOTS = scored_cpds(INITIAL_CPDS)
R_DBN = Structure("r_dbn", "r_dbn", ROOTS + scored_cpds(R_DBN_CPDS), "the paper's scooter-contributor network")
O_DBN = Structure("o_dbn", "o_dbn", ROOTS + scored_cpds(O_DBN_CPDS), "the paper's robot-contributor network")


def _r(name: str, description: str, remove=(), add=()) -> Structure:
    return Structure(name, "r_dbn", edit_edges(R_DBN.cpds, remove, add), description)


def _o(name: str, description: str, remove=(), add=()) -> Structure:
    return Structure(name, "o_dbn", edit_edges(O_DBN.cpds, remove, add), description)


#: Alternatives to the paper's selection, one changed assumption each (edges of the model definition's structures).
ALTERNATIVES: tuple[Structure, ...] = (
    _r("r_no_t_to_w", "scooter network without the in-slice edge t[k] -> w[k]", remove=(("t[k]", "w[k]"),)),
    _r(
        "r_no_al",
        "scooter network without alignment (al[k] -> w[k], al[k] -> t[k] removed)",
        remove=(("al[k]", "w[k]"), ("al[k]", "t[k]")),
    ),
    _r(
        "r_no_al_to_w",
        "scooter network without al[k] -> w[k] (alignment reaches w only through t[k])",
        remove=(("al[k]", "w[k]"),),
    ),
    _r("r_no_al_to_t", "scooter network without al[k] -> t[k]", remove=(("al[k]", "t[k]"),)),
    _r("r_no_aR_to_t", "scooter network without the action edge aR[k] -> t[k]", remove=(("aR[k]", "t[k]"),)),
    _r("r_aR_to_w", "scooter network with an extra edge aR[k] -> w[k]", add=(("aR[k]", "w[k]"),)),
    _r("r_intention_root", "scooter network with intention independent of w[k-1]", remove=(("w[k-1]", "i[k]"),)),
    _o("o_no_t_to_w", "robot network without the in-slice edge t[k] -> w[k]", remove=(("t[k]", "w[k]"),)),
    _o("o_aO_to_t", "robot network with an extra edge aO[k] -> t[k]", add=(("aO[k]", "t[k]"),)),
    _o("o_no_aO", "robot network without the action edge aO[k] -> w[k]", remove=(("aO[k]", "w[k]"),)),
)
ALL_STRUCTURES = (R_DBN, O_DBN) + ALTERNATIVES


def _n_cells(spec: CPDSpec) -> int:
    return spec.card * int(np.prod(spec.parent_cards, dtype=int))


@dataclass(frozen=True)
class CountLayout:
    """Where each (key, spec) table sits in a flat count vector; ``key`` names the row set."""

    entries: tuple[tuple[str, CPDSpec], ...]

    @cached_property
    def offsets(self) -> np.ndarray:
        """Start of every entry's cells (computed once: the evaluation asks thousands of times)."""
        sizes = [_n_cells(s) for _, s in self.entries]
        offs = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        offs.setflags(write=False)
        return offs

    @property
    def size(self) -> int:
        return int(self.offsets[-1])

    def slice(self, key: str, variable: str) -> tuple[slice, CPDSpec]:
        offs = self.offsets
        for n, (k, s) in enumerate(self.entries):
            if k == key and s.variable == variable:
                return slice(offs[n], offs[n + 1]), s
        raise KeyError((key, variable))

    @cached_property
    def _index(self) -> dict:
        return {entry: n for n, entry in enumerate(self.entries)}

    def index_of(self, key: str, spec: CPDSpec) -> int:
        return self._index[(key, spec)]

    def bounds(self, key: str, spec: CPDSpec) -> builtins.slice:  # builtins: the method above is `slice`
        n = self.index_of(key, spec)
        return slice(int(self.offsets[n]), int(self.offsets[n + 1]))


def cell_index(rows: dict[str, np.ndarray], spec: CPDSpec) -> np.ndarray:
    """Flat index of each row's cell in the tensor layout ``(card, *parent_cards)``."""
    idx = np.asarray(rows[spec.variable], dtype=np.int64)
    for p in spec.parents:
        idx = idx * card(p) + np.asarray(rows[p], dtype=np.int64)
    return idx


def count_matrix(
    layout: CountLayout, row_sets: dict[str, tuple[dict[str, np.ndarray], np.ndarray]], n_groups: int
) -> np.ndarray:
    """Counts per group (rider) and cell: shape ``(n_groups, layout.size)``.

    ``row_sets[key] = (rows, group)``: the rows of one kind (e.g. scooter transitions) and
    the group index (0..n_groups-1) of each row.  A negative state means "not measured"; a
    row counts for a CPD only when the variable and all its parents are measured (the
    fitting helper's rule in ``transitions.cpd_rows``).
    """
    out = np.zeros((n_groups, layout.size))
    offs = layout.offsets
    for n, (key, spec) in enumerate(layout.entries):
        rows, group = row_sets[key]
        if len(group) == 0:
            continue
        measured = np.ones(len(group), dtype=bool)
        for name in (spec.variable, *spec.parents):
            measured &= np.asarray(rows[name]) >= 0
        cells = cell_index(rows, spec)[measured]
        width = offs[n + 1] - offs[n]
        flat = np.bincount(np.asarray(group)[measured] * width + cells, minlength=n_groups * width)
        out[:, offs[n] : offs[n + 1]] = flat.reshape(n_groups, width)
    return out


def cpd_from_counts(counts: np.ndarray, spec: CPDSpec, prior: Prior) -> np.ndarray:
    """``(..., cells)`` counts -> ``(..., card, *parent_cards)`` CPDs (columns sum to 1)."""
    lead = counts.shape[:-1]
    c = counts.reshape(*lead, spec.card, -1) + prior.pseudo_count(spec)
    total = c.sum(axis=-2, keepdims=True)
    cpd = np.divide(c, total, out=np.full_like(c, 1.0 / spec.card), where=total > 0)
    return cpd.reshape(*lead, *spec.tensor_shape)


def loglik_from_counts(
    train: np.ndarray | None,
    test: np.ndarray,
    layout: CountLayout,
    keys,
    prior: Prior,
    entry_logliks: dict | None = None,
) -> np.ndarray:
    """Held-out log-likelihood (nats) per fold of the ``keys`` entries: ``(n_folds,)``.

    ``entry_logliks`` (from :func:`entry_logliks`): every entry's per-fold value computed once,
    for scoring several structures that share CPDs on the same folds (the same numbers); ``train``
    is then not read (None is fine).
    """
    offs = layout.offsets
    total = np.zeros(test.shape[0])
    for n, entry in enumerate(layout.entries):
        if entry not in keys:
            continue
        if entry_logliks is not None:
            total += entry_logliks[entry]
            continue
        assert train is not None, "loglik_from_counts: train counts are needed without entry_logliks"
        total += _entry_loglik(train[:, offs[n] : offs[n + 1]], test[:, offs[n] : offs[n + 1]], entry[1], prior)
    return total


def loglik_of_tables(tables: np.ndarray, test: np.ndarray) -> np.ndarray:
    """Held-out log-likelihood (nats) per fold: ``sum(test_counts * log CPD)`` over the cells.

    ``tables``: each fold's fitted CPD, ``test``: its test counts (fold axis first, any cell
    layout of the same size).  A cell the test never visits adds nothing, even where the CPD is 0.
    """
    t = test.reshape(test.shape[0], -1)
    with np.errstate(divide="ignore"):
        logp = np.log(tables.reshape(tables.shape[0], -1))
    return np.where(t > 0, t * logp, 0.0).sum(axis=1)


def _entry_loglik(train: np.ndarray, test: np.ndarray, spec: CPDSpec, prior: Prior) -> np.ndarray:
    return loglik_of_tables(cpd_from_counts(train, spec, prior), test)


def entry_logliks(train: np.ndarray, test: np.ndarray, layout: CountLayout, prior: Prior, keys=None) -> dict:
    """Per-fold held-out log-likelihood of every layout entry (or of those in ``keys``)."""
    offs = layout.offsets
    return {
        entry: _entry_loglik(train[:, offs[n] : offs[n + 1]], test[:, offs[n] : offs[n + 1]], entry[1], prior)
        for n, entry in enumerate(layout.entries)
        if keys is None or entry in keys
    }
