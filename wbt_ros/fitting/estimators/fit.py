"""Bayesian parameter estimation of every fitted CPD, with pgmpy and with plain counts.

Each CPD ``P(X | Pa(X))`` gets the posterior mean under a Dirichlet prior (paper eq. 8)::

    P(X = x | Pa = u) = (N[x, u] + alpha[x, u]) / (sum_x N[x, u] + sum_x alpha[x, u])

* ``prior="dirichlet"``: uniform ``alpha[x, u] = alpha`` (paper: "uniform hyperparameter"),
  so a column gets ``alpha * k`` pseudo-counts, ``k`` = card(X);
* ``prior="bdeu"``: ``alpha[x, u] = ess / (k * q)`` with ``q`` = number of parent
  configurations: ``ess`` pseudo-counts spread over the whole table.

Default: **BDeu with ESS 20**, what the authors' code fits (``kfold_2TBN.py``:
``prior_type="BDeu", equivalent_sample_size=20``), so the shipped model reproduces the model
behind the paper's figures.  It also suits the sparsity of the data: ``w[k] | w[k-1], al, t[k]``
has 72 parent configurations for 598 transitions; a uniform Dirichlet ``alpha = 1`` would add 6
pseudo-counts to columns that hold ~8 observations and pull them towards uniform, whereas BDeu
adds ~0.28 per column and leaves never-seen configurations uniform.

:func:`fit_model` uses pgmpy's ``BayesianEstimator`` (imported lazily); :func:`fit_counts` is the
project's own count-based estimate of the same formula; tests pin them equal to 1e-12.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ...model.definition import SECTIONS, CPDSpec
from ...model.model_file import WBTModel, spec_for
from .transitions import Tables, count_tensor, training_tables

if TYPE_CHECKING:  # annotations only (transitions.py imports pandas for the tables)
    import pandas as pd

PRIORS = ("bdeu", "dirichlet")
DEFAULT_PRIOR = "bdeu"
DEFAULT_ESS = 20.0
DEFAULT_ALPHA = 1.0


def pseudo_count(spec: CPDSpec, prior: str, alpha: float | None = None, ess: float | None = None) -> float:
    """The uniform per-cell pseudo-count of one CPD under ``prior``."""
    prior = prior.lower()
    if prior == "dirichlet":
        value = DEFAULT_ALPHA if alpha is None else float(alpha)
    elif prior == "bdeu":
        rows, cols = spec.table_shape
        value = (DEFAULT_ESS if ess is None else float(ess)) / (rows * cols)
    else:
        raise ValueError(f"prior must be one of {PRIORS}, got {prior!r}")
    if not value > 0 or not math.isfinite(value):
        raise ValueError(f"pseudo-counts must be positive and finite (alpha/ess), got {value!r}")
    return value


def _check_prior(prior: str, alpha: float | None, ess: float | None) -> str:
    prior = prior.lower()
    if prior not in PRIORS:
        raise ValueError(f"prior must be one of {PRIORS}, got {prior!r}")
    if prior == "dirichlet" and ess is not None:
        raise ValueError("ess applies to the bdeu prior; use alpha with dirichlet")
    if prior == "bdeu" and alpha is not None:
        raise ValueError("alpha applies to the dirichlet prior; use ess with bdeu")
    return prior


def prior_description(prior: str = DEFAULT_PRIOR, alpha: float | None = None, ess: float | None = None) -> dict:
    prior = _check_prior(prior, alpha, ess)
    if prior == "dirichlet":
        return {"type": "dirichlet", "alpha": DEFAULT_ALPHA if alpha is None else float(alpha)}
    return {"type": "bdeu", "equivalent_sample_size": DEFAULT_ESS if ess is None else float(ess)}


def _fit_every_cpd(
    tables: Tables, fit_one: Callable[[pd.DataFrame, CPDSpec], np.ndarray]
) -> dict[str, dict[str, np.ndarray]]:
    """``fit_one(rows, spec)`` for every fitted CPD of the model definition, by section."""
    return {
        section: {spec.variable: fit_one(tables[section][spec.variable], spec) for spec in specs if spec.fitted}
        for section, specs in SECTIONS.items()
    }


def fit_counts(
    df: pd.DataFrame,
    prior: str = DEFAULT_PRIOR,
    alpha: float | None = None,
    ess: float | None = None,
    tables: Tables | None = None,
) -> WBTModel:
    """Posterior-mean CPDs from counts (numpy only); ``df`` is a tidy event log."""
    prior = _check_prior(prior, alpha, ess)
    tables = training_tables(df) if tables is None else tables

    def fit_one(rows: pd.DataFrame, spec: CPDSpec) -> np.ndarray:
        posterior = count_tensor(rows, spec) + pseudo_count(spec, prior, alpha, ess)
        return posterior / posterior.sum(axis=0, keepdims=True)

    return WBTModel(
        cpds=_fit_every_cpd(tables, fit_one),
        metadata={"prior": prior_description(prior, alpha, ess), "estimator": "counts"},
    )


def _pgmpy_cpd(rows: pd.DataFrame, spec: CPDSpec, prior: str, alpha: float | None, ess: float | None) -> np.ndarray:
    """One CPD with pgmpy's BayesianEstimator, returned in the model's tensor layout.

    pgmpy sorts parents by name and, without ``state_names``, knows only the states present
    in the data; both are corrected here: every variable gets its full state list 0..card-1
    and the CPD is re-ordered to the model's parent order before its values are read.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)  # pgmpy 1.x deprecation notices
        # local, on purpose: only fit_model needs pgmpy; every evaluation imports this module for
        # fit_counts / pseudo_count (numpy, pinned to pgmpy in the tests) and need not load it
        from pgmpy.estimators import BayesianEstimator
        from pgmpy.models import DiscreteBayesianNetwork

    nodes = [spec.variable, *spec.parents]
    network = DiscreteBayesianNetwork([(p, spec.variable) for p in spec.parents])
    network.add_nodes_from(nodes)
    states = {n: list(range(c)) for n, c in zip(nodes, (spec.card, *spec.parent_cards))}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        estimator = BayesianEstimator(network, rows[nodes], state_names=states)
    if prior == "dirichlet":
        cpd = estimator.estimate_cpd(
            spec.variable, prior_type="dirichlet", pseudo_counts=pseudo_count(spec, prior, alpha, ess)
        )
    else:
        cpd = estimator.estimate_cpd(
            spec.variable, prior_type="BDeu", equivalent_sample_size=DEFAULT_ESS if ess is None else float(ess)
        )
    if spec.parents:
        cpd.reorder_parents(list(spec.parents), inplace=True)
    got_order = list(cpd.variables)
    if got_order != nodes:
        raise RuntimeError(f"pgmpy returned {got_order} for {nodes}")
    for n in nodes:
        if list(cpd.state_names[n]) != states[n]:
            raise RuntimeError(f"pgmpy state order of {n} is {cpd.state_names[n]}, expected {states[n]}")
    return np.asarray(cpd.values, dtype=float).reshape(spec.tensor_shape)


def fit_model(
    df: pd.DataFrame,
    prior: str = DEFAULT_PRIOR,
    alpha: float | None = None,
    ess: float | None = None,
    tables: Tables | None = None,
) -> WBTModel:
    """Fit every CPD with pgmpy's ``BayesianEstimator`` (``df``: tidy event log).

    ``alpha`` is the uniform Dirichlet pseudo-count (``prior="dirichlet"``, default 1);
    ``ess`` the BDeu equivalent sample size (``prior="bdeu"``, default 20).  Pseudo-counts
    integer-valued or not, the result equals :func:`fit_counts` to rounding.
    """
    prior = _check_prior(prior, alpha, ess)
    pseudo_count(SECTIONS["initial"][0], prior, alpha, ess)  # validates alpha / ess
    tables = training_tables(df) if tables is None else tables
    cpds = _fit_every_cpd(tables, lambda rows, spec: _pgmpy_cpd(rows, spec, prior, alpha, ess))
    return WBTModel(
        cpds=cpds,
        metadata={"prior": prior_description(prior, alpha, ess), "estimator": "pgmpy.estimators.BayesianEstimator"},
    )


@dataclass(frozen=True)
class LogLikelihood:
    """Held-out log-likelihood (natural log) of a tidy log's transitions under a model.

    ``total`` sums, over every fitted CPD, ``log P(x | parents)`` of each training-table row
    built from the log (the same rows :func:`fit_model` would count), i.e. the log-probability
    of the measured transitions given their measured previous states; fixed CPDs (uniform
    actions, deterministic alignment) are left out as they do not depend on the fit.
    ``by_section`` groups it as initial / r_dbn / o_dbn; ``rows`` counts the terms.
    """

    total: float
    by_cpd: dict[str, float] = field(default_factory=dict)  # "section/variable" -> sum
    rows: dict[str, int] = field(default_factory=dict)
    by_section: dict[str, float] = field(default_factory=dict)


def log_likelihood(model: WBTModel, df: pd.DataFrame, tables: Tables | None = None) -> LogLikelihood:
    """Log-likelihood of the transitions in tidy log ``df`` (e.g. a held-out fold) under ``model``.

    Cheap (one table lookup per row).  A zero probability gives ``-inf``; models fitted here
    never contain zeros because every prior is strictly positive.
    """
    tables = training_tables(df) if tables is None else tables
    by_cpd, rows, by_section = {}, {}, {}
    for section, specs in SECTIONS.items():
        by_section[section] = 0.0
        for spec in specs:
            if not spec.fitted:
                continue
            table = tables[section][spec.variable]
            tensor = model.tensor(section, spec_for(section, spec.variable).variable)
            idx = tuple(table[c].to_numpy() for c in (spec.variable, *spec.parents))
            with np.errstate(divide="ignore"):
                value = float(np.log(tensor[idx]).sum()) if len(table) else 0.0
            key = f"{section}/{spec.variable}"
            by_cpd[key], rows[key] = value, int(len(table))
            by_section[section] += value
    return LogLikelihood(total=float(sum(by_section.values())), by_cpd=by_cpd, rows=rows, by_section=by_section)


def prior_cross_validation(
    df, candidates=(("bdeu", 20.0), ("dirichlet", 1.0)), folds: int = 5, repeats: int = 3, seed: int = 0
) -> dict[tuple[str, float], float]:
    """Held-out log-likelihood per prior: participants split into ``folds`` groups, each fold
    fitted on the others with :func:`fit_counts` and scored with :func:`log_likelihood`; the sum
    over folds, averaged over ``repeats`` random splits.  ``candidates``: (prior, alpha or ess).
    Used to document the default prior (docs/fitting.md, "Data and fitting")."""
    participants = np.array(sorted(df["participant"].unique()))
    rng = np.random.default_rng(seed)
    totals = {c: 0.0 for c in candidates}
    for _ in range(repeats):
        for held_out in np.array_split(rng.permutation(participants), folds):
            test = df[df["participant"].isin(held_out)]
            train = df[~df["participant"].isin(held_out)]
            train_tables, test_tables = training_tables(train), training_tables(test)
            for prior, value in candidates:
                kw = {"alpha": value} if prior == "dirichlet" else {"ess": value}
                model = fit_counts(train, prior, tables=train_tables, **kw)
                totals[(prior, value)] += log_likelihood(model, test, tables=test_tables).total / repeats
    return totals
