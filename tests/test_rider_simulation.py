"""Simulated riders who differ (hierarchical Dirichlet around the model) and the learning curves
of personalisation (``wbt simulate --riders``)."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from wbt_ros.cli import main
from wbt_ros.model import load_model
from wbt_ros.paths import DEFAULT_MODEL
from wbt_ros.riders.counts import PERSONALISED_CPDS
from wbt_ros.simulation.personalisation_curves import learning_curves, simulate_rider
from wbt_ros.simulation.rider_population import sample_rider


@pytest.fixture(scope="module")
def population():
    return load_model(DEFAULT_MODEL)


def test_riders_vary_around_the_model_by_the_concentration(population):
    rng = np.random.default_rng(0)
    spread = {}
    for c in (1.0, 1000.0):
        rider = sample_rider(population, c, rng)
        for section, tables in rider.cpds.items():
            for variable, table in tables.items():
                np.testing.assert_allclose(table.sum(axis=0), 1.0, atol=1e-12)
                if (section, variable) not in PERSONALISED_CPDS:  # wO: the population's
                    assert table is population.cpds[section][variable]
        key = ("r_dbn", "w[k]")
        spread[c] = float(np.abs(rider.cpds[key[0]][key[1]] - population.cpds[key[0]][key[1]]).mean())
    assert spread[1000.0] < spread[1.0] / 5
    with pytest.raises(ValueError, match="concentration"):
        sample_rider(population, 0.0, rng)


def test_first_trip_personalised_is_the_population_and_the_oracle_has_no_regret(population):
    rng = np.random.default_rng(1)
    true = sample_rider(population, 1.0, rng)
    out = simulate_rider(population, true, 3, 8, 1.0, rng, p_report=0.5)
    assert out["loss_personalised"][0] == out["loss_population"][0]
    assert out["regret_personalised"][0] == out["regret_population"][0]
    assert np.all(out["regret_oracle"] == 0.0) and np.all(out["regret_population"] >= 0.0)
    # a rider who is the population: the oracle is the population model
    same = simulate_rider(population, population, 2, 6, 1.0, np.random.default_rng(2))
    np.testing.assert_array_equal(same["loss_oracle"], same["loss_population"])


def test_personalisation_learns_riders_who_differ(population):
    rows = learning_curves(population, 24, 12, 10, 0.5, 1.0, seed=0, p_report=1.0)
    late = rows[-4:]
    assert np.mean([r["loss_gain_mean"] for r in late]) > 0.05  # nats per event better than the population
    assert all(r["loss_oracle_mean"] < r["loss_personalised_mean"] for r in late)
    assert rows[0]["loss_gain_mean"] == 0.0


def test_wbt_simulate_riders_writes_the_curves(tmp_path, capsys):
    pytest.importorskip("matplotlib", reason="--curves draws with matplotlib (extra 'fit')")
    png = tmp_path / "curves.png"
    args = ["simulate", "--riders", "3", "--rider-trips", "2", "--events", "4", "--curves", str(png), "--quiet"]
    assert main(args) == 0
    with open(png.with_suffix(".csv")) as fh:
        rows = list(csv.DictReader(fh))
    assert [r["trip"] for r in rows] == ["1", "2"] and "regret_gain_mean" in rows[0]
    assert png.stat().st_size > 0
    assert main(args) == 2  # exists, no --force
    assert main(["simulate", "--riders", "3", "--rider-concentration", "-1", "--curves", str(png), "--force"]) == 2
    assert "concentration" in capsys.readouterr().err
