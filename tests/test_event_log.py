"""The tidy event log: reading, validating, writing, and the transition tables built from it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")
import pandas as pd  # noqa: E402 -- after the importorskip

from wbt_ros.fitting.data.event_log import (
    COLUMNS,
    EventLogError,
    format_event_log,
    parse_event_log,
    read_event_log,
    validate_events,
    write_event_log,
)
from wbt_ros.fitting.estimators.transitions import (
    count_tensor,
    initial_states,
    o_other_transitions,
    o_transitions,
    r_other_transitions,
    r_transitions,
    training_tables,
)
from wbt_ros.model.definition import SECTIONS

FIXTURES = Path(__file__).parent / "fixtures"
SMALL = FIXTURES / "events_small.csv"
HEADER = ",".join(COLUMNS)


def spec(section, variable):
    return next(s for s in SECTIONS[section] if s.variable == variable)


def test_reads_documented_columns_and_dtypes():
    df = read_event_log(SMALL)
    assert list(df.columns) == list(COLUMNS)
    assert len(df) == 7
    assert df["event"].dtype == np.int64
    for col in ("robot_action", "scooter_action", "intention"):
        assert str(df[col].dtype) == "Int64"
    assert df.loc[0, "robot_action"] == 1 and pd.isna(df.loc[0, "scooter_action"])
    assert df.loc[2, "robot_action"] == 0
    assert pd.isna(df.loc[5, "intention"])  # b2 event 1: intention not asked
    assert np.isnan(df.loc[3, "trust"]) and df.loc[5, "wellbeing"] == 4.5


@pytest.mark.parametrize(
    "fixture, line, words",
    [
        ("events_bad_action.csv", 3, "scooter_action must be yield, unyield or empty"),
        ("events_bad_order.csv", 4, "event 3, expected 2"),
        ("events_bad_score.csv", 4, "wellbeing must be on 1..7"),
    ],
)
def test_bad_fixture_row_names_file_and_line(fixture, line, words):
    path = FIXTURES / fixture
    with pytest.raises(EventLogError) as err:
        read_event_log(path)
    message = str(err.value)
    assert message.startswith(f"{path}:{line}: ")
    assert words in message
    assert "\n" not in message


@pytest.mark.parametrize(
    "row, words",
    [
        ("a1,0,robot,,,,5,6", "robot event without robot_action"),
        ("a1,0,robot,yield,yield,,5,6", "robot event must leave scooter_action empty"),
        ("a1,0,robot,yield,,yield,5,6", "robot event must leave intention empty"),
        ("a1,0,scooter,yield,,,5,6", "scooter event without scooter_action"),
        ("a1,0,bus,yield,,,5,6", "contributor must be robot or scooter"),
        ("a1,x,robot,yield,,,5,6", "event must be a non-negative integer"),
        ("a1,0,robot,yield,,,five,6", "wellbeing must be a number"),
        ("a1,0,robot,yield,,,5,0.5", "trust must be on 1..7"),
        ("a1,0,robot,yield,,,5", "7 fields, expected 8"),
        (",0,robot,yield,,,5,6", "empty participant"),
    ],
)
def test_each_rule_rejects_its_row(row, words):
    with pytest.raises(EventLogError, match=words) as err:
        parse_event_log(f"{HEADER}\n{row}\n", where="log.csv")
    assert str(err.value).startswith("log.csv:2: ")


def test_wrong_header_and_split_participant_are_rejected():
    with pytest.raises(EventLogError, match=r"^x:1: header"):
        parse_event_log("participant,event\n", where="x")
    text = f"{HEADER}\na,0,robot,yield,,,,\nb,0,robot,yield,,,,\na,1,robot,yield,,,,\n"
    with pytest.raises(EventLogError, match=r"^x:4: participant 'a' appears again"):
        parse_event_log(text, where="x")


def test_write_then_read_round_trip(tmp_path):
    df = read_event_log(SMALL)
    out = write_event_log(df, tmp_path / "events.csv")
    again = read_event_log(out)
    pd.testing.assert_frame_equal(df, again)
    assert format_event_log(again) == format_event_log(df)


def test_write_refuses_to_replace_unless_asked(tmp_path):
    df = read_event_log(SMALL)
    target = tmp_path / "events.csv"
    target.write_text("keep me")
    with pytest.raises(FileExistsError):
        write_event_log(df, target)
    assert target.read_text() == "keep me"
    write_event_log(df, target, overwrite=True)
    assert read_event_log(target).shape == df.shape


def test_in_memory_validation_accepts_words_and_reports_row_line():
    df = read_event_log(SMALL)
    words = df.copy()
    words["robot_action"] = words["robot_action"].map({1: "yield", 0: "unyield"})
    pd.testing.assert_frame_equal(validate_events(words), df)
    broken = df.copy()
    broken.loc[4, "wellbeing"] = 9.0
    with pytest.raises(EventLogError, match=r"^<events>:6: wellbeing must be on 1..7"):
        validate_events(broken)


# ---- transitions from the small log, expectations worked out by hand -------------------------
# Likert -> bin: 1, 2 -> 0; 3 -> 1; 4 -> 2; 4.5, 5 -> 3; 6 -> 4; 7 -> 5.
# a1: e0 robot y (w5 t6) | e1 scooter y, i=y (w6 t7) | e2 robot u (w3 t4) | e3 scooter u, i=y (w2, t -)
# b2: e0 robot u (w1 t1) | e1 scooter y, i=- (w4.5 t3) | e2 scooter u, i=u (w -, t2)


def rows_of(table):
    return [tuple(None if pd.isna(v) else int(v) for v in row) for row in table.itertuples(index=False)]


def test_r_transitions_rows_by_hand():
    df = read_event_log(SMALL)
    # columns w[k-1], t[k-1], i[k], aR[k], al[k], t[k], w[k]
    assert rows_of(r_transitions(df)) == [
        (3, 4, 1, 1, 1, 5, 4),  # a1 e1: aligned
        (1, 2, 1, 0, 0, None, 0),  # a1 e3: not aligned, trust missing
        (0, 0, None, 1, None, 1, 3),  # b2 e1: intention not asked -> alignment unknown
        (3, 1, 0, 0, 1, 0, None),  # b2 e2: previous event is a scooter event; w missing
    ]


def test_o_and_other_wellbeing_rows_by_hand():
    df = read_event_log(SMALL)
    assert rows_of(o_transitions(df)) == [(4, 5, 0, 2, 1)]  # a1 e2 only (e0 has no previous)
    assert rows_of(r_other_transitions(df)) == [(4, 0, 1)]  # rider's w in robot events, aO -> aR
    assert rows_of(o_other_transitions(df)) == [(3, 4), (1, 0), (0, 3), (3, None)]
    assert rows_of(initial_states(df)) == [(4, 3, 3), (0, 0, 0)]  # first measurements


def test_training_tables_count_only_fully_measured_rows():
    tables = training_tables(read_event_log(SMALL))
    sizes = {f"{s}/{v}": len(t) for s, d in tables.items() for v, t in d.items()}
    assert sizes == {
        "initial/t[k-1]": 2,
        "initial/w[k-1]": 2,
        "initial/wO[k-1]": 2,
        "r_dbn/i[k]": 3,
        "r_dbn/t[k]": 2,
        "r_dbn/w[k]": 1,
        "r_dbn/wO[k]": 1,
        "o_dbn/t[k]": 1,
        "o_dbn/w[k]": 1,
        "o_dbn/wO[k]": 3,
    }
    t_spec = spec("r_dbn", "t[k]")
    assert list(tables["r_dbn"]["t[k]"].columns) == ["t[k]", *t_spec.parents]
    counts = count_tensor(tables["r_dbn"]["t[k]"], t_spec)
    assert counts.shape == (6, 6, 2, 2)
    assert counts[5, 4, 1, 1] == 1 and counts[0, 1, 0, 1] == 1 and counts.sum() == 2
    i_counts = count_tensor(tables["r_dbn"]["i[k]"], spec("r_dbn", "i[k]"))
    assert i_counts[:, 3].tolist() == [1, 1] and i_counts[:, 1].tolist() == [0, 1]


@pytest.mark.parametrize(
    "column, value, words",
    [
        ("event", 1.5, "event must be a non-negative integer"),
        ("trust", "high", "trust must be a number"),
        ("participant", None, "empty participant"),
        ("intention", 2, "intention must be yield, unyield or empty"),
    ],
)
def test_in_memory_validation_rejects_bad_cells(column, value, words):
    df = read_event_log(SMALL).astype({column: object})
    df.loc[1, column] = value
    with pytest.raises(EventLogError, match=rf"^<events>:3: {words}"):
        validate_events(df)
