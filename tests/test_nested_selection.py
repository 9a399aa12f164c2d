"""Nested selection: the inner selection never sees an outer test rider; its other rows are exactly
what ``wbt evaluate`` scores on the same folds; the CLI writes and refuses as documented."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")
pytest.importorskip("sklearn", reason="scikit-learn (optional group 'fit') is not installed")

from wbt_ros.fitting.crossval.folds import grouped_folds
from wbt_ros.fitting.data.event_arrays import EventArrays
from wbt_ros.fitting.data.synthetic import sample_event_log
from wbt_ros.fitting.estimators import families as FAM
from wbt_ros.fitting.evaluation.evaluate import EvaluationConfig, evaluate
from wbt_ros.fitting.selection import cpd_selection as SEL
from wbt_ros.fitting.selection import nested as NS
from wbt_ros.model import load_model
from wbt_ros.paths import DEFAULT_MODEL, SELECTED_MODEL

CFG = NS.NestedConfig(outer_folds=3, outer_repeats=1, inner_folds=2, inner_repeats=1, seed=4, bootstrap=50)


def few_candidates(spec):
    """Two priors and the parents dropped or not: enough for choices to differ, quick to fit."""
    return [
        FAM.Candidate("tabular", spec.parents, "bdeu", 20.0),
        FAM.Candidate("tabular", spec.parents, "bdeu", 2.0),
        FAM.Candidate("tabular", spec.parents[:1], "bdeu", 5.0),
    ]


@pytest.fixture(scope="module")
def log():
    return sample_event_log(load_model(DEFAULT_MODEL), 60, np.random.default_rng(2))


@pytest.fixture(scope="module")
def run(log):
    seen = []
    real = SEL.select

    def spy(ev, *args, **kwargs):
        seen.append(set(ev.participants))
        return real(ev, *args, **kwargs)

    NS.SEL.select = spy
    try:
        res = NS.nested_selection(log, CFG, SEL.choices_from_model(load_model(SELECTED_MODEL)), few_candidates)
    finally:
        NS.SEL.select = real
    return res, seen


def test_the_inner_selection_sees_only_the_outer_training_riders(log, run):
    res, seen = run
    ev = EventArrays.from_log(log)
    fold = grouped_folds(ev.n_groups, CFG.outer_folds, np.random.default_rng(CFG.seed))
    assert len(seen) == CFG.outer_folds
    for f, riders in enumerate(seen):
        assert riders == {p for g, p in enumerate(ev.participants) if fold[g] != f}
    assert len(res["choices"]) == len(NS.RULES) * CFG.outer_folds
    for per_cpd in res["spread"].values():
        assert sum(n for s in per_cpd.values() for n in s["counts"].values()) == 7 * CFG.outer_folds


def test_the_other_rows_are_what_wbt_evaluate_scores_on_the_same_folds(log, run):
    """One outer repeat with the same seed: the same folds as `wbt evaluate`'s first repeat."""
    res, _ = run
    shipped = SEL.choices_from_model(load_model(SELECTED_MODEL))
    want = evaluate(
        log, EvaluationConfig(folds=CFG.outer_folds, repeats=1, seed=CFG.seed, selected=shipped, progress=False)
    )
    m = res["models"]
    for target in ("wellbeing", "trust", "intention"):
        got = {
            "paper DBN": m["paper DBN"][target]["log_loss"],
            "logistic": m["logistic"][target]["log_loss"],
            "optimistic": m["selected (not nested, optimistic)"][target]["log_loss"],
        }
        assert got["paper DBN"] == pytest.approx(want["one_step"][target]["log_loss"]["mean"], abs=1e-9)
        assert got["logistic"] == pytest.approx(
            want["baselines"]["logistic"]["one_step"][target]["log_loss"]["mean"], abs=1e-9
        )
        assert got["optimistic"] == pytest.approx(want["selected"]["one_step"][target]["log_loss"]["mean"], abs=1e-9)
    assert m["persistence"]["intention"]["log_loss"] == pytest.approx(
        want["baselines"]["persistence"]["one_step"]["intention"]["log_loss"]["mean"], abs=1e-9
    )


def test_claims_are_paired_differences_with_rider_intervals(run):
    res, _ = run
    rows = {(c["target"], c["model"], c["baseline"]): c for c in res["claims"]}
    pairs = [(t, b) for t, bases in NS.BASELINES.items() for b in bases]
    assert {(c["target"], c["baseline"]) for c in res["claims"]} == set(pairs)
    for (target, base), rule in zip(pairs, ["best", "toward paper"] * len(pairs)):
        name = NS.nested_name(rule)
        c = rows[(target, name, base)]
        a, b = res["models"][name][target], res["models"][base][target]
        assert c["difference"] == pytest.approx(a["log_loss"] - b["log_loss"], abs=1e-12)
        assert c["ci_low"] <= c["difference"] <= c["ci_high"]
        assert c["beats_baseline"] == (c["ci_high"] < 0) and c["verdict"] == NS.claim_verdict(c)
    json.dumps(res)
    assert any("nested selection" in line for line in NS.summary_lines(res))


@pytest.mark.parametrize(
    "field,value", [("outer_folds", 1), ("inner_repeats", 0), ("outer_repeats", 101), ("bootstrap", 5)]
)
def test_bad_settings_are_refused_with_the_setting_named(field, value):
    from dataclasses import replace

    with pytest.raises(ValueError, match=field):
        NS.nested_selection(None, replace(CFG, **{field: value}))


def test_wbt_select_nested_writes_json_and_refuses_to_overwrite(tmp_path, log, capsys):
    """The real command over its whole candidate space (2 x 1 inner, 2 x 1 outer folds: ~9 s)."""
    from wbt_ros.cli import main
    from wbt_ros.fitting.data.event_log import write_event_log

    small = log[log["participant"].isin(log["participant"].unique()[:30])]
    path = tmp_path / "events.csv"
    write_event_log(small, path)
    out, nested = tmp_path / "m.yaml", tmp_path / "nested.json"
    argv = ["select", "--data", str(path), "--out", str(out), "--folds", "2", "--repeats", "1"]
    assert main([*argv, "--nested", str(nested), "--outer-folds", "2", "--outer-repeats", "1"]) == 0
    doc = json.loads(nested.read_text())
    assert doc["meta"]["outer_folds"] == 2 and "--nested" in doc["meta"]["command"]
    assert doc["meta"]["inner_tolerance"] == [SEL.FIT_TOL]  # what every inner selection reported
    assert "selected (nested) - logistic, wellbeing" in capsys.readouterr().out
    assert main([*argv, "--nested", str(nested)]) == 2  # outputs exist: refused
    assert "exists" in capsys.readouterr().err


def test_the_rule_toward_the_paper_keeps_its_cpd_unless_the_best_is_clearly_better():
    from wbt_ros.model.definition import CPDSpec

    spec = CPDSpec("t[k]", ("t[k-1]",))
    paper = SEL.paper_candidate("o_dbn", spec)
    other = FAM.Candidate("tabular", (), "bdeu", 5.0)
    sd = 2.0 / (2 * NS.Z95)  # percentile spread 2 nats

    def selection(gain):
        scores = [(other, -100.0 + gain, -101.0 + gain, -99.0 + gain), (paper, -100.0, -101.0, -99.0)]
        return {"cpds": [SEL.CPDSelection("o_dbn", spec, scores, other, paper, "cpd", None)]}

    assert NS.toward_paper_rule(selection(0.5 * sd))["o_dbn/t[k]"] == paper
    assert NS.toward_paper_rule(selection(1.5 * sd))["o_dbn/t[k]"] == other
    assert NS.best_rule(selection(0.5 * sd))["o_dbn/t[k]"] == other


def test_the_report_leads_section_7_with_the_nested_rows_and_says_what_is_missed(run):
    from wbt_ros.fitting.report.science_text import nested_lines

    res, _ = run
    text = "\n".join(nested_lines(res, "figures"))
    assert "nested cross-validation (the headline)" in text and "$" not in text
    for c in res["claims"]:
        if c["model"] in ("selected (nested)", *NS.FIXED_MODELS):  # every baseline's row
            assert f"{c['difference']:+.4f} [{c['ci_low']:+.4f}, {c['ci_high']:+.4f}] | {NS.claim_verdict(c)}" in text
        if c["model"] == "selected (nested)" and (c["target"], c["baseline"]) in NS.CLAIMS:
            assert f"{c['target']} {NS.claim_verdict(c)} ({c['difference']:+.4f}" in text
    assert nested_lines(None, "figures") == []


def test_a_rerun_with_the_same_seeds_gives_the_same_json_except_its_timing(log, run):
    """What `wbt report --nested` relies on to stay byte-identical (it writes the JSON without timings)."""
    res, _ = run
    real = SEL.select
    again = NS.nested_selection(log, CFG, SEL.choices_from_model(load_model(SELECTED_MODEL)), few_candidates)
    assert SEL.select is real

    from wbt_ros.fitting.report.reproduction import VOLATILE_META

    def stable(doc):
        meta = {k: v for k, v in doc["meta"].items() if k not in VOLATILE_META and not k.startswith("seconds")}
        return json.dumps({**doc, "meta": meta})

    assert stable(again) == stable(res)
