"""Many event logs through the batched filter: equal to the tracker, partitions map independently."""

import numpy as np
import pytest

pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")
import pandas as pd  # noqa: E402 -- after the importorskip

from wbt_ros.engine import BeliefTracker
from wbt_ros.engine.events import Contributor, RiderIntention, RiderReport, RobotAction, ScooterAction
from wbt_ros.fitting.data.batch_log import filter_log, filter_log_meta
from wbt_ros.fitting.data.synthetic import sample_event_log
from wbt_ros.model.model_file import random_model


def tracker_rows(model, df, objective, cost, reports):
    rows = []
    for pid, g in df.groupby("participant", sort=True):
        tr = BeliefTracker(model, objective, cost)
        for r in g.sort_values("event").itertuples():
            eu = (np.nan, np.nan)
            if r.contributor == "robot":
                tr.apply(Contributor("robot"))
                tr.apply(RobotAction(int(r.robot_action)))
            else:
                tr.apply(Contributor("scooter"))
                if not pd.isna(r.intention):
                    tr.apply(RiderIntention(int(r.intention)))
                eu = tuple(tr.recommend().expected_utility)
                tr.apply(ScooterAction(int(r.scooter_action)))
            if reports:
                tr.apply(RiderReport(float(r.wellbeing), float(r.trust)))
            s = tr.summary()
            rows.append((pid, r.event, s.mean_w, s.mean_t, s.mean_wo, *eu))
    return rows


def test_filter_log_equals_the_tracker_event_by_event():
    rng = np.random.default_rng(4)
    model = random_model(rng)
    df = sample_event_log(model, 25, rng, sequence=("robot", "scooter", "scooter", "robot", "scooter"))
    df.loc[df.index[::3], "intention"] = pd.NA  # some intentions not asked
    df = df.sample(frac=1.0, random_state=1)  # any row order
    for reports in (False, True):
        got = filter_log(df, model, "tradeoff", 0.1, answers_as_reports=reports)
        want = tracker_rows(model, df, "tradeoff", 0.1, reports)
        assert list(got.columns) == list(filter_log_meta().columns)
        assert len(got) == len(want)
        for row, w in zip(got.itertuples(index=False), want):
            assert (row.participant, row.event) == w[:2]
            np.testing.assert_allclose(
                [row.mean_w, row.mean_t, row.mean_wo, row.eu_unyield, row.eu_yield], w[2:], rtol=0, atol=1e-12
            )


def test_partitions_of_whole_riders_give_the_whole_result():
    rng = np.random.default_rng(5)
    model = random_model(rng)
    df = sample_event_log(model, 40, rng)
    whole = filter_log(df, model)
    pids = sorted(df["participant"].unique())
    parts = [filter_log(df[df["participant"].isin(chunk)], model) for chunk in np.array_split(pids, 3)]
    joined = pd.concat(parts, ignore_index=True)
    assert (
        (joined[["participant", "event", "recommended"]] == whole[["participant", "event", "recommended"]]).all().all()
    )
    np.testing.assert_allclose(
        joined[["mean_w", "mean_t", "mean_wo"]].to_numpy(),
        whole[["mean_w", "mean_t", "mean_wo"]].to_numpy(),
        rtol=0,
        atol=1e-14,
    )
    assert filter_log(df.iloc[:0], model).empty
