"""A rider's model: the population model's Dirichlet pseudo-counts at strength ``s`` plus the
rider's expected counts.

Each column of a personalised CPD (one parent configuration ``u``) has the prior
``Dirichlet(s * P_pop(. | u))``: the population model's column as the mean, ``s`` pseudo-counts
of weight (``s`` is per column, in trips'-worth of events seen in that configuration).  With
the rider's expected counts ``N(x, u)`` the posterior mean is

    P_rider(x | u) = (s * P_pop(x | u) + N(x, u)) / (s + sum_x N(x, u)).

A column the rider never visited (``sum_x N = 0``) keeps the population's numbers **bit for
bit** (not recomputed), so a rider with no history gets exactly the population model: the
same object, tables and fingerprint.  ``s`` is chosen by held-out evidence on the study.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.model_file import WBTModel
from .counts import RiderCounts

#: Accepted strengths (pseudo-counts per column): above 0, at most this (a larger one is the
#: population model to the printed digits; use ``math.inf`` for "never personalise").
MAX_STRENGTH = 1e9


def check_strength(strength: float) -> None:
    if not (isinstance(strength, (int, float)) and not isinstance(strength, bool)):
        raise ValueError(f"strength must be a number, got {strength!r}")
    if not (strength == math.inf or (math.isfinite(strength) and 0.0 < strength <= MAX_STRENGTH)):
        raise ValueError(f"strength must be in (0, {MAX_STRENGTH:g}] or inf, got {strength!r}")


def rider_model(population: WBTModel, counts: RiderCounts | None, strength: float) -> WBTModel:
    """The rider's CPDs (a :class:`WBTModel` the engine compiles as any other).

    ``counts`` None, with no trips, or ``strength`` inf: ``population`` itself.  Counts of
    another model raise ValueError (the caller decides: the store never hands them over).
    """
    check_strength(strength)
    if counts is None or counts.trips == 0 or strength == math.inf:
        return population
    counts.check(population)
    cpds = {section: dict(tables) for section, tables in population.cpds.items()}
    for (section, variable), n in counts.tables.items():
        p = population.cpds[section][variable]
        column = n.sum(axis=0, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            posterior = (strength * p + n) / (strength + column)
        cpds[section][variable] = np.where(column > 0.0, posterior, p)
    metadata = dict(population.metadata)
    metadata["rider"] = {
        "population_fingerprint": population.fingerprint(),
        "trips": counts.trips,
        "strength": float(strength),
    }
    # no family records: they describe how the population tables were made, not these
    return WBTModel(cpds=cpds, metadata=metadata)
