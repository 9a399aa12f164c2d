"""Per-rider personalisation's maths: the trip smoothing against brute-force enumeration of
every latent path, and the rider model (a rider with no history gets the population model)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbt_ros.engine import BeliefTracker, CompiledModel
from wbt_ros.engine.belief import ImpossibleEvidence
from wbt_ros.model import load_model, random_model
from wbt_ros.model.definition import INTENTION_WITH_PREVIOUS
from wbt_ros.model.model_file import WBTModel
from wbt_ros.paths import DEFAULT_MODEL
from wbt_ros.riders import (
    ROBOT,
    SCOOTER,
    RiderCounts,
    Trip,
    TripStep,
    bins_likelihood,
    report_likelihood,
    rider_model,
    smooth_trip,
    zero_counts,
)
from wbt_ros.riders.trip import with_previous_intentions


def _with_ip(model: WBTModel, rng: np.random.Generator) -> WBTModel:
    """The same model with an intention CPD that reads the previous stated intention."""
    cpds = {s: dict(t) for s, t in model.cpds.items()}
    cpds["r_dbn"]["i[k]"] = rng.dirichlet(np.ones(2), size=18).T.reshape(INTENTION_WITH_PREVIOUS.tensor_shape)
    return WBTModel(cpds=cpds)


def _brute_force(model: WBTModel, trip: Trip) -> tuple[dict, float]:
    """Expected counts and log-evidence by enumerating every (w, t) path and latent intention."""
    dims = [36]
    latent_i = []
    for step in trip.steps:
        if step.contributor == SCOOTER and step.intention is None:
            latent_i.append(len(dims))
            dims.append(2)
        else:
            latent_i.append(None)
        dims.append(36)
    grids = np.meshgrid(*[np.arange(d) for d in dims], indexing="ij")
    grids = [g.ravel() for g in grids]
    s0 = grids[0]
    weight = model.tensor("initial", "t[k-1]")[s0 % 6] * model.tensor("initial", "w[k-1]")[s0 // 6, s0 % 6]
    if trip.before is not None:
        weight = weight * trip.before[s0]
    counts = {key: np.zeros_like(table) for key, table in zero_counts(model).tables.items()}
    rows = []  # per step: (previous state, intention, new state)
    axis = 1
    prev = s0
    for k, step in enumerate(trip.steps):
        if latent_i[k] is not None:
            intention = grids[axis]
            axis += 1
        else:
            intention = np.full_like(s0, -1 if step.intention is None else step.intention)
        new = grids[axis]
        axis += 1
        w0, t0, w1, t1 = prev // 6, prev % 6, new // 6, new % 6
        a = step.action
        if step.contributor == ROBOT:
            weight = weight * model.tensor("o_dbn", "t[k]")[t1, t0] * model.tensor("o_dbn", "w[k]")[w1, w0, a, t1]
        else:
            al = (intention == a).astype(int)
            p_i = model.tensor("r_dbn", "i[k]")
            p_i = p_i[intention, w0, step.context] if p_i.ndim == 3 else p_i[intention, w0]
            weight = weight * p_i * model.tensor("r_dbn", "t[k]")[t1, t0, a, al]
            weight = weight * model.tensor("r_dbn", "w[k]")[w1, w0, al, t1]
        if step.after is not None:
            weight = weight * step.after[new]
        rows.append((prev, intention, new))
        prev = new
    evidence = weight.sum()
    post = weight / evidence
    np.add.at(counts[("initial", "t[k-1]")], s0 % 6, post)
    np.add.at(counts[("initial", "w[k-1]")], (s0 // 6, s0 % 6), post)
    for step, (prev, intention, new) in zip(trip.steps, rows):
        w0, t0, w1, t1 = prev // 6, prev % 6, new // 6, new % 6
        a = step.action
        if step.contributor == ROBOT:
            np.add.at(counts[("o_dbn", "t[k]")], (t1, t0), post)
            np.add.at(counts[("o_dbn", "w[k]")], (w1, w0, a, t1), post)
        else:
            al = (intention == a).astype(int)
            i_table = counts[("r_dbn", "i[k]")]
            if i_table.ndim == 3:
                np.add.at(i_table, (intention, w0, step.context), post)
            else:
                np.add.at(i_table, (intention, w0), post)
            np.add.at(counts[("r_dbn", "t[k]")], (t1, t0, a, al), post)
            np.add.at(counts[("r_dbn", "w[k]")], (w1, w0, al, t1), post)
    return counts, float(np.log(evidence))


def _random_trip(rng: np.random.Generator, n: int, stated: float = 0.5) -> Trip:
    steps = []
    for _ in range(n):
        contributor = ROBOT if rng.random() < 0.5 else SCOOTER
        intention = int(rng.integers(2)) if contributor == SCOOTER and rng.random() < stated else None
        after = None
        if rng.random() < 0.4:
            after = report_likelihood(
                float(rng.uniform(1, 7)), None if rng.random() < 0.5 else float(rng.uniform(1, 7))
            )
        elif rng.random() < 0.3:
            after = bins_likelihood(int(rng.integers(6)), None)
        steps.append(TripStep(contributor, int(rng.integers(2)), intention, after=after))
    before = report_likelihood(float(rng.uniform(1, 7)), None) if rng.random() < 0.3 else None
    return Trip(with_previous_intentions(steps), before)


@pytest.mark.parametrize("seed", range(12))
def test_expected_counts_match_brute_force_enumeration(seed):
    rng = np.random.default_rng(seed)
    model = random_model(rng, concentration=float(rng.choice([0.3, 1.0, 3.0])))
    if seed % 3 == 2:
        model = _with_ip(model, rng)
    n = int(rng.integers(0, 3))
    trip = _random_trip(rng, n)
    smoothed = smooth_trip(CompiledModel.from_model(model), trip)
    expected, log_evidence = _brute_force(model, trip)
    assert smoothed.counts.trips == 1
    assert math.isclose(smoothed.log_evidence, log_evidence, rel_tol=0, abs_tol=1e-10)
    for key, table in expected.items():
        np.testing.assert_allclose(smoothed.counts.tables[key], table, atol=1e-12, err_msg=str(key))
    # each event contributes one unit of probability to each of its CPDs
    assert math.isclose(smoothed.counts.tables[("initial", "t[k-1]")].sum(), 1.0, abs_tol=1e-12)
    n_scooter = sum(s.contributor == SCOOTER for s in trip.steps)
    assert math.isclose(smoothed.counts.tables[("r_dbn", "w[k]")].sum(), n_scooter, abs_tol=1e-12)


def test_three_events_with_stated_intentions_match_brute_force():
    rng = np.random.default_rng(99)
    model = random_model(rng)
    steps = [
        TripStep(ROBOT, 1, after=report_likelihood(5.0, 3.0)),
        TripStep(SCOOTER, 0, 1),
        TripStep(SCOOTER, 1, 1, after=bins_likelihood(None, 2)),
    ]
    trip = Trip(with_previous_intentions(steps))
    smoothed = smooth_trip(CompiledModel.from_model(model), trip)
    expected, log_evidence = _brute_force(model, trip)
    assert math.isclose(smoothed.log_evidence, log_evidence, abs_tol=1e-10)
    for key, table in expected.items():
        np.testing.assert_allclose(smoothed.counts.tables[key], table, atol=1e-12, err_msg=str(key))


def test_forward_pass_is_the_engines_filter():
    """The last smoothed slice is the tracker's filtered belief after the same events."""
    model = load_model(DEFAULT_MODEL)
    cm = CompiledModel.from_model(model)
    steps = [TripStep(ROBOT, 0), TripStep(SCOOTER, 1, 0), TripStep(ROBOT, 1), TripStep(SCOOTER, 0)]
    smoothed = smooth_trip(cm, Trip(tuple(steps)))
    tracker = BeliefTracker(cm)
    tracker.robot_action(0)
    tracker.contributor("scooter")
    tracker.rider_intention(0)
    tracker.scooter_action(1)
    tracker.robot_action(1)
    tracker.contributor("scooter")
    tracker.scooter_action(0)
    np.testing.assert_allclose(smoothed.posteriors[-1], tracker.belief.wt, atol=1e-12)


def test_impossible_evidence_is_refused():
    model = load_model(DEFAULT_MODEL)
    cm = CompiledModel.from_model(model)
    contradiction = bins_likelihood(0, None) * bins_likelihood(1, None)
    with pytest.raises(ImpossibleEvidence):
        smooth_trip(cm, Trip((TripStep(ROBOT, 0, after=contradiction),)))


def test_a_rider_with_no_history_gets_the_population_model_bit_for_bit():
    population = load_model(DEFAULT_MODEL)
    for counts in (None, zero_counts(population)):
        model = rider_model(population, counts, 10.0)
        assert model is population
    # counts present but every column empty: the tables are the population's bytes
    empty = zero_counts(population)
    empty.trips = 3
    model = rider_model(population, empty, 10.0)
    for section, tables in population.cpds.items():
        for variable, table in tables.items():
            assert model.cpds[section][variable].tobytes() == table.tobytes()
    assert model.fingerprint() == population.fingerprint()
    assert rider_model(population, empty, math.inf) is population


def test_rider_model_is_the_dirichlet_posterior_mean_and_leaves_unvisited_columns():
    population = load_model(DEFAULT_MODEL)
    cm = CompiledModel.from_model(population)
    trip = Trip((TripStep(ROBOT, 1, after=bins_likelihood(5, 5)), TripStep(SCOOTER, 1, 1, after=bins_likelihood(5, 5))))
    counts = smooth_trip(cm, trip).counts
    s = 4.0
    model = rider_model(population, counts, s)
    for (section, variable), n in counts.tables.items():
        p, q = population.cpds[section][variable], model.cpds[section][variable]
        np.testing.assert_allclose(q.sum(axis=0), 1.0, atol=1e-12)
        column = n.sum(axis=0)
        visited = column > 0
        np.testing.assert_allclose((q * (s + column))[:, visited], (s * p + n)[:, visited], atol=1e-12)
        assert q[:, ~visited].tobytes() == p[:, ~visited].tobytes()
    assert model.fingerprint() != population.fingerprint()
    CompiledModel.from_model(model)  # a valid model the engine compiles
    # the rider's well-being after the aligned yield moves towards the top bin they showed
    before = population.cpds["r_dbn"]["w[k]"][5, 5, 1, 5]
    assert model.cpds["r_dbn"]["w[k]"][5, 5, 1, 5] > before


def test_counts_of_another_model_and_bad_strengths_are_refused():
    population = load_model(DEFAULT_MODEL)
    other = random_model(np.random.default_rng(0))
    counts = zero_counts(other)
    counts.trips = 1
    with pytest.raises(ValueError, match="another model"):
        rider_model(population, counts, 1.0)
    for bad in (0.0, -1.0, math.nan, 1e12, True, "3"):
        with pytest.raises(ValueError, match="strength"):
            rider_model(population, None, bad)


def test_counts_round_trip_through_the_store_vector():
    rng = np.random.default_rng(3)
    model = _with_ip(random_model(rng), rng)
    counts = smooth_trip(CompiledModel.from_model(model), _random_trip(rng, 5)).counts
    back = RiderCounts.from_vector(model, counts.to_vector(), counts.trips)
    for key, table in counts.tables.items():
        assert back.tables[key].tobytes() == table.tobytes()
    with pytest.raises(ValueError, match="numbers"):
        RiderCounts.from_vector(model, counts.to_vector()[:-1], 1)
    total = counts.add(counts)
    assert total.trips == 2


def test_importing_the_rider_maths_and_store_pulls_in_neither_pgmpy_pandas_nor_rclpy():
    """They run in the node: numpy and the standard library only."""
    import subprocess
    import sys

    code = (
        "import sys, wbt_ros.riders, wbt_ros.riders.store; "
        "print(sorted(m for m in ('pgmpy', 'pandas', 'rclpy', 'scipy') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_a_trip_under_a_riders_model_gives_counts_of_the_population_model():
    population = load_model(DEFAULT_MODEL)
    trip = Trip((TripStep(ROBOT, 1, after=bins_likelihood(5, 5)), TripStep(SCOOTER, 1, 1)))
    first = smooth_trip(CompiledModel.from_model(population), trip).counts
    personal = rider_model(population, first, 2.0)
    second = smooth_trip(CompiledModel.from_model(personal), trip).counts
    assert second.fingerprint == first.fingerprint == population.fingerprint()
    both = first.add(second)
    assert both.trips == 2
    rider_model(population, both, 2.0)
