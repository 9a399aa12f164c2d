"""Parameter estimation: pgmpy vs the project's counts, hand-checked values, `wbt fit`, the shipped model."""

from __future__ import annotations

import argparse
import hashlib
import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")
pytest.importorskip("pgmpy", reason="pgmpy (optional group 'fit') is not installed")

from wbt_ros.cli import main
from wbt_ros.fitting.data.event_log import read_event_log
from wbt_ros.fitting.estimators.fit import fit_counts, fit_model, log_likelihood
from wbt_ros.fitting.estimators.transitions import training_tables
from wbt_ros.model import load_model
from wbt_ros.model.definition import SECTIONS
from wbt_ros.paths import DEFAULT_MODEL

FIXTURES = Path(__file__).parent / "fixtures"
SMALL = FIXTURES / "events_small.csv"


def study_dir() -> Path | None:
    value = os.environ.get("WBT_STUDY_DATA")
    return Path(value) if value and (Path(value) / "main_survey_done.csv").is_file() else None


needs_study = pytest.mark.skipif(
    study_dir() is None, reason="study data not available: set $WBT_STUDY_DATA to the study2023 folder"
)


def fitted_pairs(a, b):
    for section, specs in SECTIONS.items():
        for spec in specs:
            if spec.fitted:
                yield section, spec, a.cpds[section][spec.variable], b.cpds[section][spec.variable]


@pytest.fixture(scope="module")
def small():
    return read_event_log(SMALL)


@pytest.mark.parametrize(
    "prior, kwargs",
    [("dirichlet", {"alpha": 1.0}), ("dirichlet", {"alpha": 0.37}), ("bdeu", {"ess": 20.0}), ("bdeu", {"ess": 3.5})],
)
def test_pgmpy_and_counts_agree_on_every_cpd(small, prior, kwargs):
    tables = training_tables(small)
    ours = fit_counts(small, prior=prior, tables=tables, **kwargs)
    theirs = fit_model(small, prior=prior, tables=tables, **kwargs)
    for section, spec, a, b in fitted_pairs(ours, theirs):
        assert a.shape == spec.tensor_shape
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=f"{section}/{spec.variable}")


def test_dirichlet_values_by_hand(small):
    model = fit_counts(small, prior="dirichlet", alpha=1.0)
    # initial t[k-1]: first-measurement trust bins 4 (a1) and 0 (b2); (N + 1) / (2 + 6)
    assert model.tensor("initial", "t[k-1]").tolist() == pytest.approx([2 / 8, 1 / 8, 1 / 8, 1 / 8, 2 / 8, 1 / 8])
    # o_dbn t[k] | t[k-1]: one transition 5 -> 2; unseen previous states stay uniform
    t = model.tensor("o_dbn", "t[k]")
    assert t[:, 5].tolist() == pytest.approx([1 / 7, 1 / 7, 2 / 7, 1 / 7, 1 / 7, 1 / 7])
    assert t[:, 0].tolist() == pytest.approx([1 / 6] * 6)


def test_bdeu_spreads_ess_over_the_table(small):
    model = fit_counts(small, prior="bdeu", ess=20.0)
    # i[k] | w[k-1]: 2 x 6 cells -> 20/12 each. w[k-1]=3 saw i=1 and i=0; w[k-1]=1 saw i=1 once.
    i = model.tensor("r_dbn", "i[k]")
    assert i[:, 3].tolist() == pytest.approx([0.5, 0.5])
    assert i[1, 1] == pytest.approx((1 + 20 / 12) / (1 + 20 / 6))


def test_state_order_matches_model_index_when_states_never_occur(small):
    """pgmpy sorts parents and only knows observed states unless told; a mix-up would move mass."""
    model = fit_model(small, prior="dirichlet", alpha=1.0)
    w = model.tensor("r_dbn", "w[k]")  # (w[k], w[k-1], al[k], t[k]); one row: w 3 -> 4 with al 1, t 5
    assert w.shape == (6, 6, 2, 6)
    column = w[:, 3, 1, 5]
    assert column.argmax() == 4 and column[4] == pytest.approx(2 / 7)
    others = np.delete(w.reshape(6, -1), np.ravel_multi_index((3, 1, 5), (6, 2, 6)), axis=1)
    np.testing.assert_allclose(others, 1 / 6)


def test_wrong_prior_arguments_are_refused(small):
    with pytest.raises(ValueError, match="prior must be one of"):
        fit_counts(small, prior="k2")
    with pytest.raises(ValueError, match="ess applies to the bdeu prior"):
        fit_model(small, prior="dirichlet", ess=5)
    with pytest.raises(ValueError, match="positive"):
        fit_counts(small, prior="dirichlet", alpha=0.0)


def test_log_likelihood_is_sum_of_log_cpd_entries(small):
    model = fit_counts(small, prior="dirichlet", alpha=1.0)
    ll = log_likelihood(model, small)
    assert ll.rows["o_dbn/t[k]"] == 1
    assert ll.by_cpd["o_dbn/t[k]"] == pytest.approx(np.log(2 / 7))
    assert ll.by_cpd["initial/t[k-1]"] == pytest.approx(2 * np.log(2 / 8))
    assert ll.total == pytest.approx(sum(ll.by_cpd.values()))
    assert ll.total == pytest.approx(sum(ll.by_section.values()))
    # a model fitted on the data scores the data at least as well as one with a flatter prior
    flatter = fit_counts(small, prior="dirichlet", alpha=50.0)
    assert log_likelihood(flatter, small).total < ll.total


def test_wbt_fit_writes_valid_model_with_provenance(tmp_path, capsys):
    out = tmp_path / "model.yaml"
    code = main(["fit", "--data", str(SMALL), "--out", str(out), "--prior", "dirichlet", "--alpha", "0.5"])
    assert code == 0, capsys.readouterr().err
    model = load_model(out)
    meta = model.metadata
    assert meta["command"].startswith("wbt fit --data ") and "--alpha 0.5" in meta["command"]
    assert meta["prior"] == {"type": "dirichlet", "alpha": 0.5}
    assert meta["data"]["file"] == "events_small.csv"
    assert meta["data"]["sha256"] == hashlib.sha256(SMALL.read_bytes()).hexdigest()
    assert meta["data"]["participants"] == 2 and meta["transitions"]["r_dbn"] == 1
    assert {"wbt_ros", "pgmpy"} <= set(meta["versions"]) and meta["date"]
    expected = fit_counts(read_event_log(SMALL), prior="dirichlet", alpha=0.5)
    for _section, _spec, a, b in fitted_pairs(model, expected):
        np.testing.assert_allclose(a, b, atol=1e-12)
    # refuses to overwrite, then --force replaces
    assert main(["fit", "--data", str(SMALL), "--out", str(out)]) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert main(["fit", "--data", str(SMALL), "--out", str(out), "--force"]) == 0
    assert load_model(out).metadata["prior"] == {"type": "bdeu", "equivalent_sample_size": 20.0}


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--prior", "bdeu", "--alpha", "1"], "--alpha goes with --prior dirichlet"),
        (["--prior", "dirichlet", "--ess", "1"], "--ess goes with --prior bdeu"),
        (["--prior", "dirichlet", "--alpha", "-1"], "--alpha must be a positive number"),
    ],
)
def test_wbt_fit_refuses_inconsistent_prior_options(tmp_path, capsys, argv, words):
    out = tmp_path / "m.yaml"
    assert main(["fit", "--data", str(SMALL), "--out", str(out), *argv]) == 2
    assert words in capsys.readouterr().err
    assert not out.exists()


def test_wbt_fit_bad_log_is_one_line(tmp_path, capsys):
    assert main(["fit", "--data", str(FIXTURES / "events_bad_order.csv"), "--out", str(tmp_path / "m.yaml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "events_bad_order.csv:4:" in err


@needs_study
def test_shipped_default_model_is_reproduced_by_fitting_the_study():
    """params/default_model.yaml must be what `wbt fit` gives on the study data (not stale)."""
    from wbt_ros.fitting.data.study_data import load_study

    shipped = load_model(DEFAULT_MODEL)
    meta = shipped.metadata
    csv = study_dir() / "main_survey_done.csv"
    assert meta["data"]["sha256"] == hashlib.sha256(csv.read_bytes()).hexdigest()
    assert meta["prior"] == {"type": "bdeu", "equivalent_sample_size": 20.0}
    refit = fit_counts(load_study(study_dir()), prior="bdeu", ess=20.0)
    for section, spec, a, b in fitted_pairs(shipped, refit):
        np.testing.assert_allclose(a, b, atol=1e-12, err_msg=f"{section}/{spec.variable}")
    assert meta["transitions"] == {"initial": 299, "r_dbn": 598, "o_dbn": 299, "r_dbn_wO": 299, "o_dbn_wO": 598}


@needs_study
def test_pgmpy_and_counts_agree_on_the_study():
    from wbt_ros.fitting.data.study_data import load_study

    df = load_study(study_dir())
    tables = training_tables(df)
    for prior, kw in (("bdeu", {"ess": 20.0}), ("dirichlet", {"alpha": 1.0})):
        for section, spec, a, b in fitted_pairs(
            fit_counts(df, prior, tables=tables, **kw), fit_model(df, prior, tables=tables, **kw)
        ):
            np.testing.assert_allclose(a, b, atol=1e-12, err_msg=f"{prior} {section}/{spec.variable}")


@needs_study
def test_study_model_shows_the_papers_effects():
    """Sanity of the fit, not tuning: aligned scooter actions raise w, robot yields raise w."""
    model = load_model(DEFAULT_MODEL)
    values = np.linspace(0, 1, 6)
    w = model.tensor("r_dbn", "w[k]")  # (w[k], w[k-1], al, t[k])
    mean_w = np.einsum("i,i...->...", values, w)  # E[w[k]] per (w[k-1], al, t[k])
    assert mean_w[3, 1, 4] > mean_w[3, 0, 4]  # aligned > not aligned, mid w and high trust
    wo = model.tensor("r_dbn", "wO[k]")  # (wO[k], wO[k-1], aR)
    mean_wo = np.einsum("i,i...->...", values, wo)
    assert (mean_wo[2:5, 1] > mean_wo[2:5, 0]).all()  # yielding raises the other's well-being


def test_authors_proxy_tables_are_read_by_hand():
    from wbt_ros.fitting.estimators.transitions import proxy_other_tables

    initial, r_other, o_other = proxy_other_tables(FIXTURES / "swap_small.csv")
    # ror_ow0, ror_ow1, ror_ow2 -> bins: (5, 6, 7) -> (3, 4, 5); (1, 1, 4.5) -> (0, 0, 3); (5, 6, 2) -> (3, 4, 0)
    assert initial["wO[k-1]"].tolist() == [3, 0, 3]
    assert r_other.astype(int).values.tolist() == [[3, 1, 4], [0, 0, 0], [3, 1, 4]]
    assert o_other.astype(int).values.tolist() == [[4, 5], [0, 3], [4, 0]]


def test_compare_with_proxy_reports_identical_tables_as_zero_distance(tmp_path, small):
    """Our role-swap rows written as a proxy file must agree with themselves exactly."""
    from wbt_ros.fitting.estimators.transitions import compare_other_wellbeing

    # events_small: initial wO bins (3, 0); r_other (4, aR 0, 1); o_other has 3 rows -> only the
    # R-DBN table can be written as one proxy row per participant; use it and check the counts
    swap = tmp_path / "swap.csv"
    swap.write_text(",a_1,oa_2,ow_0,ow_1,ow_2,diff,ror_ow0,ror_ow1,ror_ow2\n0,0,0,6,3,7,0,6,3,7\n")
    r = {a.section: a for a in compare_other_wellbeing(small, swap)}
    assert r["r_dbn"].rows_ours == r["r_dbn"].rows_authors == 1
    assert r["r_dbn"].mean_tv_distance == 0.0 and r["r_dbn"].count_mismatch == 0.0
    assert r["r_dbn"].mean_expected_gap == 0.0
    assert r["initial"].rows_ours == 2 and r["initial"].rows_authors == 1


@needs_study
def test_role_swap_wo_tables_agree_with_authors_proxy():
    from wbt_ros.fitting.data.study_data import load_study
    from wbt_ros.fitting.estimators.transitions import compare_other_wellbeing

    got = {a.section: a for a in compare_other_wellbeing(load_study(study_dir()), study_dir())}
    r = got["r_dbn"]
    assert r.rows_ours == r.rows_authors == 299
    # same construction; the authors resample riders (with replacement), so counts differ a little
    assert r.count_mismatch < 0.15 and r.mean_tv_distance < 0.25 and r.mean_expected_gap < 0.1
    assert got["o_dbn"].rows_ours == 598 and got["o_dbn"].rows_authors == 299


def test_prior_cross_validation_scores_each_held_out_participant_group():
    from wbt_ros.fitting.estimators.fit import prior_cross_validation

    df = read_event_log(FIXTURES / "study_small_expected_events.csv")  # 3 riders
    got = prior_cross_validation(df, (("dirichlet", 1.0), ("bdeu", 20.0)), folds=3, repeats=1, seed=0)
    for (prior, value), total in got.items():
        kw = {"alpha": value} if prior == "dirichlet" else {"ess": value}
        expected = 0.0
        for rider in df["participant"].unique():  # 3 folds of 3 riders = leave one out
            train = df[df["participant"] != rider]
            expected += log_likelihood(fit_counts(train, prior, **kw), df[df["participant"] == rider]).total
        assert total == pytest.approx(expected)


def test_tables_without_rows_fall_back_to_the_prior():
    from wbt_ros.fitting.data.event_log import parse_event_log

    one_event = parse_event_log(
        "participant,event,contributor,robot_action,scooter_action,intention,wellbeing,trust\na,0,robot,yield,,,5,6\n"
    )
    model = fit_model(one_event, prior="bdeu", ess=20.0)
    np.testing.assert_allclose(model.tensor("r_dbn", "w[k]"), 1 / 6)  # no transitions at all
    t0 = model.tensor("initial", "t[k-1]")  # one first measurement: trust 6 -> bin 4
    assert t0.argmax() == 4 and t0[4] == pytest.approx((1 + 20 / 6) / (1 + 20))


@pytest.mark.parametrize("command", ["fit", "evaluate", "stats"])
def test_an_event_log_with_a_header_and_no_events_is_an_error_and_writes_nothing(command, tmp_path, capsys):
    """Fitting zero events would write an all-uniform 'fitted' model that loads fine."""
    log = tmp_path / "empty.csv"
    log.write_text(SMALL.read_text().splitlines()[0] + "\n")
    args = [command, "--data", str(log)] + (["--out", str(tmp_path / "m.yaml")] if command == "fit" else [])
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{log}: no events (only a header)" in err
    assert not (tmp_path / "m.yaml").exists()


def test_provenance_names_data_read_through_the_variable_by_the_variable(tmp_path, capsys, monkeypatch):
    """No --data: the recorded command says "$WBT_STUDY_DATA", so it runs on another machine too;
    a path given is recorded shell-quoted."""
    from wbt_ros.cli.common import data_in_command

    monkeypatch.setenv("WBT_STUDY_DATA", str(SMALL))
    out = tmp_path / "model.yaml"
    assert main(["fit", "--out", str(out), "--prior", "bdeu"]) == 0, capsys.readouterr().err
    assert load_model(out).metadata["command"].startswith('wbt fit --data "$WBT_STUDY_DATA" --out ')
    assert data_in_command(argparse.Namespace(data="my data"), Path("/x/my data")) == "'/x/my data'"
    assert data_in_command(argparse.Namespace(data=None), SMALL) == '"$WBT_STUDY_DATA"'
