"""The 2023 online study (``main_survey_done.csv``) as a tidy event log.

The study CSV has one row per ride (two rides per participant).  Each ride is two events:

* the robot contributes (``drive_name`` digit 2: 1 = yield, 0 = unyield); the rider then
  answers questionnaire ``1_*`` -> well-being ``1_total`` (mean of Q1..Q7), trust ``1_trust2``;
* the scooter contributes (digit 3); the rider states ``2_Intention`` *before* it acts and
  answers ``3_*`` afterwards -> ``3_total``, ``3_trust2``.

So a participant's event log is: 0 robot (ride 0), 1 scooter (ride 0), 2 robot (ride 1),
3 scooter (ride 1), with well-being and trust measured after every event.  Participant ids lose
the study's leading space (``" p225"`` -> ``"p225"``).  Rides are ordered by ``drive_index``,
not by file order.

Errors are :class:`StudyDataError` (an :class:`EventLogError`) with ``FILE:LINE: reason``, LINE
being the line of the offending ride in the CSV (header = line 1).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from ...files import file_sha256
from .event_log import COLUMNS, EventLogError, read_event_log, validate_events

STUDY_CSV = "main_survey_done.csv"
PROXY_CSV = "swap_action_3seq.csv"

#: Columns the conversion reads.  Everything else in the study CSV is ignored.
REQUIRED_COLUMNS = ("mTurkID", "drive_name", "drive_index", "1_total", "1_trust2", "2_Intention", "3_total", "3_trust2")
#: Q1..Q7 of each questionnaire; ``*_total`` must be their mean (checked, README says exact).
WELLBEING_ITEMS = ("positive1", "positive2", "satisfaction1", "satisfaction2", "satisfaction3", "wellbeing", "trust1")


class StudyDataError(EventLogError):
    """The study CSV is missing, malformed or inconsistent; one line ``FILE:LINE: reason``."""


def resolve_study_csv(path: str | os.PathLike) -> Path:
    """``path`` is the study folder (containing main_survey_done.csv) or the CSV itself."""
    path = Path(path)
    if path.is_dir():
        path = path / STUDY_CSV
    if not path.is_file():
        raise StudyDataError(f"{path}:0: study file not found (give the study folder or {STUDY_CSV})")
    return path


def read_study_rides(path: str | os.PathLike) -> tuple[Path, pd.DataFrame]:
    """The raw study CSV (one row per ride), ``drive_name`` read as str, with a ``_line`` column."""
    csv_path = resolve_study_csv(path)
    try:
        rides = pd.read_csv(csv_path, dtype={"drive_name": str, "mTurkID": str})
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        raise StudyDataError(f"{csv_path}:0: not a readable CSV ({exc.__class__.__name__})") from None
    missing = [c for c in REQUIRED_COLUMNS if c not in rides.columns]
    if missing:
        raise StudyDataError(f"{csv_path}:1: missing study column(s) {missing}")
    rides["_line"] = range(2, len(rides) + 2)  # one physical line per ride: no quoted newlines here
    return csv_path, rides


def load_study(path: str | os.PathLike) -> pd.DataFrame:
    """The tidy event log (see :mod:`wbt_ros.fitting.data.event_log`) of the study CSV.

    Validates every ride: 4-digit ``drive_name`` with 0/1 action digits, ``drive_index`` 0/1
    once each per participant, Likert scores on 1..7, ``*_total`` equal to the mean of Q1..Q7
    (when the item columns are present), intention 0/1.
    """
    csv_path, rides = read_study_rides(path)
    items_present = all(f"{q}_{item}" in rides.columns for q in (1, 3) for item in WELLBEING_ITEMS)
    seen: dict[tuple[str, int], int] = {}
    records = [_ride_record(row, f"{csv_path}:{row['_line']}", items_present, seen) for row in rides.to_dict("records")]
    return validate_events(_events_of(records, csv_path), where=str(csv_path))


def _ride_record(row: dict, loc: str, items_present: bool, seen: dict) -> dict:
    """One ride of the study CSV, checked: participant, ride, both actions, intention, the four scores.

    ``seen`` maps (participant, ride) to the line that gave it (a second one is an error).
    """
    pid = str(row["mTurkID"]).strip() if not pd.isna(row["mTurkID"]) else ""
    if not pid:
        raise StudyDataError(f"{loc}: empty mTurkID")
    name = "" if pd.isna(row["drive_name"]) else str(row["drive_name"]).strip()
    if len(name) != 4 or not name.isdigit() or name[2] not in "01" or name[3] not in "01":
        raise StudyDataError(f"{loc}: drive_name must be 4 digits with 0/1 in positions 2 and 3, got {name!r}")
    try:
        ride = int(row["drive_index"])
    except (TypeError, ValueError):
        raise StudyDataError(f"{loc}: drive_index must be 0 or 1, got {row['drive_index']!r}") from None
    if ride not in (0, 1) or float(row["drive_index"]) != ride:
        raise StudyDataError(f"{loc}: drive_index must be 0 or 1, got {row['drive_index']!r}")
    if (pid, ride) in seen:
        raise StudyDataError(f"{loc}: participant {pid!r} ride {ride} already given on line {seen[(pid, ride)]}")
    seen[(pid, ride)] = row["_line"]
    scores = _ride_scores(row, loc, items_present)
    intention = row["2_Intention"]
    if pd.isna(intention) or float(intention) not in (0.0, 1.0):
        raise StudyDataError(f"{loc}: 2_Intention must be 0 or 1, got {intention!r}")
    return {
        "pid": pid,
        "ride": ride,
        "line": row["_line"],
        "robot": int(name[2]),
        "scooter": int(name[3]),
        "intention": int(intention),
        **scores,
    }


def _ride_scores(row: dict, loc: str, items_present: bool) -> dict[str, float]:
    """The ride's well-being and trust after each event (1..7), ``*_total`` checked against Q1..Q7."""
    scores = {}
    for col in ("1_total", "1_trust2", "3_total", "3_trust2"):
        value = row[col]
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise StudyDataError(f"{loc}: {col} must be a number on 1..7, got {value!r}") from None
        if not (1.0 <= value <= 7.0):
            raise StudyDataError(f"{loc}: {col} must be on 1..7, got {row[col]!r}")
        scores[col] = value
    if items_present:
        for q in (1, 3):
            mean = float(np.mean([float(row[f"{q}_{item}"]) for item in WELLBEING_ITEMS]))
            if abs(mean - scores[f"{q}_total"]) > 1e-9:
                raise StudyDataError(f"{loc}: {q}_total is {scores[f'{q}_total']!r} but the mean of Q1..Q7 is {mean!r}")
    return scores


def _events_of(records: list[dict], csv_path) -> pd.DataFrame:
    """The rides as the tidy log's four events per participant (robot, scooter; ride 0, ride 1)."""
    by_pid: dict[str, dict[int, dict]] = {}
    for rec in records:
        by_pid.setdefault(rec["pid"], {})[rec["ride"]] = rec
    events = []
    for pid in sorted(by_pid, key=_participant_sort_key):
        got = by_pid[pid]
        if set(got) != {0, 1}:
            only = next(iter(got.values()))
            raise StudyDataError(
                f"{csv_path}:{only['line']}: participant {pid!r} has only ride "
                f"{sorted(got)} (each participant rides twice)"
            )
        for ride in (0, 1):
            rec = got[ride]
            events.append((pid, 2 * ride, "robot", rec["robot"], pd.NA, pd.NA, rec["1_total"], rec["1_trust2"]))
            events.append(
                (pid, 2 * ride + 1, "scooter", pd.NA, rec["scooter"], rec["intention"], rec["3_total"], rec["3_trust2"])
            )
    return pd.DataFrame(events, columns=list(COLUMNS))


def _participant_sort_key(pid: str) -> tuple[int, str, int, str]:
    """``p2`` before ``p10``: numeric part when the id is letters + digits, else the text."""
    stripped = pid.lstrip("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ_")
    return (0, pid[: len(pid) - len(stripped)], int(stripped), pid) if stripped.isdigit() else (1, pid, 0, pid)


def data_source(path: str | os.PathLike) -> tuple[Path, str]:
    """``(file, kind)`` of a ``--data`` argument: kind ``"event_log"`` when the file's header is
    the tidy log's, else ``"study"`` (``file`` is then the resolved main_survey_done.csv)."""
    path = Path(path)
    if path.is_file():
        with open(path, encoding="utf-8-sig") as fh:
            first = fh.readline().strip()
        if first.split(",")[:2] == ["participant", "event"]:
            return path, "event_log"
    return resolve_study_csv(path), "study"


def load_events(path: str | os.PathLike) -> pd.DataFrame:
    """Either source: a tidy event log CSV (its header says so) or the study folder/CSV."""
    file, kind = data_source(path)
    if kind == "event_log":
        return read_event_log(file)
    return load_study(file)


def data_sha256(path: str | os.PathLike) -> str:
    """SHA-256 of the data file actually read (``main_survey_done.csv`` for the study folder)."""
    file, _ = data_source(path)
    return file_sha256(file)
