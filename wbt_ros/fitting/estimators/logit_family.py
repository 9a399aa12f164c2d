"""The ``logit`` CPD family: a multinomial logistic regression on one-hot parents, as a full table.

Why: the logistic-regression baseline (:mod:`wbt_ros.fitting.baselines.logistic`) predicts w and
t one step ahead with a softmax additive in one-hot ``w[k-1]``, ``t[k-1]`` and the event's
condition; no ordinal or sticky family has that shape.  This family is exactly that
parametrisation on a CPD's parents: ``P(X = j | u) = softmax_j(b_j + sum_p beta_{p, j, u_p})``
with every parent entering as the indicators of all its states (as the baseline codes its
inputs) and, when a CPD uses both binary parents of a scooter event (``aR[k]`` and ``al[k]``),
those two entering together as the four-state condition (the baseline's condition codes
action and alignment jointly).  Penalty ``0.5 * lam * |beta|^2`` on the coefficients,
intercepts free: scikit-learn's ``LogisticRegression(C = 1 / lam)`` objective, solved by the
baseline's batched Newton solver (:func:`~wbt_ros.fitting.estimators.logistic_solver.fit_logistic_folds`,
pinned to scikit-learn by ``tests/test_evaluate.py``).

The fit is then evaluated on every parent configuration: a table ``(card, n_configs)`` with
columns that sum to one -- exactly what the engine compiles, so the filter's prediction *is* the
logistic probability (``tests/test_logit_family.py``).
"""

from __future__ import annotations

import numpy as np

from ...model.definition import card
from .families import POOLED_LOGIT
from .logistic_solver import class_probs, fit_logistic_folds, with_intercept
from .parametric import configurations

#: Pseudo-count per class added to a fit's counts, spread evenly over the parent configurations.
#: Why: the intercepts are not penalised, so a class a training fold never saw would push its
#: intercept to minus infinity and the fit (and its held-out score) would depend on where the solver
#: stops; 0.1 of an observation per class keeps the optimum finite (the role of the ordinal
#: families' ``SMALL_PENALTY``) and moves a fit on the study's 400-800 rows by well under 1e-3.
LOGIT_PSEUDO = 0.1

#: Binary parents that enter jointly as the scooter event's condition when a CPD uses both.
CONDITION_PAIR = ("aR[k]", "al[k]")


def logit_design(parents: tuple[str, ...]) -> np.ndarray:
    """One-hot design ``(n_configs, n_features)`` of the configurations of ``parents`` (last fastest)."""
    conf = configurations(parents)
    blocks = []
    joint = all(p in parents for p in CONDITION_PAIR)
    for n, p in enumerate(parents):
        if joint and p in CONDITION_PAIR:
            continue
        blocks.append(np.eye(card(p))[conf[:, n]])
    if joint:
        a, b = (parents.index(p) for p in CONDITION_PAIR)
        blocks.append(np.eye(4)[conf[:, a] * 2 + conf[:, b]])
    return np.hstack(blocks) if blocks else np.zeros((len(conf), 0))


def fit_logit(
    counts: np.ndarray, parents: tuple[str, ...], lam: float, warm: np.ndarray | None = None, tol: float = 1e-10
) -> np.ndarray:
    """Penalised ML of every fold: ``counts`` (F, K, U) (plus :data:`LOGIT_PSEUDO`) -> coefficients
    (F, n_features + 1, K')."""
    x = logit_design(parents)
    by_row = np.ascontiguousarray(np.swapaxes(counts, 1, 2)) + LOGIT_PSEUDO / len(x)  # (F, U, K): the solver's layout
    return fit_folds(x, by_row, lam, warm, tol)


#: Most chord steps of a batched fit (:func:`fit_folds`); a fold not finished by then gets Newton.
MAX_CHORD_STEPS = 40


def fit_folds(x: np.ndarray, by_row: np.ndarray, lam: float, warm: np.ndarray | None, tol: float) -> np.ndarray:
    """Every fold's fit of counts ``by_row`` (F, U, K) on design ``x``: from the fit on all folds'
    counts pooled, by chord steps with that fit's Hessian until each fold converges (Newton for
    any that does not), see :func:`~.logistic_solver.fit_logistic_folds` ``chord_converge``.

    ``warm``: per-fold optima at a neighbouring penalty (their mean starts the pooled fit).  Why
    the pooled fit at *this* penalty rather than ``warm`` itself: the chord steps need one common
    start whose Hessian stands for every fold's; the per-fold Newton iterations that ``warm`` would
    still need were most of a logit candidate's cost."""
    if len(by_row) == 1:
        return fit_logistic_folds(x, by_row, c=1.0 / lam, theta=warm, tol=tol)
    mean = by_row.mean(axis=0, keepdims=True)
    start = None if warm is None else warm.mean(axis=0, keepdims=True)
    pooled = fit_logistic_folds(x, mean, c=1.0 / lam, theta=start, tol=tol)
    return fit_logistic_folds(
        x,
        by_row,
        c=1.0 / lam,
        theta=np.repeat(pooled, len(by_row), 0),
        tol=tol,
        chord_counts=mean,
        chord_steps=MAX_CHORD_STEPS,
        chord_converge=True,
    )


def logit_tables(theta: np.ndarray, parents: tuple[str, ...], k: int) -> np.ndarray:
    """Tables (F, K, U) of fitted coefficients ``theta`` (F, n_features + 1, K')."""
    xd = with_intercept(logit_design(parents))
    if k == 2:
        return np.stack([class_probs(xd, th, k).T for th in theta])
    z = np.einsum("ud,fdk->fuk", xd, theta)
    z -= z.max(axis=2, keepdims=True)
    e = np.exp(z)
    return np.ascontiguousarray(np.swapaxes(e / e.sum(axis=2, keepdims=True), 1, 2))


def unpack_logit(theta: np.ndarray, parents: tuple[str, ...]) -> dict:
    """Named coefficients of one fit, for the model file's family record."""
    names = []
    joint = all(p in parents for p in CONDITION_PAIR)
    for p in parents:
        if not (joint and p in CONDITION_PAIR):
            names += [f"{p}={s}" for s in range(card(p))]
    if joint:
        names += [f"(aR[k], al[k])=({a}, {b})" for a in range(2) for b in range(2)]
    return {"features": names + ["intercept"], "coefficients": np.asarray(theta).tolist()}


#: ``logit_pooled``: one logistic regression of a variable on the transitions of *both* networks,
#: with the event's condition (scooter action x alignment, or robot action: six states) one-hot
#: beside one-hot ``w[k-1]`` and ``t[k-1]`` -- exactly the logistic baseline's one-step model, which
#: pools scooter and robot events.  Each network's CPD is that fit on its own configurations, so
#: the scores stay per CPD (a CPD's estimator may learn from any training rows).  Parents per
#: section, in the wide spec's order (``definition.WIDE_SPECS``).
POOLED_PARENTS = POOLED_LOGIT
#: Condition states: scooter (aR, al) -> aR * 2 + al (0..3), robot aO -> 4 + aO.
N_POOLED_CONDITIONS = 6


def pooled_design(variable: str) -> tuple[np.ndarray, int]:
    """Design rows of the scooter configurations then the robot ones, and the number of scooter rows."""
    blocks = []
    for section, parents in POOLED_PARENTS[variable].items():
        conf = configurations(parents)
        col = {p: conf[:, n] for n, p in enumerate(parents)}
        cond = col["aR[k]"] * 2 + col["al[k]"] if section == "r_dbn" else 4 + col["aO[k]"]
        blocks.append(
            np.hstack([np.eye(6)[col["w[k-1]"]], np.eye(6)[col["t[k-1]"]], np.eye(N_POOLED_CONDITIONS)[cond]])
        )
    return np.vstack(blocks), len(blocks[0])


def fit_pooled(
    counts_r: np.ndarray, counts_o: np.ndarray, variable: str, lam: float, warm=None, tol: float = 1e-10
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fit on both networks' counts (F, K, U_r) and (F, K, U_o): ``(tables_r, tables_o, theta)``."""
    x, n_r = pooled_design(variable)
    by_row = np.ascontiguousarray(np.swapaxes(np.concatenate([counts_r, counts_o], axis=2), 1, 2)) + LOGIT_PSEUDO / len(
        x
    )
    theta = fit_folds(x, by_row, lam, warm, tol)
    z = np.einsum("ud,fdk->fuk", with_intercept(x), theta)
    z -= z.max(axis=2, keepdims=True)
    e = np.exp(z)
    p = np.swapaxes(e / e.sum(axis=2, keepdims=True), 1, 2)  # (F, K, U_r + U_o)
    return np.ascontiguousarray(p[:, :, :n_r]), np.ascontiguousarray(p[:, :, n_r:]), theta


def unpack_pooled(theta: np.ndarray) -> dict:
    """Named coefficients of one pooled fit (both networks' CPDs record the same)."""
    names = [f"w[k-1]={s}" for s in range(6)] + [f"t[k-1]={s}" for s in range(6)]
    names += [f"scooter (aR, al)=({a}, {b})" for a in range(2) for b in range(2)] + ["robot aO=0", "robot aO=1"]
    return {"features": names + ["intercept"], "coefficients": np.asarray(theta).tolist()}
