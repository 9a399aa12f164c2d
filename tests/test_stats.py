"""The paper's significance tests: row selection on a hand-built log, and the study's figures."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")
pytest.importorskip("scipy", reason="scipy (optional group 'fit') is not installed")

from wbt_ros.cli import main
from wbt_ros.fitting.data.event_log import parse_event_log
from wbt_ros.fitting.paper.stats import format_table, paper_tests

FIXTURES = Path(__file__).parent / "fixtures"


def study_dir() -> Path | None:
    value = os.environ.get("WBT_STUDY_DATA")
    return Path(value) if value and (Path(value) / "main_survey_done.csv").is_file() else None


needs_study = pytest.mark.skipif(
    study_dir() is None, reason="study data not available: set $WBT_STUDY_DATA to the study2023 folder"
)

# Four participants, two rides each; numbers chosen so every group has >= 2 members.
LOG = """participant,event,contributor,robot_action,scooter_action,intention,wellbeing,trust
p1,0,robot,yield,,,6,5
p1,1,scooter,,yield,yield,7,7
p1,2,robot,yield,,,5,6
p1,3,scooter,,unyield,yield,3,2
p2,0,robot,unyield,,,2,3
p2,1,scooter,,unyield,unyield,4,5
p2,2,robot,unyield,,,3,3
p2,3,scooter,,yield,unyield,2,4
p3,0,robot,yield,,,7,6
p3,1,scooter,,yield,unyield,5,6
p3,2,robot,yield,,,4,5
p3,3,scooter,,unyield,unyield,6,4
p4,0,robot,unyield,,,1,2
p4,1,scooter,,unyield,yield,1,1
p4,2,robot,unyield,,,4,2
p4,3,scooter,,yield,yield,5,6
"""


def welch(a, b):
    """Welch's t and Welch-Satterthwaite df, written out independently of scipy."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    t = (a.mean() - b.mean()) / math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    return t, df


@pytest.fixture(scope="module")
def results():
    return {r.name: r for r in paper_tests(parse_event_log(LOG))}


def check(result, a, b):
    t, df = welch(a, b)
    assert (result.n_a, result.n_b) == (len(a), len(b))
    assert result.mean_a == pytest.approx(np.mean(a)) and result.mean_b == pytest.approx(np.mean(b))
    assert result.statistic == pytest.approx(t) and result.df == pytest.approx(df)


def test_wellbeing_by_robot_uses_wellbeing_after_robot_events(results):
    check(results["wellbeing_by_robot"], [6, 5, 7, 4], [2, 3, 1, 4])


def test_trust_by_scooter_uses_trust_after_scooter_events(results):
    check(results["trust_by_scooter"], [7, 4, 6, 6], [2, 5, 4, 1])


def test_intention_test_uses_wellbeing_before_the_scooter_event_one_sided(results):
    r = results["wellbeing_by_intention"]
    # the previous event's w of each scooter event, grouped by the intention stated before it
    check(r, [6, 5, 1, 4], [2, 3, 7, 4])
    assert r.alternative == "greater"
    from scipy import stats

    assert r.p_value == pytest.approx(stats.t.sf(r.statistic, r.df))


def test_alignment_tests_use_scores_after_scooter_events(results):
    # aligned: p1e1, p2e1, p3e3, p4e3; not aligned: p1e3, p2e3, p3e1, p4e1
    check(results["wellbeing_by_alignment"], [7, 4, 6, 5], [3, 2, 5, 1])
    check(results["trust_by_alignment"], [7, 5, 4, 6], [2, 4, 6, 1])


def test_correlation_uses_scooter_events(results):
    r = results["trust_wellbeing_corr"]
    w = [7, 3, 4, 2, 5, 6, 1, 5]
    t = [7, 2, 5, 4, 6, 4, 1, 6]
    assert r.n_a == 8 and r.df == 6
    assert r.statistic == pytest.approx(np.corrcoef(w, t)[0, 1])


def test_table_puts_ours_beside_the_papers(results):
    text = format_table(list(results.values()))
    assert "t(594.87) = 7.65" in text and "r(597) = 0.7058" in text
    assert "wellbeing_by_intention (1-sided)" in text


@needs_study
def test_study_figures_come_close_to_the_papers():
    from wbt_ros.fitting.data.study_data import load_study

    results = paper_tests(load_study(study_dir()))
    for r in results:
        if r.paper is None:
            continue
        assert abs(r.df - r.paper.df) < 2.0, r.name
        tol = 0.002 if r.kind == "pearson" else 0.15
        assert abs(r.statistic - r.paper.statistic) < tol, r.name
    by_name = {r.name: r for r in results}
    assert by_name["wellbeing_by_intention"].p_value == pytest.approx(0.02, abs=0.005)
    assert all(r.p_value < 1e-4 for r in results if r.name != "wellbeing_by_intention")


@needs_study
def test_wbt_stats_prints_table_and_writes_json(tmp_path, capsys):
    out = tmp_path / "stats.json"
    assert main(["stats", "--data", str(study_dir()), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "wellbeing_by_robot" in printed and "t(594.87) = 7.65" in printed
    doc = json.loads(out.read_text())
    assert doc["participants"] == 299 and len(doc["tests"]) == 6
    assert main(["stats", "--data", str(study_dir()), "--json", str(out)]) == 2
    assert "exists; pass --force" in capsys.readouterr().err
