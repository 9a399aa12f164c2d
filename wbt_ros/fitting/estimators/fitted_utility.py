"""The authors' utility construction as an option: U as a fitted, BDeu-smoothed chance node.

In the authors' ``CID_2TBN.py`` the utility of the scooter network is a data column
``U_1 = w_1`` that is then *fitted* like every other node (pgmpy ``BayesianEstimator``, BDeu,
equivalent sample size 20) as a CPD ``P(U | w[k])``, and pycid takes the expected value of that
node.  With ``N_v`` rows in bin ``v`` and ``a = ess / (6 * 6)`` pseudo-counts per cell::

    P(U = u | w = v) = (N_v [u == v] + a) / (N_v + 6 a)
    E[U | w = v]     = (N_v * v + a * sum_u u) / (N_v + 6 a)

so a sparsely observed bin's utility is pulled towards the middle of the scale: the lowest
bin is worth more than 0 and the highest less than 1.  This module evaluates the paper's
"knowing w[k-1]" policy statement under that utility (per-bin values instead of U = w) with
the engine's own compiled kernels; the engine's decision rule itself keeps U = w.
"""

from __future__ import annotations

import numpy as np

from ...engine import CompiledModel, prior
from ...engine.belief import condition_on_bin
from ...model.definition import ACTION_STATES, BIN_VALUES, N_BINS


def smoothed_utility(counts: np.ndarray, ess: float = 20.0, values: np.ndarray = BIN_VALUES) -> np.ndarray:
    """E[U | bin] of a BDeu-fitted utility node whose data are U = the bin's value."""
    counts = np.asarray(counts, dtype=float)
    a = ess / (N_BINS * N_BINS)
    return (counts * values + a * values.sum()) / (counts + N_BINS * a)


def utility_counts(ev, rows: str = "all") -> np.ndarray:
    """Bin counts of w[k] after scooter events: ``all`` (both rides) or ``ride0`` (event 1 only,
    the authors' one row per rider)."""
    mask = ev.scooter & (ev.prev >= 0) & (ev.w >= 0)
    if rows == "ride0":
        mask &= ev.event == 1
    return np.bincount(ev.w[mask], minlength=N_BINS).astype(float)


def policy_by_w_prev(model, utility: np.ndarray, variable: str = "w") -> dict:
    """Optimal action knowing w[k-1] when U = ``utility[bin of variable[k]]``; EU gaps per bin."""
    cm = CompiledModel.from_model(model)
    b = prior(cm)
    u_state = np.repeat(utility, N_BINS) if variable == "w" else np.tile(utility, N_BINS)
    gaps, actions = [], []
    for x in range(N_BINS):
        bx = condition_on_bin(b, "w", x)
        eu = np.array([bx.wt @ (cm.r_joint_marg[a] @ u_state) for a in range(2)])
        gaps.append(float(eu[1] - eu[0]))
        actions.append(ACTION_STATES[int(eu[1] >= eu[0])])
    return {"utility": [float(v) for v in utility], "eu_gap": gaps, "actions": actions}


def fitted_utility_facts(model, ev, ess: float = 20.0) -> dict:
    """The w[k-1] policy under U = w (the engine) and under the authors' fitted utility node
    (counted from both rides' scooter events, and from the ride-0 events the authors used)."""
    out = {"identity": policy_by_w_prev(model, BIN_VALUES.copy())}
    for rows in ("all", "ride0"):
        counts = utility_counts(ev, rows)
        out[rows] = {**policy_by_w_prev(model, smoothed_utility(counts, ess)), "counts": counts.astype(int).tolist()}
    return out
