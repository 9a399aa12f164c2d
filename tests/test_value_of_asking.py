"""The value of asking for the intention on a log (issue 32 item 4): per decision against a hand
enumeration on a tiny log, the rider-bootstrap summary, the report section and ``wbt policy --asking``."""

from __future__ import annotations

import numpy as np
import pytest

pd = pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")

from wbt_ros.cli import main  # noqa: E402
from wbt_ros.engine import CompiledModel  # noqa: E402
from wbt_ros.engine.kernels import T_OF_STATE, W_OF_STATE  # noqa: E402
from wbt_ros.fitting.data.event_log import ACTION_COLUMNS, COLUMNS, validate_events, write_event_log  # noqa: E402
from wbt_ros.fitting.off_policy.decisions import decisions_of  # noqa: E402
from wbt_ros.fitting.off_policy.value_of_asking import per_decision, summarise, value_of_asking  # noqa: E402
from wbt_ros.model.model_file import random_model  # noqa: E402

#: (participant, contributor, action, stated intention or None): two riders, three decisions
TINY = [
    ("a", "robot", 1, None),
    ("a", "scooter", 1, 0),
    ("a", "robot", 0, None),
    ("a", "scooter", 0, 1),
    ("b", "robot", 0, None),
    ("b", "scooter", 1, 1),
]


def _tiny_log() -> pd.DataFrame:
    rows, counter = [], {}
    for pid, who, action, intention in TINY:
        k = counter[pid] = counter.get(pid, -1) + 1
        robot = action if who == "robot" else None
        scooter = action if who == "scooter" else None
        rows.append((pid, k, who, robot, scooter, intention, 4.0, 4.0))
    df = pd.DataFrame(rows, columns=list(COLUMNS))  # the event log's columns (as study_data builds them)
    for c in ACTION_COLUMNS:
        df[c] = df[c].astype("Int64")
    return validate_events(df)


def _by_hand(cm: CompiledModel, u: np.ndarray):
    """Every decision's (uninformed action, informed action, realised value, expected value) by
    enumerating states and intentions with the model's own kernels, one rider at a time."""
    out = []
    for pid in ("a", "b"):
        b = cm.prior_wt.copy()
        for p, who, action, stated in TINY:
            if p != pid:
                continue
            if who == "robot":
                b = b @ cm.o_joint[action]
                continue
            p_i = [cm.intention_by_context[0, i] for i in (0, 1)]  # P(i | state), (36,) each

            def eu(belief, i):  # noqa: E306  EU of [unyield, yield] once the intention i is known
                return np.array([belief @ (cm.r_joint[a, int(i == a)] @ u) for a in (0, 1)])

            # uninformed: the intention summed out state by state
            eu_u = np.array([sum((b * p_i[i]) @ (cm.r_joint[a, int(i == a)] @ u) for i in (0, 1)) for a in (0, 1)])
            posts = [(b * p_i[i]).sum() for i in (0, 1)]
            informed = b * p_i[stated] / posts[stated]
            eu_i = eu(informed, stated)
            a_u, a_i = int(eu_u[1] >= eu_u[0]), int(eu_i[1] >= eu_i[0])
            expected = sum(posts[i] * eu(b * p_i[i] / posts[i], i).max() for i in (0, 1)) - eu_u.max()
            out.append((a_u, a_i, eu_i[a_i] - eu_i[a_u], expected))
            b = informed @ cm.r_joint[action, int(stated == action)]
    return out


@pytest.mark.parametrize("objective,u", [("wellbeing", W_OF_STATE), ("trust", T_OF_STATE)])
def test_per_decision_values_equal_a_hand_enumeration_on_a_tiny_log(objective, u):
    df = _tiny_log()
    dec, logged = decisions_of(df)
    changed_somewhere = False
    for seed in range(6):
        cm = CompiledModel.from_model(random_model(np.random.default_rng(seed), concentration=0.3))
        got = per_decision(cm, dec, logged, objective, 0.0)
        want = _by_hand(cm, u)
        assert list(got["uninformed"]) == [w[0] for w in want]
        assert list(got["informed"]) == [w[1] for w in want]
        np.testing.assert_allclose(got["realised_value"], [w[2] for w in want], rtol=0, atol=1e-12)
        np.testing.assert_allclose(got["expected_value"], [w[3] for w in want], rtol=0, atol=1e-12)
        assert (got["realised_value"] >= -1e-15).all() and (got["expected_value"] >= -1e-15).all()
        changed_somewhere |= bool(got["changed"].any())
    assert changed_somewhere, "no seed changed a recommendation: the comparison tested nothing"


def test_summary_means_are_over_stated_decisions_and_intervals_cover_them():
    rows = {
        "trip": np.array([0, 0, 1, 2, 2, 2]),
        "informed": np.array([0, 1, 1, 0, 1, 1]),
        "uninformed": np.array([1, 1, 1, 1, 1, 1]),
        "changed": np.array([1.0, 0, 0, 1, 0, 0]),
        "realised_value": np.array([0.3, 0, 0, 0.1, 0, 0]),
        "expected_value": np.array([0.05, 0.05, 0.1, 0.02, 0.02, 0.02]),
    }
    s = summarise(rows, 3, bootstrap=500, seed=1)
    assert s["changed_count"] == 2 and s["decisions"] == 6
    assert s["changed"]["mean"] == pytest.approx(2 / 6)
    assert s["realised_value"]["mean"] == pytest.approx(0.4 / 6)
    assert s["changed_value"]["mean"] == pytest.approx(0.2)  # over the two changed decisions
    assert s["expected_value"]["mean"] == pytest.approx(0.26 / 6)
    assert s["uninformed_yield_share"] == 1.0 and s["informed_yield_share"] == pytest.approx(4 / 6)
    for name in ("changed", "realised_value", "expected_value"):
        assert s[name]["ci_low"] <= s[name]["mean"] <= s[name]["ci_high"]
        assert s[name]["ci_low"] < s[name]["ci_high"]  # three riders who differ: a real spread


def test_a_log_without_stated_intentions_is_refused_in_one_line():
    df = _tiny_log()
    df["intention"] = pd.array([pd.NA] * len(df), dtype="Int64")
    with pytest.raises(ValueError, match="no scooter decision with a stated intention"):
        value_of_asking(df, random_model(np.random.default_rng(0)), (("wellbeing", 0.0),), 20)


def test_cli_policy_asking_writes_the_figure_and_refuses_to_overwrite(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    log = tmp_path / "tiny.csv"
    write_event_log(_tiny_log(), log)
    png = tmp_path / "ask.png"
    args = ["policy", "--asking", str(png), "--data", str(log), "--bootstrap", "50", "--yield-cost", "0.2"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "tradeoff C=0.2" in out and "3 of 3 decisions with a stated intention" in out
    assert png.stat().st_size > 0 and png.with_suffix(".csv").read_text().startswith("objective,statistic")
    assert main(args) == 2
    assert "exists; pass --force" in capsys.readouterr().err


def test_the_report_section_renders_the_runs_values(tmp_path):
    pytest.importorskip("matplotlib")
    from wbt_ros.fitting.report.value_of_asking_section import value_of_asking_part

    model = random_model(np.random.default_rng(2), concentration=0.3)
    text = value_of_asking_part(_tiny_log(), model, "m.yaml", tmp_path, "wbt report --seed 0", "figures", 0)
    assert text.startswith("## 10. The value of asking")
    assert "$" not in text.replace("$WBT_STUDY_DATA", "") and "never prompted" in text
    assert text.count("\n* ") == 3  # one finding per objective
    assert {p.name for p in tmp_path.iterdir()} == {
        "value_of_asking_study.png",
        "value_of_asking_study.csv",
        "value_of_asking_study.json",
    }
