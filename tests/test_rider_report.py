"""Section 9 of ``wbt report`` (per-rider personalisation): rendered from the run's values,
the same bytes on a re-run with the same seed, and a one-line refusal on a log of another shape."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pandas")
pytest.importorskip("matplotlib")

from wbt_ros.fitting.data.synthetic import sample_event_log  # noqa: E402
from wbt_ros.fitting.report.personalisation_section import personalisation_part  # noqa: E402
from wbt_ros.model import load_model  # noqa: E402
from wbt_ros.paths import DEFAULT_MODEL  # noqa: E402


def test_the_section_is_the_runs_values_and_the_same_bytes_on_a_rerun(tmp_path, monkeypatch):
    from wbt_ros.fitting.report import personalisation_section as section

    monkeypatch.setattr(section, "FOLDS", 2)
    monkeypatch.setattr(section, "INNER_FOLDS", 2)
    monkeypatch.setattr(section, "BOOTSTRAP", 50)
    df = sample_event_log(load_model(DEFAULT_MODEL), 24, np.random.default_rng(0))
    texts, files = [], []
    for run in range(2):
        out = tmp_path / f"run{run}"
        out.mkdir()
        texts.append(personalisation_part(df, out, "wbt report --seed 3", "figures", 3))
        files.append({p.name: p.read_bytes() for p in sorted(out.iterdir())})
    assert texts[0] == texts[1] and files[0] == files[1]
    text = texts[0]
    assert text.startswith("## 9. Per-rider personalisation")
    assert "Held out by rider (2 folds, seed 3)" in text and "(50 resamples)" in text
    for row in ("| population |", "| personalised_observed |", "| personalised_measured |", "| persistence |"):
        assert row in text
    assert "$" not in text.replace("$$", "").replace('"$WBT_STUDY_DATA"', "")
    assert sorted(files[0]) == ["personalisation_study.csv", "personalisation_study.json", "personalisation_study.png"]


def test_a_log_of_another_shape_gives_a_one_line_reason(tmp_path):
    df = sample_event_log(load_model(DEFAULT_MODEL), 6, np.random.default_rng(1), sequence=("robot", "scooter"))
    text = personalisation_part(df, tmp_path, "wbt report", "figures", 0)
    assert "Not possible on this data: rider s00000" in text
    assert list(tmp_path.iterdir()) == []
