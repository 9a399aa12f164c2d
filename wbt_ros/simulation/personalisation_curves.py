"""Learning curves of per-rider personalisation in simulation: trips 1..N of riders who differ.

Every rider (drawn by :mod:`.rider_population`) rides ``trips`` trips of ``events`` events
(alternating, robot first); the world's scooter actions are random (P(yield) = 1/2, as in
the study), so what the node sees does not depend on the policy and the three models below
meet the same trips.  The rider states an intention with ``p_intention`` and gives a
self-report (drawn from the node's report likelihood of the true state) after an event with
``p_report``.  Three models track each trip: the **population** model, the **personalised**
one (population pseudo-counts at ``strength`` + the expected counts of the rider's earlier
trips, compiled at trip start, the counts updated at trip end) and the **oracle** (the
rider's own CPDs).  Per trip:

* **one-step log-loss**: ``-log P(s[k] | s[k-1], action, stated intention)`` of the true
  joint state (w, t) under each model, averaged over the trip's events (nats);
* **regret**: at every scooter decision, the expected utility (``objective``, under the
  rider's true CPDs and the exact belief an oracle-CPD filter holds) of the oracle's
  recommended action minus that of the model's, averaged over the decisions of the trip: the
  value lost at that decision by not knowing the rider's CPDs.

Means and 95 % normal intervals over riders, per trip index, and the paired gains
(``loss_gain``, ``regret_gain``: population minus personalised, per rider).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..engine import belief as B
from ..engine.decision import best_action, expected_utilities
from ..engine.kernels import CompiledModel
from ..engine.report_likelihood import ReportLikelihood
from ..model.definition import N_BINS, alignment
from ..model.model_file import WBTModel
from ..riders.counts import zero_counts
from ..riders.posterior import rider_model
from ..riders.smoothing import smooth_trip
from ..riders.trip import ROBOT, SCOOTER, Trip, TripStep, report_likelihood
from .rider_population import sample_rider

MODELS = ("population", "personalised", "oracle")


def _draw(p: np.ndarray, rng: np.random.Generator) -> int:
    return int(min(np.searchsorted(np.cumsum(p), rng.random() * p.sum()), len(p) - 1))


class _TripWorld:
    """One trip of a rider with true CPDs ``true``: states drawn, evidence recorded."""

    def __init__(self, true: CompiledModel, rng: np.random.Generator, p_intention: float, p_report: float):
        self.true, self.rng = true, rng
        self.p_intention, self.p_report = p_intention, p_report
        self.report = ReportLikelihood()
        self.state = _draw(true.prior_wt, rng)

    def report_after(self) -> np.ndarray | None:
        if self.rng.random() >= self.p_report:
            return None
        w, t = divmod(self.state, N_BINS)
        m = self.report.matrix()
        w_bin, t_bin = _draw(m[:, w], self.rng), _draw(m[:, t], self.rng)
        return report_likelihood(1.0 + w_bin * 6.0 / 5.0, 1.0 + t_bin * 6.0 / 5.0, self.report)


def simulate_rider(
    population: WBTModel,
    true: WBTModel,
    trips: int,
    events: int,
    strength: float,
    rng: np.random.Generator,
    p_intention: float = 0.5,
    p_report: float = 0.3,
    objective: str = "wellbeing",
    yield_cost: float = 0.0,
) -> dict[str, np.ndarray]:
    """Per trip: log-loss of each model (``loss_<model>``) and regret of each (``regret_<model>``)."""
    cms = {"population": CompiledModel.from_model(population), "oracle": CompiledModel.from_model(true)}
    counts = zero_counts(population)
    out = {f"{kind}_{m}": np.zeros(trips) for kind in ("loss", "regret") for m in MODELS}
    for n in range(trips):
        cms["personalised"] = CompiledModel.from_model(rider_model(population, counts, strength))
        world = _TripWorld(cms["oracle"], rng, p_intention, p_report)
        beliefs = {m: B.prior(cm) for m, cm in cms.items()}
        steps: list[TripStep] = []
        losses: dict[str, list[float]] = {m: [] for m in MODELS}
        regrets: dict[str, list[float]] = {m: [] for m in MODELS}
        for k in range(events):
            prev = world.state
            if k % 2 == 0:
                action = int(rng.integers(2))
                kernels = {m: cm.o_joint[action] for m, cm in cms.items()}
                world.state = _draw(world.true.o_joint[action][prev], rng)
                after = world.report_after()
                steps.append(TripStep(ROBOT, action, after=after))
                beliefs = {m: B.robot_step(cms[m], b, action) for m, b in beliefs.items()}
            else:
                intention = _draw(world.true.intention_by_state[:, prev], rng)
                stated = intention if rng.random() < p_intention else None
                if stated is not None:
                    beliefs = {m: B.condition_on_intention(cms[m], b, stated) for m, b in beliefs.items()}
                # judged under the rider's true CPDs and the oracle's exact belief
                oracle_eu = expected_utilities(cms["oracle"], beliefs["oracle"], objective, yield_cost, stated)
                for m in MODELS:
                    chosen = best_action(expected_utilities(cms[m], beliefs[m], objective, yield_cost, stated))
                    regrets[m].append(float(oracle_eu.max() - oracle_eu[chosen]))
                action = int(rng.integers(2))
                kernels = {
                    m: cm.r_joint_marg[action] if stated is None else cm.r_joint[action, alignment(stated, action)]
                    for m, cm in cms.items()
                }
                world.state = _draw(world.true.r_joint[action, alignment(intention, action)][prev], rng)
                after = world.report_after()
                steps.append(TripStep(SCOOTER, action, stated, after=after))
                beliefs = {m: B.scooter_step(cms[m], b, action, stated) for m, b in beliefs.items()}
            for m in MODELS:
                losses[m].append(-math.log(max(float(kernels[m][prev, world.state]), 1e-300)))
            if after is not None:
                beliefs = {m: B.condition_on_joint_likelihood(b, after, "report") for m, b in beliefs.items()}
        counts = counts.add(smooth_trip(cms["personalised"], Trip(tuple(steps))).counts)
        for m in MODELS:
            out[f"loss_{m}"][n] = np.mean(losses[m])
            out[f"regret_{m}"][n] = np.mean(regrets[m]) if regrets[m] else 0.0
    return out


def learning_curves(
    population: WBTModel,
    riders: int,
    trips: int,
    events: int,
    concentration: float,
    strength: float,
    seed: int,
    progress: Callable[[int, int], None] | None = None,
    **kwargs,
) -> list[dict]:
    """One row per trip index 1..trips: mean and 95 % interval over riders of every curve."""
    rng = np.random.default_rng(seed)
    per_rider = []
    for r in range(riders):
        true = sample_rider(population, concentration, rng)
        curves = simulate_rider(population, true, trips, events, strength, rng, **kwargs)
        for kind in ("loss", "regret"):  # paired over the rider's trips: what personalisation gains
            curves[f"{kind}_gain"] = curves[f"{kind}_population"] - curves[f"{kind}_personalised"]
        per_rider.append(curves)
        if progress:
            progress(r + 1, riders)
    rows = []
    for n in range(trips):
        row: dict = {"trip": n + 1}
        for key in per_rider[0]:
            values = np.array([p[key][n] for p in per_rider])
            half = 1.96 * values.std(ddof=1) / math.sqrt(len(values)) if len(values) > 1 else float("nan")
            row[f"{key}_mean"] = float(values.mean())
            row[f"{key}_ci_low"] = float(values.mean() - half)
            row[f"{key}_ci_high"] = float(values.mean() + half)
        rows.append(row)
    return rows
