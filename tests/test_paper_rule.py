"""The w <= 0.18 decomposition: its network EU equals the engine's when the alignment is deterministic,
its fits are pgmpy's BDeu posterior means, and on the study the rule follows the authors' w[k] table."""

from __future__ import annotations

import os

import numpy as np
import pytest

from wbt_ros.fitting.estimators.fitted_utility import policy_by_w_prev
from wbt_ros.fitting.paper import rule_decomposition as PR
from wbt_ros.model import load_model, random_model
from wbt_ros.model.definition import BIN_VALUES, CPDSpec
from wbt_ros.paths import DEFAULT_MODEL, study_data_dir

STUDY = study_data_dir(None)
needs_study = pytest.mark.skipif(
    STUDY is None or not os.path.isdir(STUDY), reason="study data not available (set WBT_STUDY_DATA)"
)


def model_as_their_tables(model):
    """A model's scooter network in the decomposition's layout, with al = (aR == i) exactly."""
    p_al = np.zeros((2, 2, 2))
    for i in (0, 1):
        for a in (0, 1):
            p_al[int(i == a), i, a] = 1.0
    return {
        "t[k-1]": model.tensor("initial", "t[k-1]"),
        "w[k-1]": model.tensor("initial", "w[k-1]"),
        "i[k]": model.tensor("r_dbn", "i[k]"),
        "al[k]": p_al,
        "t[k]": model.tensor("r_dbn", "t[k]"),
        "w[k]": model.tensor("r_dbn", "w[k]"),
    }


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_network_eu_with_deterministic_alignment_equals_the_engine(seed):
    rng = np.random.default_rng(seed)
    model = random_model(rng, concentration=0.6)
    utility = rng.uniform(0, 1, 6)
    got = PR.authors_gaps(model_as_their_tables(model), utility)
    want = policy_by_w_prev(model, utility)["eu_gap"]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_fits_are_bdeu_posterior_means():
    pytest.importorskip("pandas", reason="the fitting estimators need pandas (extra 'fit')")
    from wbt_ros.fitting.estimators.structures import Prior, cpd_from_counts

    rng = np.random.default_rng(3)
    child, parent = rng.integers(-1, 6, 200), rng.integers(0, 2, 200)
    got = PR._fit([child, parent], (6, 2), 20.0)
    ok = child >= 0
    counts = np.zeros((6, 2))
    np.add.at(counts, (child[ok], parent[ok]), 1.0)
    want = cpd_from_counts(counts.reshape(-1), CPDSpec("wO[k]", ("aR[k]",)), Prior("bdeu", 20.0))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)


def test_replacing_the_w_table_changes_only_that_cpd():
    model = load_model(DEFAULT_MODEL)
    table = random_model(np.random.default_rng(4)).tensor("r_dbn", "w[k]")
    other = PR.with_w_table(model, table)
    assert np.array_equal(other.tensor("r_dbn", "w[k]"), table)
    for section, cpds in model.cpds.items():
        for name, t in cpds.items():
            if (section, name) != ("r_dbn", "w[k]"):
                assert np.array_equal(other.tensor(section, name), t)


@needs_study
def test_on_the_study_the_rule_follows_the_authors_w_table_not_the_utility():
    """The attribution the report states: rows 1-3 unyield in the lowest bin, row 4 and ours do not
    flip it by the utility alone (row 4's margin is far smaller than rows 1-3's)."""
    pytest.importorskip("pandas", reason="the study's event arrays need pandas (extra 'fit')")
    from wbt_ros.fitting.data.event_arrays import EventArrays
    from wbt_ros.fitting.data.study_data import load_events

    ev = EventArrays.from_log(load_events(STUDY))
    d = PR.decomposition(load_model(DEFAULT_MODEL), ev)
    gaps = [r["eu_gap"][0] for r in d["rows"]]
    assert max(gaps[:3]) < 0 < gaps[4]
    assert abs(gaps[3]) < 0.2 * min(abs(g) for g in gaps[:3])
    assert (
        d["authors_rows"] == 299
        and d["rows"][4]["eu_gap"] == policy_by_w_prev(load_model(DEFAULT_MODEL), BIN_VALUES)["eu_gap"]
    )
