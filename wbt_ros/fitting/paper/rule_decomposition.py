"""Where the paper's "unyield when w[k-1] <= 0.18" rule comes from: a four-row decomposition.

The paper's policy under ``U = w`` unyields for a rider known to be in the lowest well-being bin;
the shipped model yields there.  Two things differ between the authors' construction and ours,
and this module separates them by swapping one at a time (every number computed here):

* **their transitions**: the authors fit their two-slice scooter network on *one row per rider*
  (the first scooter event, "ride 0"), every CPD with pgmpy's BDeu prior (equivalent sample size
  20): the roots ``P(t[k-1]), P(w[k-1] | t[k-1])`` of those rows, ``P(i | w[k-1])``, a *fitted*
  (hence leaky) alignment ``P(al | i, aR)`` instead of the deterministic ``al = (aR == i)``,
  ``P(t | t[k-1], aR, al)`` and ``P(w | w[k-1], al, t)``.  We fit all rows (both rides) with
  the deterministic alignment;
* **their utility**: ``U`` is a data column ``U = w`` fitted as a chance node ``P(U | w)`` with the
  same prior (:mod:`..estimators.fitted_utility`), so a sparse bin's utility is pulled to the middle; ours
  is ``U = w``.

Rows, each the EU gap ``EU(yield) - EU(unyield)`` knowing ``w[k-1]`` (negative = unyield):
(1) their construction (their transitions, their utility); (2) their transitions with ``U = w``;
(3) the shipped model with only its ``w[k] | w[k-1], al, t[k]`` table replaced by theirs,
``U = w``; (4) the shipped model with their utility.  With (1)-(3) negative in the lowest bin and
(4) not, the rule comes mainly from their well-being transition table (fitted on a handful of riders
in that bin); their utility node is not needed for it but still moves the lowest bin's gap
(row 1 minus row 2; the report prints it).  Rebuilt from the paper's description
and the published construction; no code of theirs is used.
"""

from __future__ import annotations

import numpy as np

from ...model.definition import ACTION_STATES, BIN_VALUES, N_BINS
from ...model.model_file import WBTModel
from ..estimators.fitted_utility import policy_by_w_prev, smoothed_utility, utility_counts

#: pgmpy's BDeu equivalent sample size of the authors' fit.
AUTHORS_ESS = 20.0


def _fit(values: list[np.ndarray], cards: tuple[int, ...], ess: float) -> np.ndarray:
    """BDeu posterior mean of ``values[0] | values[1:]`` from the rows where all are measured:
    pseudo-count ``ess / (card * parent configurations)`` per cell; shape ``(card, *parent cards)``."""
    ok = np.ones(len(values[0]), dtype=bool)
    for v in values:
        ok &= v >= 0
    counts = np.zeros(cards)
    np.add.at(counts, tuple(v[ok] for v in values), 1.0)
    counts += ess / np.prod(cards)
    return counts / counts.sum(axis=0, keepdims=True)


def authors_rows(ev) -> dict[str, np.ndarray]:
    """The authors' one row per rider: each rider's first scooter event that has a previous event."""
    mask = ev.scooter & (ev.prev >= 0) & (ev.event == 1)
    return {
        "w_prev": ev.w_prev[mask],
        "t_prev": ev.t_prev[mask],
        "i": ev.intention[mask],
        "a": ev.action[mask],
        "al": ev.alignment[mask],
        "t": ev.t[mask],
        "w": ev.w[mask],
    }


def authors_transitions(ev, ess: float = AUTHORS_ESS) -> dict[str, np.ndarray]:
    """Their scooter network's CPDs (see the module doc), tensors ``(card, *parents)``."""
    r = authors_rows(ev)
    n = N_BINS
    return {
        "t[k-1]": _fit([r["t_prev"]], (n,), ess),
        "w[k-1]": _fit([r["w_prev"], r["t_prev"]], (n, n), ess),
        "i[k]": _fit([r["i"], r["w_prev"]], (2, n), ess),
        "al[k]": _fit([r["al"], r["i"], r["a"]], (2, 2, 2), ess),
        "t[k]": _fit([r["t"], r["t_prev"], r["a"], r["al"]], (n, n, 2, 2), ess),
        "w[k]": _fit([r["w"], r["w_prev"], r["al"], r["t"]], (n, n, 2, n), ess),
        "rows": np.array(int(len(r["w"]))),
        "rows_lowest_bin": np.array(int(np.sum(r["w_prev"] == 0))),
    }


def authors_gaps(tables: dict[str, np.ndarray], utility: np.ndarray) -> list[float]:
    """EU(yield) - EU(unyield) knowing w[k-1] = each bin, in their network (leaky alignment):
    ``sum_t P(t | w) sum_i P(i | w) sum_al P(al | i, a) sum_t' P(t' | t, a, al) sum_w' P(w' | w, al, t') U(w')``."""
    p_t0, p_w0, p_i, p_al, p_t, p_w = (tables[k] for k in ("t[k-1]", "w[k-1]", "i[k]", "al[k]", "t[k]", "w[k]"))
    out = []
    for v in range(N_BINS):
        post_t = p_w0[v] * p_t0
        post_t = post_t / post_t.sum()
        eu = np.zeros(2)
        for a in (0, 1):
            # E[U | w = v, al, t'] then over t' | t, a, al, then over t, i, al
            u_al_t = np.einsum("wlq,w->lq", p_w[:, v], utility)  # (al, t')
            u_t_al = np.einsum("qtl,lq->tl", p_t[:, :, a, :], u_al_t)  # (t, al)
            eu[a] = np.einsum("t,i,li,tl->", post_t, p_i[:, v], p_al[:, :, a], u_t_al)
        out.append(float(eu[1] - eu[0]))
    return out


def with_w_table(model: WBTModel, w_table: np.ndarray) -> WBTModel:
    """``model`` with its scooter-event well-being CPD replaced (everything else unchanged)."""
    cpds = {s: dict(v) for s, v in model.cpds.items()}
    cpds["r_dbn"]["w[k]"] = w_table
    return WBTModel(cpds=cpds, metadata={"origin": "paper_rule decomposition (not a shipped model)"})


def decomposition(model: WBTModel, ev, ess: float = AUTHORS_ESS) -> dict:
    """The four rows (and the shipped model's own, U = w) of the EU gap knowing w[k-1]; JSON-ready."""
    theirs = authors_transitions(ev, ess)
    u_theirs = smoothed_utility(utility_counts(ev, "ride0"), ess)
    identity = BIN_VALUES.copy()

    def row(name, gaps):
        return {
            "row": name,
            "eu_gap": [float(g) for g in gaps],
            "actions": [ACTION_STATES[int(g >= 0)] for g in gaps],
        }

    rows = [
        row("their construction: their transitions, their fitted utility", authors_gaps(theirs, u_theirs)),
        row("their transitions, U = w", authors_gaps(theirs, identity)),
        row(
            "the shipped model with their w[k] table, U = w",
            policy_by_w_prev(with_w_table(model, theirs["w[k]"]), identity)["eu_gap"],
        ),
        row("the shipped transitions, their fitted utility", policy_by_w_prev(model, u_theirs)["eu_gap"]),
        row("the shipped model, U = w", policy_by_w_prev(model, identity)["eu_gap"]),
    ]
    return {
        "rows": rows,
        "their_utility": [float(u) for u in u_theirs],
        "authors_rows": int(theirs["rows"]),
        "authors_rows_lowest_bin": int(theirs["rows_lowest_bin"]),
        "ess": ess,
    }
