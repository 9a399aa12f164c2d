"""The engine equals pgmpy exact inference on the unrolled network, event by event.

The pgmpy side (tests/pgmpy_reference.py) is built from the model's CPD tables and the CPD
specs by wbt_ros.model.pgmpy_export, never from the engine's compiled matrices, so changing
either side alone makes these tests fail (pinned by the perturbation tests at the end).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

pytest.importorskip("pgmpy", reason="pgmpy (optional group 'fit') is needed for the reference side")

from pgmpy_reference import Reference, best, random_events, utilities  # noqa: E402
from wbt_ros.engine import BeliefTracker, ReportLikelihood  # noqa: E402
from wbt_ros.engine import decision as D  # noqa: E402
from wbt_ros.engine.events import Contributor, RiderIntention, RobotAction, ScooterAction  # noqa: E402
from wbt_ros.model import random_model  # noqa: E402
from wbt_ros.model.definition import SECTIONS  # noqa: E402

TOL = 1e-9
YIELD_COST = 0.17
#: (model seed, Dirichlet concentration, number of sequences); low concentration = peaked tables.
MODELS = [(1, 1.0, 60), (2, 0.3, 50), (3, 0.15, 50), (4, 3.0, 45)]
SD_CHOICES = (0.5, 0.0, 1.3)


def engine_outputs(tracker: BeliefTracker) -> dict:
    b = tracker.belief
    out = {"wt": b.joint.copy(), "wo": b.wo.copy(), "p_yield": tracker.summary().p_intention_yield}
    for objective in D.OBJECTIVES:
        tracker.set_decision(objective, YIELD_COST)
        out[objective] = tracker.recommend().expected_utility.copy()
    return out


def deviations(engine_model, reference_model, events, sd_bins: float) -> list[float]:
    """Largest |engine - pgmpy| after every event of ``events`` (Contributor events skipped)."""
    lik = ReportLikelihood(sd_bins)
    ref = Reference(reference_model, events, lik.matrix())
    tracker = BeliefTracker(engine_model, report_likelihood=lik)
    by_index = {cp.event_index: cp for cp in ref.checkpoints}
    devs = []
    for n, ev in enumerate(events):
        tracker.apply(ev)
        if n not in by_index:
            continue
        cp = by_index[n]
        got = engine_outputs(tracker)
        wt, wo = ref.state(cp)
        eu = utilities(ref.outcome_means(cp), YIELD_COST)
        devs.append(
            max(
                np.abs(got["wt"] - wt).max(),
                np.abs(got["wo"] - wo).max(),
                abs(got["p_yield"] - ref.p_intention_yield(cp)),
                *(np.abs(got[o] - eu[o]).max() for o in D.OBJECTIVES),
            )
        )
    return devs


def sequences(seed: int, count: int):
    rng = np.random.default_rng(1000 + seed)
    for _ in range(count):
        sd = float(rng.choice(SD_CHOICES))
        yield random_events(rng, int(rng.integers(1, 11)), one_report_per_slice=sd == 0), sd


def test_sequence_budget_covers_at_least_200_sequences_of_length_1_to_10():
    assert sum(count for *_, count in MODELS) >= 200
    lengths = [
        sum(isinstance(e, (RobotAction, ScooterAction)) for e in ev)
        for seed, _, count in MODELS
        for ev, _ in sequences(seed, count)
    ]
    assert min(lengths) == 1 and max(lengths) == 10


@pytest.mark.parametrize("seed,concentration,count", MODELS)
def test_engine_matches_pgmpy_variable_elimination_after_every_event(seed, concentration, count):
    model = random_model(np.random.default_rng(seed), concentration)
    worst, n_checks = 0.0, 0
    for events, sd in sequences(seed, count):
        devs = deviations(model, model, events, sd)
        worst, n_checks = max(worst, *devs), n_checks + len(devs)
    assert n_checks >= 3 * count
    assert worst < TOL, f"max deviation {worst:.3g} over {n_checks} checks"


# --- VOI and policy tables against brute force on pgmpy --------------------------------


def _brute_force_policy(ref: Reference, cp, objective: str, cost: float):
    """VOI of w[k-1], t[k-1], i[k] and the best action per w[k-1] bin, per intention."""
    k, s = cp.slice, cp.decision_slice
    base = utilities(ref.outcome_means(cp), cost)[objective].max()
    voi, per_bin = {}, []
    for var, node in (("w[k-1]", f"w_{k}"), ("t[k-1]", f"t_{k}"), ("i[k]", f"i_{s}")):
        p = ref.joint([node], cp.evidence)
        states = ref.network.get_cpds(node).state_names[node]
        informed = 0.0
        for x, state in enumerate(states):
            eu = utilities(ref.outcome_means(cp, {node: state}), cost)[objective]
            informed += p[x] * eu.max()
            if var == "w[k-1]":
                per_bin.append(best(eu))
            if var == "i[k]":
                voi.setdefault("_by_intention", {})[x] = best(eu)
        voi[var] = informed - base
    return voi, per_bin


@pytest.mark.parametrize("seed", [5, 6, 7])
def test_voi_and_policy_tables_match_brute_force_pgmpy(seed):
    rng = np.random.default_rng(seed)
    model = random_model(rng, concentration=0.5)
    events = [
        Contributor("robot"),
        RobotAction(int(rng.integers(2))),
        Contributor("scooter"),
        ScooterAction(int(rng.integers(2))),
    ]
    ref = Reference(model, events, ReportLikelihood().matrix())
    tracker = BeliefTracker(model)
    for ev in events:
        tracker.apply(ev)
    cm, b, cp = tracker.compiled, tracker.belief, ref.checkpoints[-1]
    for objective, cost in (("wellbeing", 0.0), ("trust", 0.0), ("tradeoff", 0.1)):
        voi_ref, bins_ref = _brute_force_policy(ref, cp, objective, cost)
        voi = D.value_of_information(cm, b, objective, cost)
        for var in D.VOI_VARIABLES:
            assert voi[var] == pytest.approx(voi_ref[var], abs=TOL), (objective, var)
            assert voi[var] >= -TOL  # information never hurts
        assert D.policy_by_bin(cm, b, "w", objective, cost) == bins_ref
        assert D.policy_by_intention(cm, b, objective, cost) == voi_ref["_by_intention"]
    # Cost sweep with no evidence: pgmpy EU once, then the action per cost.
    costs = np.arange(0, 1.0001, 0.05)
    means = ref.outcome_means(cp)
    sweep = D.policy_cost_sweep(cm, b, costs)
    assert list(sweep["none"]) == [best(utilities(means, c)["tradeoff"]) for c in costs]


# --- the comparison can fail: perturb one CPD on one side -------------------------------


def _perturbed(model, section: str, variable: str, rng):
    out = copy.deepcopy(model)
    table = out.cpds[section][variable]
    flat = table.reshape(table.shape[0], -1)
    other = rng.dirichlet(np.ones(flat.shape[0]), size=flat.shape[1]).T
    out.cpds[section][variable] = (0.5 * flat + 0.5 * other).reshape(table.shape)
    return out


FITTED = [(s, spec.variable) for s, specs in SECTIONS.items() for spec in specs if spec.fitted]


@pytest.mark.parametrize("section,variable", FITTED)
def test_perturbing_one_cpd_on_either_side_breaks_the_equivalence(section, variable):
    rng = np.random.default_rng(11)
    model = random_model(rng)
    bad = _perturbed(model, section, variable, rng)
    events = [
        Contributor("robot"),
        RobotAction(1),
        Contributor("scooter"),
        ScooterAction(0),
        Contributor("scooter"),
        RiderIntention(1),
        ScooterAction(1),
        Contributor("robot"),
        RobotAction(0),
    ]
    assert max(deviations(model, model, events, 0.5)) < TOL
    assert max(deviations(bad, model, events, 0.5)) > 1e-4, "engine side perturbed, still equal"
    assert max(deviations(model, bad, events, 0.5)) > 1e-4, "pgmpy side perturbed, still equal"


def test_shipped_default_model_matches_pgmpy_too():
    from wbt_ros.model import load_model
    from wbt_ros.paths import DEFAULT_MODEL

    if not DEFAULT_MODEL.exists():
        pytest.skip(f"{DEFAULT_MODEL} not built yet (wbt fit writes it)")
    model = load_model(DEFAULT_MODEL)
    devs = [d for events, sd in sequences(9, 25) for d in deviations(model, model, events, sd)]
    assert len(devs) >= 75 and max(devs) < TOL
