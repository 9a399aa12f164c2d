"""Baselines the personalised DBN must beat on the same second-ride events: logistic regressions.

Why: beating the population DBN and persistence says little when a plain population logistic
regression predicts the second ride better than the DBN does.  Three baselines, each scored on
exactly the events :func:`.study._ride1_one_step` scores (ride 2's robot and scooter event, one
step ahead given the measured previous state, the action and the stated intention):

* ``logistic_population``: multinomial logistic regression (scikit-learn's objective, C = 1) on
  one-hot (w[k-1], t[k-1], condition), the condition being the event's contributor, action and,
  for the scooter, the stated intention; the intention on one-hot (w[k-1], t[k-1]).  Fitted on
  the training riders' events 1..3 (every event with a measured previous state).
* ``logistic_ride1``: the same inputs plus the rider's ride-1 measurements as covariates (w and t
  after events 0 and 1 as bin values on [0, 1], the intention stated at event 1); fitted on the
  training riders' ride-2 events only (on ride 1 the covariates would contain the target).
* ``logistic_online``: the population regression with a per-rider offset on the class logits,
  updated online from the rider's ride-1 event with a measured previous state (event 1) in the
  style of OPTIMo (Xu and Dudek 2015: a population model whose per-user parameters are updated
  from that user's evidence): the MAP offset under a N(0, sigma^2) prior, sigma chosen on the
  training riders (their ride-1 update scored on their ride 2) from :data:`SIGMA_GRID`.

Probabilities are floored at :data:`LR_FLOOR` per class as the evaluation's logistic baseline.
"""

from __future__ import annotations

import numpy as np

from ...model.definition import N_BINS
from ..baselines.logistic import LR_FLOOR
from .study_riders import StudyRiders

BASELINES = ("logistic_population", "logistic_ride1", "logistic_online")
#: Prior standard deviations (nats of logit) of the per-rider offset tried on the training riders.
SIGMA_GRID = (0.1, 0.3, 1.0, 3.0)
#: Events scored per target on ride 2 (0 robot, 1 scooter on ride 1; 2 robot, 3 scooter on ride 2).
SCORED = {"w": (2, 3), "t": (2, 3), "i": (3,)}
TRAIN_EVENTS = {"w": (1, 2, 3), "t": (1, 2, 3), "i": (1, 3)}


def _condition(riders: StudyRiders, r: int, k: int) -> int:
    """0-1: robot event by action; 2-5: scooter event by action and stated intention."""
    a = int(riders.action[r, k])
    if k % 2 == 0:
        return a
    return 2 + 2 * a + int(riders.intention[r, k])


def _inputs(riders: StudyRiders, r: int, k: int, target: str, ride1: bool) -> np.ndarray:
    """One event's design row: one-hot previous w and t (and condition for w/t), [ride-1 covariates]."""
    parts = [np.eye(N_BINS)[riders.w[r, k - 1]], np.eye(N_BINS)[riders.t[r, k - 1]]]
    if target != "i":
        parts.append(np.eye(6)[_condition(riders, r, k)])
    if ride1:
        scale = N_BINS - 1
        cov = [riders.w[r, 0] / scale, riders.t[r, 0] / scale, riders.w[r, 1] / scale, riders.t[r, 1] / scale]
        parts.append(np.array(cov + [float(riders.intention[r, 1])]))
    return np.concatenate(parts)


def _truth(riders: StudyRiders, r: int, k: int, target: str) -> int:
    return int({"w": riders.w, "t": riders.t, "i": riders.intention}[target][r, k])


def _card(target: str) -> int:
    return 2 if target == "i" else N_BINS


class _Logistic:
    """scikit-learn's multinomial logistic regression with every class's column kept and floored."""

    def __init__(self, x: np.ndarray, y: np.ndarray, card: int):
        from sklearn.linear_model import LogisticRegression  # local: scikit-learn only when this baseline is fitted

        self.card = card
        self.model = LogisticRegression(C=1.0, max_iter=2000)
        self.model.fit(x, y)

    def probs(self, x: np.ndarray) -> np.ndarray:
        p = np.zeros((len(x), self.card))
        p[:, self.model.classes_] = self.model.predict_proba(x)
        return (p + LR_FLOOR) / (1.0 + self.card * LR_FLOOR)


def map_offset(logp: np.ndarray, y: np.ndarray, sigma: float, iters: int = 25) -> np.ndarray:
    """The MAP per-rider logit offset ``b`` (card,) given base log-probabilities ``logp`` (n, card) of
    the rider's events and their classes ``y``: Newton on ``-sum log softmax(logp + b)[y] +
    |b|^2 / (2 sigma^2)`` (strictly convex: the prior makes the Hessian positive definite)."""
    card = logp.shape[1]
    b = np.zeros(card)
    onehot = np.eye(card)[y]
    for _ in range(iters):
        z = logp + b
        p = np.exp(z - z.max(axis=1, keepdims=True))
        p /= p.sum(axis=1, keepdims=True)
        grad = (p - onehot).sum(axis=0) + b / sigma**2
        hess = np.diag(p.sum(axis=0)) - p.T @ p + np.eye(card) / sigma**2
        step = np.linalg.solve(hess, grad)
        b -= step
        if np.abs(step).max() < 1e-10:
            break
    return b


def _shifted(p: np.ndarray, b: np.ndarray) -> np.ndarray:
    z = np.log(p) + b
    q = np.exp(z - z.max(axis=1, keepdims=True))
    return q / q.sum(axis=1, keepdims=True)


def _rows(riders, members, events, target, ride1):
    x, y, who = [], [], []
    for r in map(int, members):
        for k in events:
            x.append(_inputs(riders, r, k, target, ride1))
            y.append(_truth(riders, r, k, target))
            who.append(r)
    return np.array(x), np.array(y), np.array(who)


def _losses(p: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return -np.log(p[np.arange(len(y)), y]), (p.argmax(axis=1) == y).astype(float)


def _online_loss(pop: _Logistic, riders, members, target, sigma) -> float:
    """Summed ride-2 log-loss of ``members`` under the population fit shifted by their ride-1 offset."""
    total = 0.0
    for r in map(int, members):
        b = _rider_offset(pop, riders, r, target, sigma)
        x2, y2, _ = _rows(riders, [r], SCORED[target], target, False)
        total += float(_losses(_shifted(pop.probs(x2), b), y2)[0].sum())
    return total


def _rider_offset(pop: _Logistic, riders, r: int, target: str, sigma: float) -> np.ndarray:
    x1, y1, _ = _rows(riders, [r], (1,), target, False)  # ride 1's event with a measured previous state
    return map_offset(np.log(pop.probs(x1)), y1, sigma)


def baseline_scores(riders: StudyRiders, train: np.ndarray, test: np.ndarray) -> dict:
    """``{baseline: {target: {rider: (mean log-loss, accuracy)}}}`` of the ``test`` riders' second
    rides, every model fitted on the ``train`` riders only; and the sigma chosen per target."""
    out: dict = {name: {} for name in BASELINES}
    sigmas = {}
    for target in SCORED:
        card = _card(target)
        x_pop, y_pop, _ = _rows(riders, train, TRAIN_EVENTS[target], target, False)
        pop = _Logistic(x_pop, y_pop, card)
        x_r1, y_r1, _ = _rows(riders, train, SCORED[target], target, True)
        with_ride1 = _Logistic(x_r1, y_r1, card)
        sigma = min(SIGMA_GRID, key=lambda s: _online_loss(pop, riders, train, target, s))
        sigmas[target] = sigma
        for name in BASELINES:
            out[name][target] = {}
        for r in map(int, test):
            x2, y2, _ = _rows(riders, [r], SCORED[target], target, False)
            x2c, _, _ = _rows(riders, [r], SCORED[target], target, True)
            probs = {
                "logistic_population": pop.probs(x2),
                "logistic_ride1": with_ride1.probs(x2c),
                "logistic_online": _shifted(pop.probs(x2), _rider_offset(pop, riders, r, target, sigma)),
            }
            for name, p in probs.items():
                loss, hit = _losses(p, y2)
                out[name][target][r] = (float(loss.mean()), float(hit.mean()))
    return {"scores": out, "sigma": sigmas}
