"""The synthetic sampler draws logs whose bins, order and frequencies follow the known model."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")

from wbt_ros.fitting.data.event_log import format_event_log, parse_event_log
from wbt_ros.fitting.data.synthetic import likert_in_bin, sample_event_log, sample_states
from wbt_ros.fitting.estimators.fit import fit_counts
from wbt_ros.model import likert_to_bins, random_model
from wbt_ros.model.definition import LIKERT_EDGES


def test_likert_answers_fall_back_into_their_bins():
    rng = np.random.default_rng(0)
    bins = np.repeat(np.arange(6), 2000)
    values = likert_in_bin(bins, rng)
    assert values.min() >= 1.0 and values.max() <= 7.0
    np.testing.assert_array_equal(likert_to_bins(values), bins)
    # the draws spread over each bin's whole interval, not one point
    lo, hi = np.maximum(LIKERT_EDGES[:-1], 1.0), np.minimum(LIKERT_EDGES[1:], 7.0)
    for b in range(6):
        v = values[bins == b]
        assert v.max() - v.min() > 0.9 * (hi[b] - lo[b])


def test_sampled_log_is_a_valid_tidy_log_in_study_order():
    rng = np.random.default_rng(1)
    df = sample_event_log(random_model(rng), 7, rng)
    assert list(df["contributor"][:4]) == ["robot", "scooter", "robot", "scooter"]
    assert df["participant"].nunique() == 7 and len(df) == 28
    scooter = df["contributor"] == "scooter"
    assert df.loc[scooter, "intention"].notna().all() and df.loc[~scooter, "intention"].isna().all()
    assert df.loc[scooter, "robot_action"].isna().all() and df.loc[~scooter, "scooter_action"].isna().all()
    # round trip through the fitting helper's CSV format
    again = parse_event_log(format_event_log(df))
    assert again.equals(df)


def test_unvalidated_sampling_builds_the_same_frame():
    model = random_model(np.random.default_rng(2))
    a = sample_event_log(model, 20, np.random.default_rng(3), validate=True)
    b = sample_event_log(model, 20, np.random.default_rng(3), validate=False)
    assert a.equals(b)


def test_longer_sequences_follow_the_requested_contributors():
    rng = np.random.default_rng(4)
    seq = ("scooter", "scooter", "robot", "scooter", "robot", "robot")
    s = sample_states(random_model(rng), 5, rng, sequence=seq)
    assert s["w"].shape == (5, 6)
    assert (s["intention"][:, [0, 1, 3]] >= 0).all() and (s["intention"][:, [2, 4, 5]] == -1).all()
    with pytest.raises(ValueError, match="robot' or 'scooter"):
        sample_states(random_model(rng), 2, rng, sequence=("robot", "bike"))


def test_fitting_a_large_sample_recovers_the_generating_cpds():
    rng = np.random.default_rng(5)
    truth = random_model(rng)
    df = sample_event_log(truth, 6000, rng, validate=False)
    fitted = fit_counts(df, prior="dirichlet", alpha=0.01)
    # well-populated tables: initial trust (6000 rows), intention given w (12000 rows over 6 columns)
    np.testing.assert_allclose(fitted.tensor("initial", "t[k-1]"), truth.tensor("initial", "t[k-1]"), atol=0.03)
    np.testing.assert_allclose(fitted.tensor("r_dbn", "i[k]"), truth.tensor("r_dbn", "i[k]"), atol=0.08)
    # trust transition in robot events: 6000 rows over 6 columns
    np.testing.assert_allclose(fitted.tensor("o_dbn", "t[k]"), truth.tensor("o_dbn", "t[k]"), atol=0.08)
