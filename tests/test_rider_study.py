"""The study measurement of personalisation (``wbt personalise study``) on sampled data whose
right answer is known: riders of two very different kinds, and riders who are all alike."""

from __future__ import annotations

import math

import numpy as np
import pytest

pd = pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")

from wbt_ros.fitting.data.synthetic import sample_event_log  # noqa: E402
from wbt_ros.fitting.personalisation.study import STRENGTH_GRID, per_rider_scores, summarise  # noqa: E402
from wbt_ros.model import load_model, random_model  # noqa: E402
from wbt_ros.paths import DEFAULT_MODEL  # noqa: E402


def _kind(rng: np.random.Generator, sticky: bool):
    """A random model whose w and t stay in their previous bin (``sticky``) or jump anywhere."""
    model = random_model(rng)
    for section in ("r_dbn", "o_dbn"):
        for variable in ("w[k]", "t[k]"):
            table = model.cpds[section][variable]  # (new, previous, ...)
            stay = np.zeros_like(table)
            for b in range(6):
                stay[b, b] = 1.0
            model.cpds[section][variable] = 0.9 * stay + 0.1 / 6 if sticky else np.full_like(table, 1.0 / 6)
    return model


def _two_kinds(n: int, seed: int) -> pd.DataFrame:
    """Riders whose well-being and trust stay put, and riders whose jump at random."""
    rng = np.random.default_rng(seed)
    a, b = _kind(rng, True), _kind(rng, False)
    return pd.concat(
        [sample_event_log(a, n, rng, prefix="a"), sample_event_log(b, n, rng, prefix="b")], ignore_index=True
    )


def test_riders_of_two_kinds_are_predicted_better_once_personalised_on_every_measurement():
    summary = summarise(per_rider_scores(_two_kinds(40, 0), folds=2, inner_folds=2, seed=0), bootstrap=200)
    diff = summary["difference_vs_population"]["personalised_measured"]
    assert diff["w"]["log_loss"]["ci_high"] < 0 and diff["t"]["log_loss"]["mean"] < 0
    assert all(s is not None for s in summary["strengths"]["personalised_measured"])  # a finite strength chosen
    for model in summary["metrics"].values():
        for target in model.values():
            for metric in target.values():
                assert metric["ci_low"] <= metric["mean"] <= metric["ci_high"]


def test_strengths_come_from_the_grid_and_every_rider_is_scored():
    df = sample_event_log(load_model(DEFAULT_MODEL), 30, np.random.default_rng(1))
    per_rider = per_rider_scores(df, folds=2, inner_folds=2, seed=3)
    for chosen in per_rider["strengths"].values():
        assert all(s in STRENGTH_GRID for s in chosen)
    for scores in per_rider["scores"].values():
        for values in scores.values():
            assert values.shape == (30, 2) and np.all(np.isfinite(values))
    # where the population strength (inf) was chosen the personalised scores are the population's
    for name, chosen in per_rider["strengths"].items():
        if all(math.isinf(s) for s in chosen) and name != "personalised_measured_start":
            for target in ("w", "t", "i"):
                np.testing.assert_array_equal(
                    per_rider["scores"][name][target], per_rider["scores"]["population"][target]
                )


def test_a_log_not_shaped_like_the_study_is_refused_naming_the_rider():
    df = sample_event_log(load_model(DEFAULT_MODEL), 4, np.random.default_rng(2), sequence=("robot", "scooter"))
    with pytest.raises(ValueError, match="rider s00000"):
        per_rider_scores(df, folds=2, inner_folds=2)


def test_a_ride_started_at_its_measured_state_skips_the_first_transition():
    from wbt_ros.fitting.personalisation.study_riders import study_riders

    riders = study_riders(sample_event_log(load_model(DEFAULT_MODEL), 3, np.random.default_rng(4)))
    prior = riders.trip(0, 1, "measured")
    measured = riders.trip(0, 1, "measured", start="measured")
    assert len(prior.steps) == 2 and prior.before is None
    assert len(measured.steps) == 1
    a, b = measured.steps[0], prior.steps[1]
    assert (a.contributor, a.action, a.intention) == (b.contributor, b.action, b.intention)
    np.testing.assert_array_equal(a.after, b.after)
    assert measured.before is not None and measured.before.reshape(6, 6)[riders.w[0, 2], riders.t[0, 2]] == 1.0
    assert measured.before.sum() == 1.0
    with pytest.raises(ValueError, match="start"):
        riders.trip(0, 1, "observed", start="measured")


def test_the_fair_baselines_score_the_same_second_ride_events_and_the_offset_is_shrunk():
    from wbt_ros.fitting.personalisation.fair_baselines import map_offset

    df = sample_event_log(load_model(DEFAULT_MODEL), 30, np.random.default_rng(1))
    summary = summarise(per_rider_scores(df, folds=2, inner_folds=2, seed=3), bootstrap=100)
    for base in ("logistic_population", "logistic_ride1", "logistic_online"):
        d = summary["difference_vs_baselines"]["personalised_measured"][base]["w"]["log_loss"]
        mine = summary["metrics"]["personalised_measured"]["w"]["log_loss"]["mean"]
        theirs = summary["metrics"][base]["w"]["log_loss"]["mean"]
        assert d["mean"] == pytest.approx(mine - theirs, abs=1e-12) and d["ci_low"] <= d["mean"] <= d["ci_high"]
    logp = np.log(np.full((1, 6), 1.0 / 6))
    small, large = map_offset(logp, np.array([2]), 0.1), map_offset(logp, np.array([2]), 3.0)
    assert 0 < small[2] < large[2] and np.argmax(large) == 2
