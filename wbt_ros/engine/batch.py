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

Units as the tracker: beliefs are probabilities over bins, means on [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.definition import BIN_VALUES, LIKERT_EDGES, N_BINS, UNYIELD, YIELD
from .decision import check_objective
from .kernels import N_JOINT, T_OF_STATE, W_OF_STATE, CompiledModel
from .report_likelihood import ReportLikelihood

PAD, ROBOT, SCOOTER, REPORT = 0, 1, 2, 3
KIND_NAMES = ("pad", "robot", "scooter", "report")


class BatchEvidenceError(ValueError):
    """Evidence with probability 0 in some trips (their indices are in the message)."""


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


# --- pure steps on (trips, 36) / (trips, 6) arrays ---------------------------------------


def prior(cm: CompiledModel, n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.tile(cm.prior_wt, (n, 1)), np.tile(cm.prior_wo, (n, 1))


def _grouped_product(b: np.ndarray, ids: np.ndarray, kernels: np.ndarray) -> np.ndarray:
    """``out[r] = b[r] @ kernels[ids[r]]``: rows sorted by kernel once, one product per kernel."""
    n = b.shape[0]
    first = ids[0] if n else 0
    if n == 0 or (ids == first).all():
        return b @ kernels[first]
    order = np.argsort(ids, kind="stable")
    counts = np.bincount(ids, minlength=len(kernels))
    sorted_b = b[order]
    out_sorted = np.empty((n, kernels.shape[2]))
    lo = 0
    for k in np.flatnonzero(counts):
        hi = lo + counts[k]
        np.matmul(sorted_b[lo:hi], kernels[k], out=out_sorted[lo:hi])
        lo = hi
    out = np.empty_like(out_sorted)
    out[order] = out_sorted
    return out


def robot_step(cm: CompiledModel, wt: np.ndarray, wo: np.ndarray, action) -> tuple[np.ndarray, np.ndarray]:
    """O-DBN event for every row; ``action`` (trips,) 0/1."""
    action = np.broadcast_to(np.asarray(action, dtype=np.int64), (wt.shape[0],))
    return _grouped_product(wt, action, cm.o_joint), wo @ cm.o_other


def condition_on_intention(cm: CompiledModel, wt: np.ndarray, intention) -> np.ndarray:
    """Rows with ``intention`` 0/1 multiplied by P(i | w[k-1]) and renormalised; -1 unchanged."""
    intention = np.broadcast_to(np.asarray(intention, dtype=np.int64), (wt.shape[0],))
    known = intention >= 0
    if known.all():
        return _normalise(wt * cm.intention_by_state[intention], np.arange(wt.shape[0]), "this intention")
    rows = np.flatnonzero(known)
    if len(rows) == 0:
        return wt
    out = wt.copy()
    out[rows] = _normalise(wt[rows] * cm.intention_by_state[intention[rows]], rows, "this intention")
    return out


def _normalise(post: np.ndarray, rows: np.ndarray, what: str) -> np.ndarray:
    total = post.sum(axis=1, keepdims=True)
    bad = ~(total[:, 0] > 0.0)
    if bad.any():
        raise BatchEvidenceError(f"{what} has probability 0 in trip(s) {rows[bad][:10].tolist()}")
    return post / total


def _scooter_ids(action: np.ndarray, intention: np.ndarray) -> np.ndarray:
    """Kernel index into :func:`scooter_kernels`: 0..3 = a * 2 + alignment, 4 + a = not stated."""
    return np.where(intention >= 0, action * 2 + (intention == action), 4 + action)


def scooter_kernels(cm: CompiledModel) -> np.ndarray:
    return np.concatenate([cm.r_joint.reshape(4, N_JOINT, N_JOINT), cm.r_joint_marg])


def scooter_step(
    cm: CompiledModel, wt: np.ndarray, wo: np.ndarray, action, intention, kernels: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """R-DBN event.  Rows with a stated intention must already be conditioned on it."""
    n = wt.shape[0]
    action = np.broadcast_to(np.asarray(action, dtype=np.int64), (n,))
    intention = np.broadcast_to(np.asarray(intention, dtype=np.int64), (n,))
    kernels = scooter_kernels(cm) if kernels is None else kernels
    return (_grouped_product(wt, _scooter_ids(action, intention), kernels), _grouped_product(wo, action, cm.r_other))


def report_likelihoods(report_w: np.ndarray, report_t: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """(trips, 36) likelihood of self-reports (NaN = not reported) under ``matrix[j, b]``."""
    n = len(report_w)
    lik = np.ones((n, N_BINS, N_BINS))
    for scores, axis in ((report_w, 0), (report_t, 1)):
        scores = np.asarray(scores, dtype=float)
        have = ~np.isnan(scores)
        if not have.any():
            continue
        bins = np.digitize(scores[have], LIKERT_EDGES[1:-1], right=True)
        rows = matrix[bins]  # (m, 6) over the true bin
        lik[have] *= rows[:, :, None] if axis == 0 else rows[:, None, :]
    return lik.reshape(n, N_JOINT)


def condition_on_reports(wt: np.ndarray, report_w, report_t, matrix: np.ndarray) -> np.ndarray:
    lik = report_likelihoods(np.asarray(report_w, dtype=float), np.asarray(report_t, dtype=float), matrix)
    return _normalise(wt * lik, np.arange(wt.shape[0]), "this report")


def utility_vectors(cm: CompiledModel, objective: str) -> dict[str, np.ndarray]:
    """Per-state expected utilities of the next scooter event, the terms of EU(a) = b . v."""
    u = T_OF_STATE if objective == "trust" else W_OF_STATE
    marg = np.stack([cm.r_joint_marg[a] @ u for a in (UNYIELD, YIELD)])  # (2, 36)
    known = np.stack([[cm.r_joint[a, al] @ u for al in (0, 1)] for a in (UNYIELD, YIELD)])  # (2 a, 2 al, 36)
    return {
        "marg": marg,
        "known": known,
        "columns": np.concatenate([marg, known.reshape(4, N_JOINT)]).T,  # (36, 6)
        "other": np.stack([cm.r_other[a] @ BIN_VALUES for a in (UNYIELD, YIELD)]),
    }  # (2, 6)


def expected_utilities(
    cm: CompiledModel,
    wt: np.ndarray,
    wo: np.ndarray,
    objective: str = "wellbeing",
    yield_cost: float = 0.0,
    intention=None,
    vectors: dict | None = None,
) -> np.ndarray:
    """(trips, 2) EU of [unyield, yield], as :func:`~wbt_ros.engine.decision.expected_utilities` per row.

    Rows with a stated ``intention`` (0/1; -1 = none) must already be conditioned on it.
    """
    check_objective(objective, yield_cost)
    v = utility_vectors(cm, objective) if vectors is None else vectors
    n = wt.shape[0]
    cols = wt @ v["columns"]  # EU terms: marg a=0, a=1, then a*2+al
    eu = cols[:, :2].copy()
    if intention is not None:
        intention = np.broadcast_to(np.asarray(intention, dtype=np.int64), (n,))
        known = intention >= 0
        if known.any():
            r = np.flatnonzero(known) if not known.all() else slice(None)
            i = intention[r]
            eu[r, UNYIELD] = np.where(i == UNYIELD, cols[r, 3], cols[r, 2])  # a = 0: column 2 + al
            eu[r, YIELD] = np.where(i == YIELD, cols[r, 5], cols[r, 4])  # a = 1: column 4 + al
    if objective == "tradeoff":
        eu += wo @ v["other"].T
        eu[:, YIELD] -= yield_cost
    return eu


def best_actions(eu: np.ndarray) -> np.ndarray:
    """Argmax per row; an exact tie recommends yield (as the tracker)."""
    return (eu[:, YIELD] >= eu[:, UNYIELD]).astype(np.int64)


def means(wt: np.ndarray, wo: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """E[w], E[t], E[wO] on [0, 1] per row."""
    return wt @ W_OF_STATE, wt @ T_OF_STATE, wo @ BIN_VALUES


# --- whole trips -------------------------------------------------------------------------


@dataclass(frozen=True)
class TripBeliefs:
    """Outputs of :func:`filter_trips`, ``(trips, events)`` arrays (NaN where not defined).

    ``mean_*`` is the belief after each event (after a report: conditioned on it; PAD: NaN);
    ``eu`` (trips, events, 2) the expected utilities of a scooter event's decision, computed
    after its intention (if stated) and before its action, as the node publishes them;
    ``wt``/``wo`` the beliefs after each trip's last event.
    """

    mean_w: np.ndarray
    mean_t: np.ndarray
    mean_wo: np.ndarray
    eu: np.ndarray
    wt: np.ndarray
    wo: np.ndarray

    @property
    def recommended(self) -> np.ndarray:
        """(trips, events) recommended action at scooter events, -1 elsewhere."""
        out = np.full(self.mean_w.shape, -1, dtype=np.int64)
        ok = ~np.isnan(self.eu[..., 0])
        out[ok] = (self.eu[..., YIELD][ok] >= self.eu[..., UNYIELD][ok]).astype(np.int64)
        return out


#: Trips filtered together: their beliefs (chunk x 36 doubles, 2.4 MB) stay in the CPU cache.
CHUNK = 8192


def check_batchable(cm: CompiledModel) -> None:
    """Refuse a model whose intention depends on the previous stated intention (``ip[k]``).

    The batched filter carries no per-trip ``ip`` state yet; running such a model here would
    silently treat every decision as the rider's first.  ``BeliefTracker`` handles it exactly.
    """
    if cm.uses_previous_intention:
        raise ValueError(
            "the batched engine (simulation, batch replay) does not support a model whose intention "
            "depends on the previous stated intention (ip[k], e.g. params/selected_model.yaml) yet; "
            "use the paper's model here, or BeliefTracker (wbt replay, the node) for this one"
        )


def filter_trips(
    cm: CompiledModel,
    events: TripEvents,
    objective: str = "wellbeing",
    yield_cost: float = 0.0,
    report_likelihood: ReportLikelihood | None = None,
    start=None,
    chunk: int = CHUNK,
) -> TripBeliefs:
    """Run every trip through the filter from the prior (or ``start = (wt, wo)``).

    Pure: depends on its arguments only, so ``filter_trips(cm, ev.take(part))`` over any
    partition of the trips gives the rows of ``filter_trips(cm, ev)`` (to the last bit or
    two: BLAS may block a product differently for another number of rows).
    """
    check_objective(objective, yield_cost)
    check_batchable(cm)
    n = events.shape[0]
    matrix = (report_likelihood or ReportLikelihood()).matrix()
    wt, wo = prior(cm, n) if start is None else (np.array(start[0], dtype=float), np.array(start[1], dtype=float))
    parts = [
        _filter_chunk(
            cm,
            events.take(slice(lo, lo + chunk)),
            objective,
            yield_cost,
            matrix,
            wt[lo : lo + chunk].copy(),
            wo[lo : lo + chunk].copy(),
        )
        for lo in range(0, max(n, 1), chunk)
    ]
    if len(parts) == 1:
        return parts[0]
    return TripBeliefs(
        *(np.concatenate([getattr(p, f) for p in parts]) for f in ("mean_w", "mean_t", "mean_wo", "eu", "wt", "wo"))
    )


def _filter_chunk(cm, events, objective, yield_cost, matrix, wt, wo) -> TripBeliefs:
    """Intention evidence is folded into the kernels: ``(b * lik / Z) @ K == (b @ diag(lik) K) / Z``,
    so a stated intention costs no extra pass over the beliefs."""
    n, k_max = events.shape
    lik = cm.intention_by_state  # (2 i, 36)
    # rider steps: 0..3 scooter with stated intention i*2+a (likelihood folded in), 4..5 not stated, 6..7 robot
    folded = np.stack([lik[i][:, None] * cm.r_joint[a, int(i == a)] for i in (0, 1) for a in (0, 1)])
    rider_k = np.concatenate([folded, cm.r_joint_marg, cm.o_joint])
    other_k = np.concatenate([cm.r_other, cm.o_other[None]])  # 0..1 scooter a, 2 robot
    other_cat = np.concatenate(list(other_k), axis=1)  # (6, 18): all three at once
    v = utility_vectors(cm, objective)
    # EU terms: not stated a = 0, 1; stated intention i, action a at 2 + i*2 + a (likelihood folded in)
    eu_cols = np.concatenate(
        [v["marg"], np.stack([lik[i] * v["known"][a, int(i == a)] for i in (0, 1) for a in (0, 1)])]
    ).T  # (36, 6)
    z_cols = np.concatenate([np.ones((1, N_JOINT)), lik]).T  # (36, 3): 1, P(i=0|.), P(i=1|.)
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
            z = (wt @ z_cols)[rows_n, np.where(stated, inten + 1, 0)]  # P(stated intention), 1 elsewhere
            bad = ~(z > 0.0)
            if bad.any():
                raise BatchEvidenceError(
                    f"this intention has probability 0 in trip(s) {np.flatnonzero(bad)[:10].tolist()}"
                )
        sc = np.flatnonzero(scooter)
        if len(sc):
            cols = wt[sc] @ eu_cols
            i_sc = inten[sc]
            known = i_sc >= 0
            base = 2 + 2 * np.maximum(i_sc, 0)
            eu = np.where(known[:, None], cols[np.arange(len(sc))[:, None], base[:, None] + np.arange(2)], cols[:, :2])
            if z is not None:
                eu = eu / z[sc, None]
            if objective == "tradeoff":
                eu = eu + wo[sc] @ v["other"].T
                eu[:, YIELD] -= yield_cost
            eu_all[sc, k] = eu
        ids = np.where(scooter, np.where(inten >= 0, 2 * np.maximum(inten, 0) + act, 4 + act), 6 + act)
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
        rep = np.flatnonzero(kind == REPORT)
        if len(rep):
            wt[rep] = condition_on_reports(wt[rep], events.report_w[rep, k], events.report_t[rep, k], matrix)
        live = kind != PAD
        if live.all():
            m = wt @ state_u
            mw[:, k], mt[:, k], mo[:, k] = m[:, 0], m[:, 1], wo @ BIN_VALUES
        elif live.any():
            r = np.flatnonzero(live)
            m = wt[r] @ state_u
            mw[r, k], mt[r, k], mo[r, k] = m[:, 0], m[:, 1], wo[r] @ BIN_VALUES
    return TripBeliefs(mw, mt, mo, eu_all, wt, wo)
