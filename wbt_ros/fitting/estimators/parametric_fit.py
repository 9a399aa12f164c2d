"""The solver of the parametric CPD families: penalised ML of every fold at once.

Why a file of its own: the model (:class:`.parametric.Parametric`) says what the objective, its
gradient and its information are; this says how to walk to the optimum -- Fisher scoring while a
fold is far, Newton steps on the exact Hessian once it is close, a backtracking line search that
also lengthens Fisher steps along a valley, and when each fold stops.  ``model`` is a
:class:`.parametric.Parametric` (its ``initial``, ``_objective``, ``forward``, ``scoring_terms``).
"""

from __future__ import annotations

import numpy as np

#: Largest multiple of a Fisher step the line search tries (:func:`_line_search`).
MAX_EXPANSION = 64.0
#: A fold's fit turns from Fisher scoring to Newton once its Fisher decrement is below this
#: fraction of its objective (:func:`fit_folds`).  Why 1e-3: from there Fisher scoring (the
#: solver before) and Newton reach the same local optimum on the study's fits and on the
#: synthetic ones of ``tests/test_families.py``, where Newton from the start did not.
NEWTON_SWITCH = 1e-3


def fit_folds(
    model, counts: np.ndarray, phi: np.ndarray | None = None, tol: float = 1e-10, max_iter: int = 100
) -> np.ndarray:
    """Penalised ML for every fold: ``counts`` (F, K, U) -> ``phi`` (F, n_params).

    Fisher scoring first, then, once a fold's Fisher decrement is below :data:`NEWTON_SWITCH`
    of its objective, damped Newton steps on the exact Hessian (``scoring_terms`` ``exact``)
    where it is positive definite (Fisher's where it is not: the sticky families' mixture is
    not convex), with a backtracking line search.  Why
    not Fisher scoring throughout: it converges only linearly, and on the study's sticky CPDs
    (counts far from the model's expectation in sparse configurations) it hit the 100-step
    cap; Newton converges quadratically near the optimum, in a few steps.  Why Fisher first:
    the objective can have several local optima, and Newton's long first steps from the start
    can land in another basin than the one Fisher scoring (the fit's solver before) reaches
    (``tests/test_families.py``).  A fold stops when its decrement (the quadratic model's
    promised decrease, ``0.5 g^T H^-1 g``) is below ``tol`` relative to the objective, or when
    its line search finds no lower point; only the folds still moving are computed.  (Not on a
    small decrease of the objective, as the Fisher scoring did: a heavily damped step decreases
    it little far from the optimum.)
    """
    phi = model.initial(counts) if phi is None else phi.copy()
    value, state = model._objective(phi, counts)  # state: forward() at phi, kept per fold
    active = np.arange(len(phi))
    n_u = counts.sum(axis=1)  # (F, U)
    newton = np.zeros(len(phi), dtype=bool)  # per fold: past the Fisher phase
    for _ in range(max_iter):
        cur, c_act = phi[active], counts[active]
        cur_state = tuple(a[active] for a in state)
        grad, info, exact = _newton_system(model, cur, c_act, n_u[active], cur_state, newton[active])
        step = np.linalg.solve(info, grad[..., None])[..., 0]
        old_value = value[active]
        size = np.maximum(1.0, np.abs(old_value))
        decrement = 0.5 * np.sum(grad * step, axis=1)
        # a decrement below tol: the full step lands within rounding of a stationary point
        done = decrement <= tol * size
        newton[active] |= decrement <= NEWTON_SWITCH * size
        new_phi, new_value = cur - step, old_value.copy()
        expand = newton[active] & ~exact  # a Fisher step past the Fisher phase: a valley
        t = _line_search(model, cur, step, c_act, old_value, ~done, expand, new_phi, new_value, state, active)
        phi[active], value[active] = new_phi, new_value
        # a fold whose line search found no lower point has stalled (rounding): it stops too
        active = active[~done & (t >= 1e-8)]
        if not len(active):
            break
    return phi


def _line_search(model, cur, step, counts, old_value, pending, expand, new_phi, new_value, state, active):
    """Backtracking from the full step until the objective does not rise; where ``expand`` (a
    Fisher step, taken where the exact Hessian is not positive definite) and the full step
    was accepted, doubling it while the objective keeps falling.  Why: there the objective
    curves down along a valley (a stay probability heading to zero), and Fisher's full steps
    crawl along it by a constant amount each.  ``new_phi``, ``new_value`` and the kept forward
    ``state`` (rows ``active``) are updated in place; returns the step lengths."""
    t = np.ones(len(cur))
    pending = pending.copy()
    while pending.any():
        idx = np.flatnonzero(pending)
        trial = cur[idx] - t[idx, None] * step[idx]
        trial_value, trial_state = model._objective(trial, counts[idx])
        accept = (trial_value <= old_value[idx]) | (t[idx] < 1e-8)
        new_phi[idx[accept]], new_value[idx[accept]] = trial[accept], trial_value[accept]
        for full, part in zip(state, trial_state):
            full[active[idx[accept]]] = part[accept]
        pending[idx[accept]] = False
        t[idx[~accept]] *= 0.5
    growing = expand & (t == 1.0) & (new_value < old_value)
    while growing.any() and t.max() < MAX_EXPANSION:
        idx = np.flatnonzero(growing)
        t[idx] *= 2.0
        trial = cur[idx] - t[idx, None] * step[idx]
        trial_value, trial_state = model._objective(trial, counts[idx])
        accept = trial_value < new_value[idx]
        new_phi[idx[accept]], new_value[idx[accept]] = trial[accept], trial_value[accept]
        for full, part in zip(state, trial_state):
            full[active[idx[accept]]] = part[accept]
        growing[idx[~accept]] = False
    return t


def _newton_system(model, phi: np.ndarray, counts: np.ndarray, n_u: np.ndarray, state, newton: np.ndarray):
    """Gradient, the matrix of the step and which folds got the exact Hessian: those past the
    Fisher phase (``newton``) where it is safely positive definite; Fisher's elsewhere."""
    grad, info = model.scoring_terms(phi, counts, n_u, state, exact=newton)
    exact = newton.copy()
    if not exact.any():
        return grad, info, exact
    exact[exact] = _positive_definite(info[exact])
    bad = np.flatnonzero(newton & ~exact)  # past the Fisher phase, but not positive definite
    if len(bad):
        info[bad] = model.scoring_terms(phi[bad], counts[bad], n_u[bad], tuple(a[bad] for a in state))[1]
    return grad, info, exact


def _positive_definite(info: np.ndarray) -> np.ndarray:
    """(F,) whether each matrix is safely positive definite: one batched Cholesky when all are
    (the usual case near the optimum), the eigenvalues when one is not."""
    try:
        np.linalg.cholesky(info)
    except np.linalg.LinAlgError:
        eig = np.linalg.eigvalsh(info)
        return eig[:, 0] > 1e-10 * np.abs(eig[:, -1])
    return np.ones(len(info), dtype=bool)
