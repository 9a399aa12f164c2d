"""The tidy event log: one row per interaction event, the format everything offline reads.

Why a tidy log: the study's wide CSV (one row per ride, questionnaire columns per event) is one
possible source; a field deployment or another study produces event sequences directly.  The
fitting, evaluation and statistics code reads only this format.

CSV columns (header required, this order)::

    participant     str       participant id (leading/trailing spaces stripped)
    event           int       0-based index of the event within the participant, contiguous
    contributor     str       robot | scooter  (who takes the accommodative action)
    robot_action    str       yield | unyield for robot events, empty for scooter events
    scooter_action  str       yield | unyield for scooter events, empty for robot events
    intention       str       yield | unyield | empty (scooter events only; empty = not asked)
    wellbeing       float     rider well-being on the 1..7 Likert scale measured *after* the
                              event (mean of Q1..Q7 in the study); empty = not measured
    trust           float     rider trust in the scooter, 1..7, after the event; may be empty

In memory (:func:`read_event_log`, :func:`validate_events`) it is a pandas DataFrame with
exactly these columns, sorted by (participant, event): ``participant`` str, ``event`` int64,
``contributor`` str, ``robot_action``/``scooter_action``/``intention`` as nullable ``Int64``
with 0 = unyield and 1 = yield (the model's index order, ``pd.NA`` when empty), and
``wellbeing``/``trust`` float64 (NaN when not measured).

Every loader failure is an :class:`EventLogError` with one line ``FILE:LINE: reason``.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from ...model.definition import ACTION_STATES, LIKERT_MAX, LIKERT_MIN
from ...model.model_file import write_atomic

# PANDAS_LOCAL: pandas is imported inside the functions that build or read a frame, on purpose:
# the CLI imports this module for EventLogError (cli/common.py, `wbt simulate`) also on an install
# without the 'fit' extra, which has no pandas.  Type checkers read it (pandas-stubs) for the annotations only.
if TYPE_CHECKING:
    import pandas as pd
    from pandas.api.extensions import ExtensionArray

COLUMNS = ("participant", "event", "contributor", "robot_action", "scooter_action", "intention", "wellbeing", "trust")
CONTRIBUTORS = ("robot", "scooter")
ACTION_CODE = {name: index for index, name in enumerate(ACTION_STATES)}  # unyield 0, yield 1
ACTION_COLUMNS = ("robot_action", "scooter_action", "intention")
SCORE_COLUMNS = ("wellbeing", "trust")
#: One checked row, in COLUMNS order (actions as 0/1 or None, scores NaN when not measured).
Record = tuple[str, int, str, int | None, int | None, int | None, float, float]


class EventLogError(ValueError):
    """A tidy event log (file or DataFrame) is invalid; the message is ``WHERE:LINE: reason``."""


def _parse_action(text: str, column: str, where: str) -> int | None:
    text = text.strip()
    if text == "":
        return None
    if text not in ACTION_CODE:
        raise EventLogError(f"{where}: {column} must be yield, unyield or empty, got {text!r}")
    return ACTION_CODE[text]


def _parse_score(text: str, column: str, where: str) -> float:
    text = text.strip()
    if text == "":
        return math.nan
    try:
        value = float(text)
    except ValueError:
        raise EventLogError(f"{where}: {column} must be a number on 1..7 or empty, got {text!r}") from None
    if math.isnan(value) or not LIKERT_MIN <= value <= LIKERT_MAX:
        raise EventLogError(f"{where}: {column} must be on 1..7 or empty, got {text!r}")
    return value


def _check_row_semantics(
    contributor: str, robot: int | None, scooter: int | None, intention: int | None, where: str
) -> None:
    if contributor not in CONTRIBUTORS:
        raise EventLogError(f"{where}: contributor must be robot or scooter, got {contributor!r}")
    if contributor == "robot":
        if robot is None:
            raise EventLogError(f"{where}: robot event without robot_action")
        if scooter is not None:
            raise EventLogError(f"{where}: robot event must leave scooter_action empty")
        if intention is not None:
            raise EventLogError(f"{where}: robot event must leave intention empty (asked only before scooter actions)")
    else:
        if scooter is None:
            raise EventLogError(f"{where}: scooter event without scooter_action")
        if robot is not None:
            raise EventLogError(f"{where}: scooter event must leave robot_action empty")


def read_event_log(path: str | os.PathLike) -> pd.DataFrame:
    """Read and validate a tidy event log CSV; returns the in-memory DataFrame (see module doc)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise EventLogError(f"{path}:0: event log not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise EventLogError(f"{path}:0: cannot read event log ({exc.__class__.__name__})") from None
    return parse_event_log(text, where=str(path))


def parse_event_log(text: str, where: str = "<events>") -> pd.DataFrame:
    """Parse the CSV text of an event log (what :func:`read_event_log` does after reading)."""
    reader = csv.reader(io.StringIO(text))
    try:
        header = next(reader)
    except StopIteration:
        raise EventLogError(f"{where}:1: empty file (expected header {','.join(COLUMNS)})") from None
    except csv.Error as exc:
        raise EventLogError(f"{where}:1: not valid CSV ({exc})") from None
    header = [h.strip() for h in header]
    if tuple(header) != COLUMNS:
        raise EventLogError(f"{where}:1: header is {','.join(header)!r}, expected {','.join(COLUMNS)!r}")
    records: list[Record] = []
    lines: list[int] = []
    try:
        for fields in reader:
            line = reader.line_num
            loc = f"{where}:{line}"
            if not fields or all(f.strip() == "" for f in fields):
                continue  # blank line
            if len(fields) != len(COLUMNS):
                raise EventLogError(f"{loc}: {len(fields)} fields, expected {len(COLUMNS)}")
            participant, event, contributor, robot, scooter, intention, wellbeing, trust = fields
            participant = participant.strip()
            if not participant:
                raise EventLogError(f"{loc}: empty participant")
            try:
                event_index = int(event.strip())
            except ValueError:
                raise EventLogError(f"{loc}: event must be a non-negative integer, got {event!r}") from None
            if event_index < 0:
                raise EventLogError(f"{loc}: event must be a non-negative integer, got {event!r}")
            contributor = contributor.strip()
            r = _parse_action(robot, "robot_action", loc)
            s = _parse_action(scooter, "scooter_action", loc)
            i = _parse_action(intention, "intention", loc)
            _check_row_semantics(contributor, r, s, i, loc)
            records.append(
                (
                    participant,
                    event_index,
                    contributor,
                    r,
                    s,
                    i,
                    _parse_score(wellbeing, "wellbeing", loc),
                    _parse_score(trust, "trust", loc),
                )
            )
            lines.append(line)
    except csv.Error as exc:
        raise EventLogError(f"{where}:{reader.line_num}: not valid CSV ({exc})") from None
    _check_sequences(((rec[0], rec[1]) for rec in records), lines, where)
    return _frame(records)


def _check_sequences(keys: Iterable[tuple[str, int]], lines: list[int], where: str) -> None:
    """Events of a participant must be 0, 1, 2, ... in file order, without duplicates."""
    expected: dict[str, int] = {}
    finished: set[str] = set()
    previous: str | None = None
    for (participant, event), line in zip(keys, lines):
        if participant != previous and previous is not None:
            finished.add(previous)
        if participant in finished and participant != previous:
            raise EventLogError(
                f"{where}:{line}: participant {participant!r} appears again after other participants "
                f"(keep each participant's events together)"
            )
        want = expected.get(participant, 0)
        if event != want:
            raise EventLogError(
                f"{where}:{line}: participant {participant!r}: event {event}, expected {want} "
                f"(events are 0-based, contiguous, in order)"
            )
        expected[participant] = want + 1
        previous = participant


def _frame(records: list[Record]) -> pd.DataFrame:
    import pandas as pd  # local: see PANDAS_LOCAL

    cols = list(zip(*records)) if records else [()] * len(COLUMNS)
    data: dict[str, ExtensionArray] = {
        "participant": pd.array(list(cols[0]), dtype=object),
        "event": pd.array(list(cols[1]), dtype="int64"),
        "contributor": pd.array(list(cols[2]), dtype=object),
    }
    for name, values in zip(ACTION_COLUMNS, cols[3:6]):
        data[name] = pd.array([pd.NA if v is None else v for v in values], dtype="Int64")
    for name, values in zip(SCORE_COLUMNS, cols[6:8]):
        data[name] = pd.array(list(values), dtype="float64")
    df = pd.DataFrame(data, columns=list(COLUMNS))
    df["participant"] = df["participant"].astype(object)
    df["contributor"] = df["contributor"].astype(object)
    return df


def validate_events(df: pd.DataFrame, where: str = "<events>") -> pd.DataFrame:
    """Validate an in-memory event log and return a normalised copy (column dtypes as documented).

    ``LINE`` in errors is the 1-based data row position + 1 (the line it would have in the CSV).
    Accepts actions as 0/1 or "yield"/"unyield".
    """
    import pandas as pd  # local: see PANDAS_LOCAL

    missing = [c for c in COLUMNS if c not in df.columns]
    if missing:
        raise EventLogError(f"{where}:1: missing column(s) {missing}")
    records: list[Record] = []
    lines: list[int] = []
    for pos, row in enumerate(df[list(COLUMNS)].itertuples(index=False, name=None)):
        line = pos + 2
        loc = f"{where}:{line}"
        participant, event, contributor, robot, scooter, intention, wellbeing, trust = row
        texts = []
        for value in (robot, scooter, intention):
            if value is None or (not isinstance(value, str) and pd.isna(value)):
                texts.append("")
            elif isinstance(value, str):
                texts.append(value)
            elif value in (0, 1):
                texts.append(ACTION_STATES[int(value)])
            else:
                texts.append(str(value))
        r = _parse_action(texts[0], "robot_action", loc)
        s = _parse_action(texts[1], "scooter_action", loc)
        i = _parse_action(texts[2], "intention", loc)
        _check_row_semantics(str(contributor), r, s, i, loc)
        scores = []
        for name, value in (("wellbeing", wellbeing), ("trust", trust)):
            if isinstance(value, str):
                scores.append(_parse_score(value, name, loc))
            else:
                scores.append(_parse_score("" if pd.isna(value) else repr(float(value)), name, loc))
        participant = (
            ""
            if participant is None or (not isinstance(participant, str) and pd.isna(participant))
            else str(participant).strip()
        )
        if not participant:
            raise EventLogError(f"{loc}: empty participant")
        try:
            event_index = int(event)
            whole = float(event) == event_index and event_index >= 0
        except (TypeError, ValueError):
            whole = False
        if not whole:
            raise EventLogError(f"{loc}: event must be a non-negative integer, got {event!r}")
        records.append((participant, event_index, str(contributor), r, s, i, scores[0], scores[1]))
        lines.append(line)
    _check_sequences(((rec[0], rec[1]) for rec in records), lines, where)
    return _frame(records)


def format_event_log(df: pd.DataFrame) -> str:
    """CSV text of an (in-memory, valid) event log; floats written with full precision."""
    import pandas as pd  # local: see PANDAS_LOCAL

    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(COLUMNS)
    for row in df[list(COLUMNS)].itertuples(index=False, name=None):
        participant, event, contributor, robot, scooter, intention, wellbeing, trust = row
        acts = ["" if pd.isna(v) else ACTION_STATES[int(v)] for v in (robot, scooter, intention)]
        scores = ["" if pd.isna(v) else repr(float(v)) for v in (wellbeing, trust)]
        writer.writerow([participant, int(event), contributor, *acts, *scores])
    return out.getvalue()


def write_event_log(df: pd.DataFrame, path: str | os.PathLike, overwrite: bool = False) -> Path:
    """Validate and write atomically; refuses to replace an existing file unless ``overwrite``."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path}: exists; pass overwrite=True (CLI: --force) to replace it")
    clean = validate_events(df, where="<DataFrame>")
    write_atomic(path, format_event_log(clean))
    return path
