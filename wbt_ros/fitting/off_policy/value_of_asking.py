"""The realised value of having asked for the intention, at the study's decisions where it was stated.

At every logged scooter decision with a stated intention ``i``, the node holds two beliefs over
(w[k-1], t[k-1], wO[k-1]) on the logged past: ``b`` before the intention is conditioned on (what
it would hold had the rider not said it; the intention then marginalised through P(i | w[k-1]))
and ``b_i`` after.  From each the CIM recommends ``a_U = argmax EU(a | b)`` (uninformed) and
``a_I = argmax EU(a | b_i, i)`` (informed).  Per decision:

* **changed**: ``a_I != a_U`` -- knowing the intention changed the recommendation;
* **realised value**: ``EU(a_I | b_i, i) - EU(a_U | b_i, i)`` >= 0, both under the informed
  belief: the utility (the objective's units, [0, 1] for w or t) the informed decision expects
  over the uninformed one once the answer is known; zero where the recommendation did not change;
* **expected value**: the value of information of the intention from ``b`` (the engine's online
  one, :func:`wbt_ros.engine.query_value.query_value`, myopic as the CIM), what the model expected asking to be
  worth *before* the answer; its mean over decisions equals that of the realised value when the
  model's P(i | w[k-1]) is right about these riders.

Means over the stated decisions with 2.5-97.5 percentile intervals of a bootstrap over riders.
What this cannot show: the study never prompted -- it asked every rider before every decision --
so the values are the model's, on the model's beliefs, not measured gains of riders who were
asked against riders who were not; and whether a rider answers a prompt, or answers it
differently from an unprompted statement, is not in the data.  The model given is used as it
is (in-sample for the shipped models, fitted on these riders).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...engine import batch
from ...engine.belief import Belief
from ...engine.kernels import CompiledModel
from ...engine.query_value import query_value
from ...model.model_file import WBTModel
from .decisions import Decisions, decisions_of, model_contexts
from .outcome import node_beliefs_before

if TYPE_CHECKING:  # annotations only
    import pandas as pd

#: Statistics of :func:`summarise`, each a mean over stated decisions (``changed_value``: over the
#: decisions where the recommendation changed).
STATISTICS = ("changed", "realised_value", "expected_value", "changed_value")
BOOTSTRAP = 2000
KINDS = ("intention",)


def per_decision(cm: CompiledModel, dec: Decisions, logged, objective: str, yield_cost: float) -> dict[str, np.ndarray]:
    """Rows of the decisions with a stated intention: ``trip``, the two recommendations, ``changed``,
    ``realised_value`` and ``expected_value`` (utility units; see the module doc)."""
    kind, action, intention = logged
    before_wt, wo = node_beliefs_before(cm, kind, action, intention, dec)
    rows = np.flatnonzero(dec.intention >= 0)
    ctx = model_contexts(cm, dec)[rows]
    stated = dec.intention[rows]
    vectors = batch.utility_vectors(cm, objective)
    b, b_wo = before_wt[rows], wo[rows]
    informed_wt = batch.condition_on_intention(cm, b, stated, ctx)
    eu_informed = batch.expected_utilities(cm, informed_wt, b_wo, objective, yield_cost, stated, vectors, ctx)
    eu_uninformed = batch.expected_utilities(cm, b, b_wo, objective, yield_cost, None, vectors, ctx)
    a_informed, a_uninformed = batch.best_actions(eu_informed), batch.best_actions(eu_uninformed)
    n = np.arange(len(rows))
    expected = np.array(
        [
            query_value(
                cm, Belief(b[j], b_wo[j]), objective, yield_cost, None, context=int(ctx[j]), kinds=KINDS
            ).by_kind["intention"]
            for j in n
        ]
    )
    return {
        "trip": dec.trip[rows],
        "informed": a_informed,
        "uninformed": a_uninformed,
        "changed": (a_informed != a_uninformed).astype(float),
        "realised_value": eu_informed[n, a_informed] - eu_informed[n, a_uninformed],
        "expected_value": expected,
    }


def _ratio(trip, num, den, n_trips: int, boot_counts: np.ndarray) -> dict[str, float]:
    """sum(num) / sum(den) and its percentile interval over resampled riders."""
    num_t = np.bincount(trip, weights=num, minlength=n_trips)
    den_t = np.bincount(trip, weights=den, minlength=n_trips)
    est = float(num_t.sum() / den_t.sum()) if den_t.sum() > 0 else float("nan")
    bn, bd = boot_counts @ num_t, boot_counts @ den_t
    vals = bn[bd > 0] / bd[bd > 0]
    lo, hi = np.percentile(vals, [2.5, 97.5]) if len(vals) else (np.nan, np.nan)
    return {"mean": est, "ci_low": float(lo), "ci_high": float(hi)}


def summarise(rows: dict[str, np.ndarray], n_trips: int, bootstrap: int = BOOTSTRAP, seed: int = 0) -> dict:
    """Means of :data:`STATISTICS` over the stated decisions, with rider-bootstrap intervals."""
    boot = np.random.default_rng([seed, 32]).integers(0, n_trips, size=(bootstrap, n_trips))
    counts = np.stack([np.bincount(r, minlength=n_trips) for r in boot])
    trip, ones, changed = rows["trip"], np.ones(len(rows["trip"])), rows["changed"]
    out: dict = {
        "decisions": int(len(trip)),
        "changed_count": int(changed.sum()),
        "informed_yield_share": float(np.mean(rows["informed"] == 1)) if len(trip) else float("nan"),
        "uninformed_yield_share": float(np.mean(rows["uninformed"] == 1)) if len(trip) else float("nan"),
    }
    for name in STATISTICS[:3]:
        out[name] = _ratio(trip, rows[name], ones, n_trips, counts)
    out["changed_value"] = _ratio(trip, rows["realised_value"], changed, n_trips, counts)
    return out


def value_of_asking(
    df: pd.DataFrame,
    model: WBTModel,
    objectives: tuple[tuple[str, float], ...],
    bootstrap: int = BOOTSTRAP,
    seed: int = 0,
) -> dict:
    """Per (objective, C): :func:`summarise` on the study's stated decisions; JSON-ready."""
    dec, logged = decisions_of(df)
    if not (dec.intention >= 0).any():
        raise ValueError("value of asking: the log has no scooter decision with a stated intention")
    cm = CompiledModel.from_model(model)
    results = []
    for objective, cost in objectives:
        s = summarise(per_decision(cm, dec, logged, objective, cost), dec.n_trips, bootstrap, seed)
        results.append({"objective": objective, "yield_cost": float(cost), **s})
    meta = {
        "riders": int(dec.n_trips),
        "decisions": int(len(dec.trip)),
        "stated_decisions": int((dec.intention >= 0).sum()),
        "bootstrap": bootstrap,
        "seed": seed,
        "units": "utility of the objective (w or t on [0, 1]; w + wO - C per yield for tradeoff)",
    }
    return {"meta": meta, "results": results}
