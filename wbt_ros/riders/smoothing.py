"""Exact smoothing (forward-backward) over one trip's latent ``(w, t)``: its expected counts.

The chain is the engine's: 36 joint states per slice, one transition per event (the R-DBN
with the intention known, or summed over it; the O-DBN), self-reports and measurements as
likelihoods on a slice.  The scaled forward pass is the engine's filter; the backward pass
gives every pairwise posterior ``P(s[k-1], i[k], s[k] | whole trip)``, and summing those into
the CPDs' cells gives the trip's expected sufficient statistics (:class:`RiderCounts`, one
trip).  A trip of ``n`` events costs ``O(n)`` 36x36 products; ``tests/test_rider_smoothing.py``
checks the counts and the evidence against brute-force enumeration of every latent path.

The counts are computed under the model the trip ran with (the rider's model at trip start):
one pass per trip, never revisited when later trips change the rider's model (an online
approximation of the rider's posterior; the exact one would re-smooth every trip).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..engine.belief import ImpossibleEvidence
from ..engine.kernels import N_JOINT, CompiledModel
from ..model.definition import N_BINS, alignment
from .counts import RiderCounts, zero_counts
from .trip import ROBOT, Trip, TripStep

_ONES = np.ones(N_JOINT)
_B = N_BINS


@dataclass(frozen=True)
class TripSmoothing:
    """``counts``: the trip's expected counts (``trips == 1``); ``log_evidence``: the natural
    log of P(everything seen on the trip) under the model; ``posteriors``: ``P(w, t)`` of every
    slice given the whole trip, shape ``(events + 1, 36)``."""

    counts: RiderCounts
    log_evidence: float
    posteriors: np.ndarray


def _pieces(cm: CompiledModel, step: TripStep) -> list[tuple[int | None, np.ndarray]]:
    """The step's transition split by the intention it sums over: ``[(i, T_i)]`` with
    ``T_i[s, s'] = P(i | w) P(s' | s, action, al(i))`` (robot: ``[(None, T)]``)."""
    if step.contributor == ROBOT:
        return [(None, cm.o_joint[step.action])]
    intentions = (0, 1) if step.intention is None else (step.intention,)
    return [
        (i, cm.intention_by_context[step.context, i][:, None] * cm.r_joint[step.action, alignment(i, step.action)])
        for i in intentions
    ]


def smooth_trip(cm: CompiledModel, trip: Trip) -> TripSmoothing:
    """The trip's expected counts, evidence and smoothed slices under ``cm``.

    The counts belong to the population model: ``cm``'s own, or, for a rider's model made by
    :func:`~wbt_ros.riders.posterior.rider_model`, the population model it was made from.
    Raises ``ImpossibleEvidence`` when what was seen has probability 0 under the model.
    """
    n = len(trip.steps)
    likelihoods = [trip.before if trip.before is not None else _ONES]
    likelihoods += [s.after if s.after is not None else _ONES for s in trip.steps]
    transitions = [_pieces(cm, s) for s in trip.steps]
    alpha = np.empty((n + 1, N_JOINT))
    scale = np.empty(n + 1)
    first = cm.prior_wt * likelihoods[0]
    for k in range(n + 1):
        if k > 0:
            first = (alpha[k - 1] @ sum(t for _, t in transitions[k - 1])) * likelihoods[k]
        scale[k] = first.sum()
        if not scale[k] > 0.0:
            raise ImpossibleEvidence(f"the trip's evidence up to event {k} has probability 0 under the model")
        alpha[k] = first / scale[k]
    beta = np.empty((n + 1, N_JOINT))
    beta[n] = 1.0
    for k in range(n, 0, -1):
        beta[k - 1] = sum(t for _, t in transitions[k - 1]) @ (likelihoods[k] * beta[k]) / scale[k]
    counts = zero_counts(cm.model)
    counts.fingerprint = population_fingerprint(cm)
    counts.trips = 1
    _add_initial(counts, alpha[0] * beta[0])
    for k, step in enumerate(trip.steps, start=1):
        right = likelihoods[k] * beta[k] / scale[k]
        for intention, t in transitions[k - 1]:
            _add_step(counts, step, intention, alpha[k - 1][:, None] * t * right[None, :])
    return TripSmoothing(counts, float(np.log(scale).sum()), alpha * beta)


def population_fingerprint(cm: CompiledModel) -> str:
    """The fingerprint of the population model behind ``cm`` (its own unless a rider's model)."""
    rider = cm.model.metadata.get("rider")
    if isinstance(rider, dict) and isinstance(rider.get("population_fingerprint"), str):
        return rider["population_fingerprint"]
    return cm.fingerprint


def _add_initial(counts: RiderCounts, gamma: np.ndarray) -> None:
    joint = gamma.reshape(_B, _B)  # [w, t]
    counts.tables[("initial", "t[k-1]")] += joint.sum(axis=0)
    counts.tables[("initial", "w[k-1]")] += joint


def _add_step(counts: RiderCounts, step: TripStep, intention: int | None, xi: np.ndarray) -> None:
    """Add one pairwise posterior ``xi[s, s']`` (for this intention) into the CPDs' cells."""
    x = xi.reshape(_B, _B, _B, _B)  # [w, t, w', t']
    t_pairs = x.sum(axis=(0, 2)).T  # [t', t]
    w_pairs = x.sum(axis=1).transpose(1, 0, 2)  # [w', w, t']
    a = step.action
    if step.contributor == ROBOT:
        counts.tables[("o_dbn", "t[k]")] += t_pairs
        counts.tables[("o_dbn", "w[k]")][:, :, a, :] += w_pairs
        return
    assert intention is not None
    al = alignment(intention, a)
    i_table = counts.tables[("r_dbn", "i[k]")]
    w_prev = x.sum(axis=(1, 2, 3))
    if i_table.ndim == 3:  # i[k] | w[k-1], ip[k]
        i_table[intention, :, step.context] += w_prev
    else:
        i_table[intention] += w_prev
    counts.tables[("r_dbn", "t[k]")][:, :, a, al] += t_pairs
    counts.tables[("r_dbn", "w[k]")][:, :, al, :] += w_pairs
