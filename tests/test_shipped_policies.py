"""Policy tables of the shipped models: the tracker's own recommendations, per previous stated intention."""

from __future__ import annotations

import numpy as np
import pytest

from wbt_ros.engine import BeliefTracker
from wbt_ros.engine.events import Contributor, RiderIntention
from wbt_ros.fitting.evaluation.shipped_policies import policy_table, table_lines
from wbt_ros.model import load_model, random_model
from wbt_ros.paths import DEFAULT_MODEL, SELECTED_MODEL


def ip_model(seed):
    rng = np.random.default_rng(seed)
    model = random_model(rng, concentration=0.6)
    model.cpds["r_dbn"]["i[k]"] = rng.dirichlet(np.full(2, 0.6), size=(6, 3)).transpose(2, 0, 1)
    return model


@pytest.mark.parametrize("which", ["ip-random", "selected"])
def test_rows_are_the_trackers_recommendation_from_each_previous_intention(which):
    model = ip_model(5) if which == "ip-random" else load_model(SELECTED_MODEL)
    rows = policy_table(model)
    assert [(r["objective"], r["previous_intention"]) for r in rows][:3] == [
        ("wellbeing", "none"),
        ("wellbeing", "unyield"),
        ("wellbeing", "yield"),
    ]
    for r in rows:
        for stated in (None, 0, 1):
            tr = BeliefTracker(model, r["objective"])
            tr.previous_intention = {"none": None, "unyield": 0, "yield": 1}[r["previous_intention"]]
            tr.apply(Contributor("scooter"))
            if stated is not None:
                tr.apply(RiderIntention(stated))
            rec = tr.recommend()
            cell = r["none"] if stated is None else r["intention"][("unyield", "yield")[stated]]
            assert cell["gap"] == pytest.approx(rec.expected_utility[1] - rec.expected_utility[0], abs=1e-12)
            assert cell["action"] == rec.action_name


def test_a_model_without_ip_has_one_row_per_objective_and_the_lines_name_every_row():
    rows = policy_table(load_model(DEFAULT_MODEL))
    assert [r["previous_intention"] for r in rows] == ["any", "any"]
    lines = table_lines({"paper": rows, "selected": policy_table(load_model(SELECTED_MODEL))})
    assert len(lines) == 2 + 2 + 6
