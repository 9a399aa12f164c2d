"""Study CSV -> tidy event log, and `wbt convert`."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")
import pandas as pd  # noqa: E402 -- after the importorskip

from wbt_ros.cli import main
from wbt_ros.fitting.data.event_log import EventLogError, read_event_log
from wbt_ros.fitting.data.study_data import StudyDataError, load_events, load_study

FIXTURES = Path(__file__).parent / "fixtures"
STUDY_SMALL = FIXTURES / "study_small.csv"


def study_dir() -> Path | None:
    value = os.environ.get("WBT_STUDY_DATA")
    return Path(value) if value and (Path(value) / "main_survey_done.csv").is_file() else None


needs_study = pytest.mark.skipif(
    study_dir() is None, reason="study data not available: set $WBT_STUDY_DATA to the study2023 folder"
)


def test_study_layout_becomes_four_events_per_participant_in_ride_order():
    got = load_study(STUDY_SMALL)
    expected = read_event_log(FIXTURES / "study_small_expected_events.csv")
    pd.testing.assert_frame_equal(got, expected)


def test_folder_or_file_and_either_format_are_accepted(tmp_path):
    (tmp_path / "main_survey_done.csv").write_bytes(STUDY_SMALL.read_bytes())
    pd.testing.assert_frame_equal(load_study(tmp_path), load_study(STUDY_SMALL))
    tidy = FIXTURES / "study_small_expected_events.csv"
    pd.testing.assert_frame_equal(load_events(tidy), load_events(tmp_path))


def edited(tmp_path, line: int, column: str, value: str) -> Path:
    """The small study fixture with one cell changed (line numbers as in the file, header = 1)."""
    rows = STUDY_SMALL.read_text().splitlines()
    header = rows[0].split(",")
    cells = rows[line - 1].split(",")
    cells[header.index(column)] = value
    rows[line - 1] = ",".join(cells)
    path = tmp_path / "main_survey_done.csv"
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize(
    "line, column, value, words",
    [
        (3, "drive_name", "14x1", "drive_name must be 4 digits"),
        (4, "drive_name", "3220", "drive_name must be 4 digits with 0/1"),
        (5, "drive_index", "2", "drive_index must be 0 or 1"),
        (7, "drive_index", "0", "ride 0 already given on line 6"),
        (2, "3_trust2", "9", "3_trust2 must be on 1..7"),
        (7, "2_Intention", "2", "2_Intention must be 0 or 1"),
        (2, "1_total", "4.5", "1_total is 4.5 but the mean of Q1..Q7 is 4.0"),
    ],
)
def test_bad_study_row_names_file_and_line(tmp_path, line, column, value, words):
    path = edited(tmp_path, line, column, value)
    with pytest.raises(StudyDataError) as err:
        load_study(path)
    message = str(err.value)
    assert words in message
    assert message.startswith(f"{path}:{line}: "), message
    assert isinstance(err.value, EventLogError)


def test_participant_with_one_ride_is_rejected(tmp_path):
    rows = STUDY_SMALL.read_text().splitlines()
    path = tmp_path / "main_survey_done.csv"
    path.write_text("\n".join(rows[:-1]) + "\n")  # drop x9's second ride (line 7)
    with pytest.raises(StudyDataError, match=r":6: participant 'x9' has only ride \[0\]"):
        load_study(path)


def test_missing_study_file_is_one_line_error(tmp_path):
    with pytest.raises(StudyDataError, match="study file not found"):
        load_study(tmp_path)


def test_convert_writes_tidy_log_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "events.csv"
    assert main(["convert", "--data", str(STUDY_SMALL), "--out", str(out)]) == 0
    pd.testing.assert_frame_equal(read_event_log(out), load_study(STUDY_SMALL))
    before = out.read_text()
    assert main(["convert", "--data", str(STUDY_SMALL), "--out", str(out)]) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert out.read_text() == before
    assert main(["convert", "--data", str(FIXTURES / "events_small.csv"), "--out", str(out), "--force"]) == 0
    assert len(read_event_log(out)) == 7


def test_convert_bad_input_prints_one_line(tmp_path, capsys):
    code = main(["convert", "--data", str(FIXTURES / "events_bad_score.csv"), "--out", str(tmp_path / "e.csv")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "events_bad_score.csv:4: wellbeing must be on 1..7" in err
    assert not (tmp_path / "e.csv").exists()


def test_convert_without_data_says_how_to_give_it(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("WBT_STUDY_DATA", raising=False)
    assert main(["convert", "--out", str(tmp_path / "e.csv")]) == 2
    assert "--data PATH or set $WBT_STUDY_DATA" in capsys.readouterr().err


@needs_study
def test_study_has_1196_events_of_299_participants():
    df = load_study(study_dir())
    assert len(df) == 1196 and df["participant"].nunique() == 299
    assert (df.groupby("participant")["contributor"].apply(tuple) == ("robot", "scooter", "robot", "scooter")).all()
    assert df["intention"].notna().sum() == 598
    # the design: the robot's action is the same in both rides of a participant
    robot = df[df["contributor"] == "robot"]
    assert (robot.groupby("participant")["robot_action"].nunique() == 1).all()
    assert not df["participant"].str.startswith(" ").any()


@needs_study
def test_converted_study_log_reads_back_identical(tmp_path):
    out = tmp_path / "events.csv"
    assert main(["convert", "--data", str(study_dir()), "--out", str(out)]) == 0
    pd.testing.assert_frame_equal(read_event_log(out), load_study(study_dir()))


def test_missing_data_folder_is_one_line_cli_error(tmp_path, capsys):
    assert main(["convert", "--data", str(tmp_path / "nowhere"), "--out", str(tmp_path / "e.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "study file not found" in err
