"""Online value of information: what asking the rider now is worth to the open decision.

For a question whose answer ``o`` the rider would give before the scooter acts,
``VOI = sum_o P(o) max_a Q(a | b, o) - max_a Q(a | b)``: the expected gain of deciding after the
answer over deciding now, in the objective's utility units (w or t on [0, 1] per event, w + wO
minus C for ``tradeoff``; summed over the ``H`` events of the planning horizon).  ``Q`` is the
look-ahead value (:func:`wbt_ros.engine.lookahead.lookahead_utilities`), which for ``H = 1`` is
the one expected-utility core itself (:mod:`wbt_ros.engine.expected_utility`, called directly
there, one call per stated intention, its scalar fast path): no second EU here.
A self-report's VOI is never negative in exact arithmetic (a maximum of expectations is at most
the expectation of maxima); float rounding may leave about -1e-16, which is returned as is.  The
intention's is not pure information for a model whose intention depends on the previous *stated*
one (``ip``) and ``H > 1``: stating it also sets the later decisions' ``ip``, so asking can be
worth less than not asking (a negative value, exact all the same, never above any cost).

The questions (:data:`QUERY_KINDS`):

* ``intention``: the button, i[k] in {unyield, yield}, exact (P(i | w[k-1], ip) of the model);
  0 when the intention of the open decision is already stated;
* ``wellbeing``, ``trust``: a 1..7 self-report of w[k-1] or t[k-1], observed through the report
  likelihood (:class:`~wbt_ros.engine.report_likelihood.ReportLikelihood`: report bin j given true
  bin, 6 outcomes); ``sd_bins = 0`` makes it perfect observation of the bin;
* ``wellbeing_trust``: both ratings in one report (36 outcomes), as a ``RiderReport`` with both.

Answers are not anticipated beyond the open decision (later decisions keep the planning's
assumptions).  Every answer's posterior is one row of one stacked array (51 rows for all four
kinds; the answer likelihoods are cached per model, kinds, intention, context and report
likelihood), valued by one ``lookahead_utilities`` call, or at ``H = 1`` a few core calls.
``tests/test_query_value.py`` checks it against brute-force enumeration over every
outcome and joint state and against :func:`wbt_ros.engine.decision.value_of_information` (the
offline VOI of perfectly observed bins, ``H = 1``).

Public API::

    query_value(cm, belief, objective="wellbeing", yield_cost=0.0, intention=None,
                         plan=Planning(), context=0, report=ReportLikelihood(), kinds=QUERY_KINDS)
        -> QueryValue
    tracker_query_value(tracker, kinds=QUERY_KINDS) -> QueryValue   # the tracker's settings
    QueryValue.by_kind: dict[str, float]    # kind -> VOI (utility units), kinds asked only
    QueryValue.base_utility: float          # max_a Q(a) deciding now
    QueryValue.worth_asking(costs) -> list[tuple[str, float]]   # VOI > cost, best VOI - cost first
    parse_query_costs("intention=0.02,trust=0.05") -> {"intention": 0.02, "trust": 0.05}
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..model.definition import N_BINS, UNYIELD, YIELD
from .belief import Belief
from .expected_utility import expected_utilities
from .kernels import N_JOINT, CompiledModel
from .lookahead import Planning, lookahead_utilities
from .report_likelihood import ReportLikelihood

if TYPE_CHECKING:
    from .tracker import BeliefTracker

QUERY_KINDS = ("intention", "wellbeing", "trust", "wellbeing_trust")

_W_OF = np.arange(N_JOINT) // N_BINS  # w bin of each joint state (index w * 6 + t)
_T_OF = np.arange(N_JOINT) % N_BINS


@dataclass(frozen=True)
class QueryValue:
    """VOI per question kind (utility units of the objective, summed over the horizon)."""

    base_utility: float
    by_kind: dict[str, float] = field(default_factory=dict)

    def worth_asking(self, costs: Mapping[str, float]) -> list[tuple[str, float]]:
        """(kind, VOI) of the kinds with a cost whose VOI strictly exceeds it, the largest net
        value (VOI - cost) first (ties in :data:`QUERY_KINDS` order): the first is the one to ask."""
        hits = [(k, v) for k, v in self.by_kind.items() if k in costs and v > costs[k]]
        return sorted(hits, key=lambda kv: (-(kv[1] - costs[kv[0]]), QUERY_KINDS.index(kv[0])))


#: Largest cost of asking accepted by :func:`parse_query_costs` (utility units): above any VOI
#: (utility per event is at most 2, w + wO, over at most MAX_HORIZON = 6 events).
MAX_QUERY_COST = 12.0
#: Longest ``query_costs`` text accepted (characters): four ``kind=cost`` entries fit in 100.
MAX_QUERY_COSTS_TEXT = 200


def parse_query_costs(text: str) -> dict[str, float]:
    """``"intention=0.02,wellbeing_trust=0.05"`` -> ``{"intention": 0.02, ...}``: the cost of
    asking each kind (utility units, in [0, MAX_QUERY_COST]); empty -> ``{}`` (never ask).
    ValueError (one line) for an unknown or repeated kind, a bad number or an overlong text."""
    if not isinstance(text, str) or len(text) > MAX_QUERY_COSTS_TEXT:
        raise ValueError(f"must be a string of at most {MAX_QUERY_COSTS_TEXT} characters")
    costs: dict[str, float] = {}
    for entry in (e.strip() for e in text.split(",") if e.strip()):
        kind, sep, number = (x.strip() for x in entry.partition("="))
        if not sep or kind not in QUERY_KINDS:
            raise ValueError(f"entry {entry[:40]!r} is not kind=cost with kind one of {', '.join(QUERY_KINDS)}")
        if kind in costs:
            raise ValueError(f"kind {kind} is given twice")
        try:
            cost = float(number)
        except ValueError:
            raise ValueError(f"cost of {kind} {number[:20]!r} is not a number") from None
        if not 0.0 <= cost <= MAX_QUERY_COST:  # NaN fails too
            raise ValueError(f"cost of {kind} must be in [0, {MAX_QUERY_COST:g}], got {number[:20]}")
        costs[kind] = cost
    return costs


def report_likelihoods(report: ReportLikelihood, kind: str) -> np.ndarray:
    """(outcomes, 36) P(answer | joint state (w, t)) of a self-report ``kind``; columns sum to 1."""
    m = report.matrix()  # M[j, b] = P(report bin j | true bin b)
    if kind == "wellbeing":
        return m[:, _W_OF]
    if kind == "trust":
        return m[:, _T_OF]
    if kind == "wellbeing_trust":
        return (m[:, None, _W_OF] * m[None, :, _T_OF]).reshape(N_BINS * N_BINS, N_JOINT)
    raise ValueError(f"query kind must be one of {', '.join(QUERY_KINDS)}, got {kind!r}")


@dataclass(frozen=True)
class _AnswerTable:
    """Every answer of the kinds asked, stacked: ``likelihood`` (1 + m, 36) P(answer | state)
    (row 0 the "no question" row, all ones), ``stated`` (1 + m,) the intention stated after it
    (-1 = none), ``bounds`` each kind's rows [lo, hi)."""

    likelihood: np.ndarray
    stated: np.ndarray
    bounds: tuple[tuple[str, int, int], ...]
    #: Contiguous rows sharing a stated intention (None = not stated): one core call each at H = 1.
    runs: tuple[tuple[int | None, slice], ...]


def _runs(stated: np.ndarray) -> tuple[tuple[int | None, slice], ...]:
    cuts = [0] + [r for r in range(1, len(stated)) if stated[r] != stated[r - 1]]
    ends = cuts[1:] + [len(stated)]
    return tuple((None if stated[a] < 0 else int(stated[a]), slice(a, b)) for a, b in zip(cuts, ends))


_TABLES: dict[tuple, tuple[CompiledModel, _AnswerTable]] = {}
_TABLES_SIZE = 64


def _answer_table(
    cm: CompiledModel, kinds: tuple[str, ...], intention: int | None, context: int, report: ReportLikelihood
) -> _AnswerTable:
    """The :class:`_AnswerTable` of (model, kinds, stated intention, ``ip`` context, report
    likelihood), cached: the node asks the same question set at every open decision."""
    key = (id(cm), kinds, intention, context, report.sd_bins)
    hit = _TABLES.get(key)
    if hit is not None and hit[0] is cm:
        return hit[1]
    now = -1 if intention is None else intention
    liks, stated, bounds, lo = [np.ones((1, N_JOINT))], [np.array([now])], [], 1
    for kind in sorted(kinds, key=lambda k: k == "intention"):  # intention last: 3 runs, not 4
        if kind == "intention":
            if intention is not None:  # already stated: nothing to learn, VOI exactly 0
                bounds.append((kind, lo, lo))
                continue
            lik, after = cm.intention_by_context[context, [UNYIELD, YIELD]], np.array([UNYIELD, YIELD])
        else:
            lik = report_likelihoods(report, kind)
            after = np.full(lik.shape[0], now)
        liks.append(lik)
        stated.append(after)
        bounds.append((kind, lo, lo + lik.shape[0]))
        lo += lik.shape[0]
    after_all = np.concatenate(stated).astype(np.int64)
    table = _AnswerTable(np.concatenate(liks), after_all, tuple(bounds), _runs(after_all))
    table.likelihood.setflags(write=False)
    table.stated.setflags(write=False)
    if len(_TABLES) >= _TABLES_SIZE:
        _TABLES.pop(next(iter(_TABLES)))
    _TABLES[key] = (cm, table)
    return table


#: The defaults of :func:`query_value` (frozen dataclasses, so sharing one instance is safe).
DEFAULT_PLAN = Planning()
DEFAULT_REPORT = ReportLikelihood()


def query_value(
    cm: CompiledModel,
    belief: Belief,
    objective: str = "wellbeing",
    yield_cost: float = 0.0,
    intention: int | None = None,
    plan: Planning = DEFAULT_PLAN,
    context: int = 0,
    report: ReportLikelihood = DEFAULT_REPORT,
    kinds: Sequence[str] = QUERY_KINDS,
) -> QueryValue:
    """Exact VOI of each question in ``kinds`` for the open decision from ``belief``.

    ``belief`` is over the state before the decision (w[k-1], t[k-1], wO[k-1]); when
    ``intention`` (0/1) is stated it must already be conditioned on it, as the tracker does.
    ``context``: the previous stated intention's ``ip`` state (0 = none).  ``objective``,
    ``yield_cost`` and ``plan`` are the recommendation's; ``report`` the tracker's likelihood.
    """
    bad = [k for k in kinds if k not in QUERY_KINDS]
    if bad:
        raise ValueError(f"query kind must be one of {', '.join(QUERY_KINDS)}, got {bad[0]!r}")
    table = _answer_table(cm, tuple(kinds), intention, context, report)
    wt = np.asarray(belief.wt, dtype=float)
    joint = table.likelihood * wt  # P(answer, state); row 0 the belief itself
    p = joint.sum(axis=1)
    possible = p > 0.0
    if possible.all():
        rows = joint / p[:, None]
    else:  # an impossible answer: any valid row, weighted 0
        rows = np.where(possible[:, None], joint / np.where(possible, p, 1.0)[:, None], wt[None, :])
    wo = np.asarray(belief.wo, dtype=float)
    if plan.horizon == 1:  # the look-ahead's H = 1 is the core itself: one call per stated intention
        q = np.empty((rows.shape[0], 2))
        for stated, run in table.runs:
            q[run] = expected_utilities(
                cm, rows[run], wo[None, :], objective, yield_cost, stated, None, context or None
            )
    else:
        wo_rows = np.broadcast_to(wo, (rows.shape[0], N_BINS))
        q = lookahead_utilities(cm, rows, wo_rows, objective, yield_cost, table.stated, plan, context)
    best = np.where(possible, q.max(axis=1), 0.0)
    base = float(best[0])
    span = {k: (lo, hi) for k, lo, hi in table.bounds}
    out = {k: float(p[lo:hi] @ best[lo:hi] - base) if hi > lo else 0.0 for k in kinds for lo, hi in (span[k],)}
    return QueryValue(base, out)


def tracker_query_value(tracker: BeliefTracker, kinds: Sequence[str] = QUERY_KINDS) -> QueryValue:
    """:func:`query_value` of the tracker's open (or next) decision, with its objective,
    yield cost, planning, report likelihood, stated intention and previous-intention context."""
    return query_value(
        tracker.compiled,
        tracker.belief,
        tracker.objective,
        tracker.yield_cost,
        tracker.intention,
        tracker.planning,
        tracker.context,
        tracker.report_likelihood,
        kinds,
    )


__all__ = [
    "MAX_QUERY_COST",
    "QUERY_KINDS",
    "QueryValue",
    "parse_query_costs",
    "query_value",
    "report_likelihoods",
    "tracker_query_value",
]
