"""The nested selection's speed-ups change nothing they should not: the outer selections in worker
processes give the same result as in one process, a shared fit is the fit it replaces, the
tolerance's effect stays below what any choice depends on, and a tie is called a tie."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")
pytest.importorskip("sklearn", reason="scikit-learn (optional group 'fit') is not installed")

from wbt_ros.fitting.data.event_arrays import EventArrays
from wbt_ros.fitting.data.synthetic import sample_event_log
from wbt_ros.fitting.estimators import families as FAM
from wbt_ros.fitting.estimators.family_tables import FitCache, fit_tables
from wbt_ros.fitting.selection import cpd_selection as SEL
from wbt_ros.fitting.selection import nested as NS
from wbt_ros.fitting.selection import outer_runs as OR
from wbt_ros.model import load_model
from wbt_ros.model.definition import CPDSpec
from wbt_ros.paths import DEFAULT_MODEL, SELECTED_MODEL

CFG = NS.NestedConfig(outer_folds=3, outer_repeats=2, inner_folds=2, inner_repeats=1, seed=3, bootstrap=50)
SPEC = CPDSpec("t[k]", ("t[k-1]",))


def some_candidates(spec):
    """Tabular and parametric candidates (sticky, its shrunk form sharing the inner fit), and the
    logit families on the wide parents (one penalty; the pooled fit shared by both networks)."""
    out = [FAM.Candidate("tabular", spec.parents, "bdeu", 20.0), FAM.Candidate("tabular", (), "bdeu", 5.0)]
    out += FAM.logit_candidates(SEL.section_of(spec), spec.variable, penalties=(1.0,))
    if FAM.stay_parent(spec) in spec.parents:
        out += [
            FAM.Candidate("sticky", spec.parents, "l2", FAM.SHRINK_INNER_LAM),
            FAM.Candidate("shrunk_sticky", spec.parents, "column", 10.0),
        ]
    return out


@pytest.fixture(scope="module")
def log():
    return sample_event_log(load_model(DEFAULT_MODEL), 45, np.random.default_rng(5))


@pytest.fixture(scope="module")
def shipped():
    return SEL.choices_from_model(load_model(SELECTED_MODEL))


@pytest.fixture(scope="module")
def one_process(log, shipped):
    """The small nested run in one process at the default tolerance (two tests compare with it)."""
    return NS.nested_selection(log, CFG, shipped, some_candidates)


def _key(res):
    return res["choices"], res["models"], res["claims"]


def test_two_worker_processes_give_exactly_the_one_process_result(log, shipped, one_process):
    from dataclasses import replace

    one = one_process
    two = NS.nested_selection(log, replace(CFG, processes=2), shipped, some_candidates)
    assert _key(one) == _key(two)  # bit for bit: floats compared exactly, computed the same way
    assert any("logit" in str(label) for row in one["choices"] for label in row.values())  # the wide space took part
    assert two["meta"]["processes"] == 2 and two["meta"]["cpu_seconds"] > 0
    assert len(two["meta"]["load_average"]) == 3
    assert any(line.startswith("took ") and "load average" in line for line in NS.summary_lines(two))


def test_a_shared_fit_is_the_fit_it_replaces(log):
    ev = EventArrays.from_log(log)
    layout, train, _ = SEL.fold_counts(ev, 2, 2, 0)
    counts = train[:, layout.bounds("o", SPEC)]
    sticky = FAM.Candidate("sticky", SPEC.parents, "l2", FAM.SHRINK_INNER_LAM)
    shrunk = FAM.Candidate("shrunk_sticky", SPEC.parents, "column", 10.0)
    cache = FitCache(tol=1e-10)
    fit_tables(counts, SPEC, sticky, cache=cache)
    shared, _ = fit_tables(counts, SPEC, shrunk, cache=cache)
    assert cache.hits == 1  # the shrunk candidate's inner fit came from the cache
    fresh, _ = fit_tables(counts, SPEC, shrunk)
    np.testing.assert_allclose(shared, fresh, atol=1e-9)
    with pytest.raises(ValueError, match="two different sets of counts"):
        fit_tables(counts + 1.0, SPEC, sticky, cache=cache)


def test_the_selection_tolerance_moves_no_choice_and_no_score_by_a_thousandth(log):
    ev = EventArrays.from_log(log)
    loose = SEL.select(ev, 2, 2, 0, some_candidates)
    tight = SEL.select(ev, 2, 2, 0, some_candidates, tol=1e-12)
    assert SEL.choices_of(loose) == SEL.choices_of(tight)
    for a, b in zip(loose["cpds"], tight["cpds"]):
        # by candidate: two candidates whose scores agree to ~1e-9 may swap places in the ranking
        tight_scores = {cb: mb for cb, mb, _, _ in b.scores}
        assert {ca for ca, _, _, _ in a.scores} == set(tight_scores)
        for ca, ma, _, _ in a.scores:
            assert abs(ma - tight_scores[ca]) <= 1e-3 * abs(tight_scores[ca])


def test_the_process_count_is_bounded():
    with pytest.raises(ValueError, match="processes"):
        OR.run_all([], NS.RULES, processes=0)
    assert "processes" in (NS.NestedConfig(processes=65).problem() or "")


def test_the_inner_fit_tolerance_is_bounded_and_is_what_the_inner_selections_ran_at(log, shipped, one_process):
    """``NestedConfig.tol`` (bench_nested.py --tolerances --nested) is refused outside [1e-14, 1e-3];
    inside, it is the tolerance every outer fold's selection reports it ran at, and it changes
    nothing the inner selections do not feed: the paper's DBN, the optimistic refit, the baselines."""
    from dataclasses import replace

    assert "tol" in (NS.NestedConfig(tol=1e-2).problem() or "")
    assert "tol" in (NS.NestedConfig(tol=0.0).problem() or "")
    with pytest.raises(ValueError, match="tol"):
        NS.nested_selection(log, replace(CFG, tol=1e-2))
    default = one_process
    loose = NS.nested_selection(log, replace(CFG, tol=1e-4), shipped, some_candidates)
    assert default["meta"]["inner_tolerance"] == [SEL.FIT_TOL]
    assert loose["meta"]["inner_tolerance"] == [1e-4]
    fixed = [m for m in default["models"] if not m.startswith(NS.NESTED)]
    assert NS.OPTIMISTIC in fixed and "paper DBN" in fixed and "logistic" in fixed
    assert {m: loose["models"][m] for m in fixed} == {m: default["models"][m] for m in fixed}


@pytest.mark.parametrize(
    "low,high,verdict", [(-0.03, -0.001, "better"), (-0.01, 0.01, "tie"), (0.002, 0.04, "worse"), (-0.02, 0.0, "tie")]
)
def test_an_interval_spanning_zero_is_a_tie_whatever_the_sign(low, high, verdict):
    assert NS.claim_verdict({"ci_low": low, "ci_high": high, "difference": (low + high) / 2}) == verdict
