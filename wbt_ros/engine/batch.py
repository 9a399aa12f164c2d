"""The exact filter vectorised over many trips: beliefs as arrays of shape ``(trips, 36)``.

Why: simulating policies, scoring many event logs and off-policy evaluation run the same
filter as :class:`~wbt_ros.engine.BeliefTracker` on thousands of trips; one 36x36 product per
event in a Python loop would cost ~10 us each, a batched matrix product costs well under 1 us
per trip-event.  ``tests/test_batch.py`` holds it equal to ``BeliefTracker`` per trip (1e-12).

Everything here is a pure function of numpy arrays (no state, no pandas): a partitioned data set
of trips (a Dask bag/DataFrame partition, a multiprocessing chunk) maps over
:func:`filter_trips` unchanged, and the results of the partitions concatenate to the result of
the whole (trips never interact).  See docs/fitting.md, "Many trips at once".

Encoding of a trip (one row of every ``(trips, events)`` array, padded on the right):

* ``kind``: :data:`PAD` (no event; the trip has ended), :data:`ROBOT`, :data:`SCOOTER`, or
  :data:`REPORT` (a rider self-report, not an interaction event);
* ``action``: 0 unyield / 1 yield for robot and scooter events (ignored otherwise);
* ``intention``: 0/1 the rider's stated intention before a scooter action, -1 not stated;
* ``report_w``, ``report_t``: self-reports on 1..7 for REPORT events, NaN = not reported.

The rider's previous stated intention (``ip[k]``, the history variable of a model whose
intention depends on it, e.g. ``params/selected_model.yaml``) is not an input: it is a function
of the trip's own stated intentions, carried per trip as a *context* array (``ip`` state: 0 none,
1 unyield, 2 yield; :func:`next_context`).  For a model whose intention ignores it the context
stays 0 throughout, so the paper's model runs the very same products as before.

Units as the tracker: beliefs are probabilities over bins, means on [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.definition import BIN_VALUES, N_BINS, UNYIELD, YIELD
from .batch_steps import (  # re-exported (__all__): the batched engine's public steps
    BatchEvidenceError,
    _contexts,
    _grouped_product,
    best_actions,
    condition_on_intention,
    condition_on_reports,
    expected_utilities,
    means,
    next_context,
    prior,
    report_likelihoods,
    robot_step,
    scooter_kernels,
    scooter_step,
    utility_vectors,
)
from .decision import check_objective
from .kernels import N_JOINT, T_OF_STATE, W_OF_STATE, CompiledModel
from .report_likelihood import ReportLikelihood

__all__ = [
    "CHUNK",
    "KIND_NAMES",
    "PAD",
    "REPORT",
    "ROBOT",
    "SCOOTER",
    "BatchEvidenceError",
    "TripBeliefs",
    "TripEvents",
    "best_actions",
    "condition_on_intention",
    "condition_on_reports",
    "expected_utilities",
    "filter_trips",
    "means",
    "next_context",
    "prior",
    "report_likelihoods",
    "robot_step",
    "scooter_kernels",
    "scooter_step",
    "utility_vectors",
]

PAD, ROBOT, SCOOTER, REPORT = 0, 1, 2, 3
KIND_NAMES = ("pad", "robot", "scooter", "report")


@dataclass(frozen=True)
class TripEvents:
    """Events of many trips, arrays of shape ``(trips, max_events)`` (see the module doc)."""

    kind: np.ndarray
    action: np.ndarray
    intention: np.ndarray
    report_w: np.ndarray
    report_t: np.ndarray

    @classmethod
    def build(cls, kind, action=None, intention=None, report_w=None, report_t=None) -> TripEvents:
        kind = np.asarray(kind, dtype=np.int64)
        if kind.ndim != 2:
            raise ValueError(f"kind must be a (trips, events) array, got shape {kind.shape}")
        shape = kind.shape
        full = lambda x, fill, dt: np.full(shape, fill, dtype=dt) if x is None else np.asarray(x, dtype=dt)  # noqa: E731
        ev = cls(
            kind,
            full(action, 0, np.int64),
            full(intention, -1, np.int64),
            full(report_w, np.nan, float),
            full(report_t, np.nan, float),
        )
        ev.validate()
        return ev

    @property
    def shape(self) -> tuple[int, int]:
        return self.kind.shape

    def validate(self) -> None:
        for name in ("action", "intention", "report_w", "report_t"):
            if getattr(self, name).shape != self.kind.shape:
                raise ValueError(f"{name} has shape {getattr(self, name).shape}, kind has {self.kind.shape}")
        if not np.isin(self.kind, (PAD, ROBOT, SCOOTER, REPORT)).all():
            raise ValueError("kind entries must be PAD 0, ROBOT 1, SCOOTER 2 or REPORT 3")
        acting = (self.kind == ROBOT) | (self.kind == SCOOTER)
        if not np.isin(self.action[acting], (0, 1)).all():
            raise ValueError("robot and scooter events need action 0 (unyield) or 1 (yield)")
        if not np.isin(self.intention[self.kind == SCOOTER], (-1, 0, 1)).all():
            raise ValueError("intention must be -1 (not stated), 0 or 1")
        rep = self.kind == REPORT
        for name in ("report_w", "report_t"):
            v = getattr(self, name)[rep]
            ok = np.isnan(v) | ((v >= 1.0) & (v <= 7.0))
            if not ok.all():
                raise ValueError(f"{name} must be on 1..7 or NaN (not reported)")
        if rep.any() and (np.isnan(self.report_w[rep]) & np.isnan(self.report_t[rep])).any():
            raise ValueError("a REPORT event carries neither well-being nor trust")

    def take(self, trips) -> TripEvents:
        """The same encoding for a subset of trips (a partition)."""
        return TripEvents(*(getattr(self, f)[trips] for f in ("kind", "action", "intention", "report_w", "report_t")))


# --- whole trips -------------------------------------------------------------------------


@dataclass(frozen=True)
class TripBeliefs:
    """Outputs of :func:`filter_trips`, ``(trips, events)`` arrays (NaN where not defined).

    ``mean_*`` is the belief after each event (after a report: conditioned on it; PAD: NaN);
    ``eu`` (trips, events, 2) the expected utilities of a scooter event's decision, computed
    after its intention (if stated) and before its action, as the node publishes them;
    ``wt``/``wo`` the beliefs after each trip's last event, ``context`` the ``ip`` state then
    (the previous stated intention; always 0 for a model whose intention ignores it).
    """

    mean_w: np.ndarray
    mean_t: np.ndarray
    mean_wo: np.ndarray
    eu: np.ndarray
    wt: np.ndarray
    wo: np.ndarray
    context: np.ndarray

    @property
    def recommended(self) -> np.ndarray:
        """(trips, events) recommended action at scooter events, -1 elsewhere."""
        out = np.full(self.mean_w.shape, -1, dtype=np.int64)
        ok = ~np.isnan(self.eu[..., 0])
        out[ok] = (self.eu[..., YIELD][ok] >= self.eu[..., UNYIELD][ok]).astype(np.int64)
        return out


#: Trips filtered together: their beliefs (chunk x 36 doubles, 2.4 MB) stay in the CPU cache.
CHUNK = 8192


def filter_trips(
    cm: CompiledModel,
    events: TripEvents,
    objective: str = "wellbeing",
    yield_cost: float = 0.0,
    report_likelihood: ReportLikelihood | None = None,
    start=None,
    chunk: int = CHUNK,
) -> TripBeliefs:
    """Run every trip through the filter from the prior (or ``start = (wt, wo)`` or ``(wt, wo, ip)``).

    The previous stated intention (``ip``) starts at "none" (or ``start``'s third array) and
    follows each trip's stated intentions; ``TripBeliefs.context`` holds it after the last event.
    Pure: depends on its arguments only, so ``filter_trips(cm, ev.take(part))`` over any
    partition of the trips gives the rows of ``filter_trips(cm, ev)`` (to the last bit or
    two: BLAS may block a product differently for another number of rows).
    """
    check_objective(objective, yield_cost)
    n = events.shape[0]
    matrix = (report_likelihood or ReportLikelihood()).matrix()
    wt, wo = prior(cm, n) if start is None else (np.array(start[0], dtype=float), np.array(start[1], dtype=float))
    ctx = np.zeros(n, dtype=np.int64)
    if start is not None and len(start) > 2 and cm.uses_previous_intention:
        ctx = _contexts(start[2], n).copy()
        if not np.isin(ctx, (0, 1, 2)).all():
            raise ValueError("start context must hold ip states 0 (none), 1 (unyield) or 2 (yield)")
    parts = [
        _filter_chunk(
            cm,
            events.take(slice(lo, lo + chunk)),
            objective,
            yield_cost,
            matrix,
            wt[lo : lo + chunk].copy(),
            wo[lo : lo + chunk].copy(),
            ctx[lo : lo + chunk].copy(),
        )
        for lo in range(0, max(n, 1), chunk)
    ]
    if len(parts) == 1:
        return parts[0]
    fields = ("mean_w", "mean_t", "mean_wo", "eu", "wt", "wo", "context")
    return TripBeliefs(*(np.concatenate([getattr(p, f) for p in parts]) for f in fields))


def _chunk_tables(cm: CompiledModel, objective: str) -> dict[str, np.ndarray]:
    """The per-event matrices of :func:`_filter_chunk`, one block per ``ip`` context (one block
    for a model whose intention ignores it, so the paper's model multiplies exactly as before).

    Intention evidence is folded into the kernels: ``(b * lik / Z) @ K == (b @ diag(lik) K) / Z``,
    so a stated intention costs no extra pass over the beliefs.
    """
    n_ctx = 3 if cm.uses_previous_intention else 1
    lik = cm.intention_by_context[:n_ctx]  # (ctx, 2 i, 36)
    # rider steps: ctx*4 + i*2 + a stated (likelihood folded in); then ctx*2 + a not stated; then robot a
    folded = [lik[c, i][:, None] * cm.r_joint[a, int(i == a)] for c in range(n_ctx) for i in (0, 1) for a in (0, 1)]
    marg = cm.r_joint_marg_by_context[:n_ctx].reshape(2 * n_ctx, N_JOINT, N_JOINT)
    v = utility_vectors(cm, objective)
    # EU terms per context block of 6: not stated a = 0, 1; stated intention i, action a at 2 + i*2 + a
    eu_cols = np.concatenate(
        [
            np.concatenate(
                [
                    v["marg_by_context"][c],
                    np.stack([lik[c, i] * v["known"][a, int(i == a)] for i in (0, 1) for a in (0, 1)]),
                ]
            )
            for c in range(n_ctx)
        ]
    ).T  # (36, 6 * n_ctx)
    other_k = np.concatenate([cm.r_other, cm.o_other[None]])  # 0..1 scooter a, 2 robot
    return {
        "rider_k": np.concatenate([np.stack(folded), marg, cm.o_joint]),
        "other_cat": np.concatenate(list(other_k), axis=1),  # (6, 18): all three at once
        "eu_cols": eu_cols,
        "z_cols": np.concatenate([np.ones((1, N_JOINT)), lik.reshape(2 * n_ctx, N_JOINT)]).T,  # 1, P(i | ., ctx)
        "other_u": v["other"],
        "n_ctx": np.array(n_ctx),
    }


def _filter_chunk(cm, events, objective, yield_cost, matrix, wt, wo, ctx) -> TripBeliefs:
    n, k_max = events.shape
    tab = _chunk_tables(cm, objective)
    n_ctx = int(tab["n_ctx"])
    rider_k, other_cat, eu_cols, z_cols = tab["rider_k"], tab["other_cat"], tab["eu_cols"], tab["z_cols"]
    state_u = np.stack([W_OF_STATE, T_OF_STATE], axis=1)
    mw, mt, mo = (np.full((n, k_max), np.nan) for _ in range(3))
    eu_all = np.full((n, k_max, 2), np.nan)
    rows_n = np.arange(n)
    for k in range(k_max):
        kind, act, inten = events.kind[:, k], events.action[:, k], events.intention[:, k]
        scooter = kind == SCOOTER
        stated = scooter & (inten >= 0)
        acting = (kind == ROBOT) | scooter
        z = None
        if stated.any():
            z = (wt @ z_cols)[rows_n, np.where(stated, 1 + 2 * ctx + inten, 0)]  # P(stated intention), 1 elsewhere
            bad = ~(z > 0.0)
            if bad.any():
                raise BatchEvidenceError(
                    f"this intention has probability 0 in trip(s) {np.flatnonzero(bad)[:10].tolist()}"
                )
        sc = np.flatnonzero(scooter)
        if len(sc):
            eu_all[sc, k] = _scooter_eus(sc, wt, wo, ctx, inten, z, eu_cols, tab, objective, yield_cost)
        n_folded = 4 * n_ctx
        ids = np.where(
            scooter,
            np.where(inten >= 0, 4 * ctx + 2 * np.maximum(inten, 0) + act, n_folded + 2 * ctx + act),
            n_folded + 2 * n_ctx + act,
        )
        o_ids = np.where(scooter, act, 2)
        if acting.all():
            wt = _grouped_product(wt, ids, rider_k)
            if z is not None:
                wt /= z[:, None]
            wo = (wo @ other_cat).reshape(n, 3, N_BINS)[rows_n, o_ids]
        else:
            rows = np.flatnonzero(acting)
            if len(rows):
                new = _grouped_product(wt[rows], ids[rows], rider_k)
                wt[rows] = new if z is None else new / z[rows, None]
                wo[rows] = (wo[rows] @ other_cat).reshape(len(rows), 3, N_BINS)[np.arange(len(rows)), o_ids[rows]]
        if n_ctx > 1 and stated.any():
            ctx = np.where(stated, inten + 1, ctx)
        rep = np.flatnonzero(kind == REPORT)
        if len(rep):
            wt[rep] = condition_on_reports(wt[rep], events.report_w[rep, k], events.report_t[rep, k], matrix)
        _record_means(kind != PAD, k, wt, wo, state_u, mw, mt, mo)
    return TripBeliefs(mw, mt, mo, eu_all, wt, wo, ctx)


def _scooter_eus(sc, wt, wo, ctx, inten, z, eu_cols, tab, objective, yield_cost) -> np.ndarray:
    """EU(unyield), EU(yield) of the trips ``sc`` whose step is a scooter decision, before it is taken:
    the intention-context column block of each trip, conditioned on a stated intention (``z``)."""
    cols = wt[sc] @ eu_cols
    i_sc = inten[sc]
    known = i_sc >= 0
    base = 6 * ctx[sc] + np.where(known, 2 + 2 * np.maximum(i_sc, 0), 0)
    eu = cols[np.arange(len(sc))[:, None], base[:, None] + np.arange(2)]
    if z is not None:
        eu = eu / z[sc, None]
    if objective == "tradeoff":
        eu = eu + wo[sc] @ tab["other_u"].T
        eu[:, YIELD] -= yield_cost
    return eu


def _record_means(live, k, wt, wo, state_u, mw, mt, mo) -> None:
    """Write step ``k``'s means of w, t (``wt``) and wO (``wo``) for the trips that have a step ``k``."""
    if live.all():
        m = wt @ state_u
        mw[:, k], mt[:, k], mo[:, k] = m[:, 0], m[:, 1], wo @ BIN_VALUES
    elif live.any():
        r = np.flatnonzero(live)
        m = wt[r] @ state_u
        mw[r, k], mt[r, k], mo[r, k] = m[:, 0], m[:, 1], wo[r] @ BIN_VALUES
