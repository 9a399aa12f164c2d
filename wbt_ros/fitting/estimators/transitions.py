"""From the tidy event log to the training tables of every fitted CPD.

Columns are named exactly as the model's nodes (``"w[k-1]"``, ``"aR[k]"``, ...) and hold bin
indices 0..5 (w, t, wO; :func:`wbt_ros.model.likert_to_bin`) or 0/1 (actions, intention,
alignment), as nullable ``Int64`` (``pd.NA`` where the log has no measurement).

**The first event of each participant.**  Its previous state is not measured (the study asks
after every event, never before the first), so it yields no transition.  Transitions use only
events whose previous event exists; a CPD is fitted from the rows in which it and its parents
are all measured.  The initial slice ``P(t[k-1]) P(w[k-1] | t[k-1]) P(wO[k-1])`` is fitted
from each participant's *first measurement* (after event 0).  Why: that measurement is exactly
the "previous state" of the first transition that enters the fit, so the initial slice is the
distribution the transition CPDs were conditioned on.  Caveat (README, "What it does not know"): in the
study the first measurement follows one robot event, so the prior is "a rider after a first
encounter", not "a rider before any interaction".

**The other road user's well-being wO** was never measured.  Following the paper's assumption
("the effect of the scooter's action on the robot is the same as the robot's action on the
user"), roles are swapped explicitly:

* R-DBN ``P(wO[k] | wO[k-1], aR[k] = a)`` is counted from the riders' own well-being transitions
  ``w[k-1] -> w[k]`` in *robot* events with robot action ``aO[k] = a`` (the rider is then the
  receiver of an accommodative action, as the robot is in a scooter event);
* O-DBN ``P(wO[k] | wO[k-1])`` (the robot contributes) is counted from the riders' well-being
  transitions in *scooter* events (the rider's side contributes), marginalised over action,
  intention and trust;
* initial ``P(wO[k-1])`` is the riders' first-measurement well-being marginal.

:func:`compare_other_wellbeing` puts these tables beside the ones built from the authors' proxy
column (``ror_ow0..2`` in ``swap_action_3seq.csv``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ...model.definition import ALIGNED, BIN_VALUES, NOT_ALIGNED, SECTIONS, CPDSpec
from ...model.discretize import likert_to_bins
from ..data.study_data import PROXY_CSV, StudyDataError

R_COLUMNS = ("w[k-1]", "t[k-1]", "i[k]", "aR[k]", "al[k]", "t[k]", "w[k]")
O_COLUMNS = ("w[k-1]", "t[k-1]", "aO[k]", "t[k]", "w[k]")
INITIAL_COLUMNS = ("t[k-1]", "w[k-1]", "wO[k-1]")
R_OTHER_COLUMNS = ("wO[k-1]", "aR[k]", "wO[k]")
O_OTHER_COLUMNS = ("wO[k-1]", "wO[k]")
ID_COLUMNS = ("participant", "event")
#: ``tables[section][variable]``: a CPD's training rows (see :func:`training_tables`).
Tables = dict[str, dict[str, pd.DataFrame]]


def _bins(values: Iterable | pd.Series) -> pd.arrays.IntegerArray:
    """Bin of every score, ``pd.NA`` where not measured (vectorised: a fleet log has millions)."""
    scores = pd.to_numeric(pd.Series(values, dtype=object)).to_numpy(dtype=float, na_value=np.nan)
    missing = np.isnan(scores)
    bins = np.zeros(len(scores), dtype=np.int64)
    bins[~missing] = likert_to_bins(scores[~missing])
    return pd.arrays.IntegerArray(bins, missing)


def _pairs(df: pd.DataFrame, contributor: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(previous row, current row) of every event of ``contributor`` that has a previous event."""
    prev = df.groupby("participant", sort=False).shift(1)
    has_prev = df["event"] > 0
    mask = (df["contributor"] == contributor) & has_prev
    return prev[mask], df[mask]


def _table(columns: dict, ids: pd.DataFrame, with_ids: bool, order: tuple[str, ...]) -> pd.DataFrame:
    data: dict[str, object] = {}
    if with_ids:
        data["participant"] = list(ids["participant"])
        data["event"] = list(ids["event"])
    for name in order:
        data[name] = pd.array(columns[name], dtype="Int64")
    return pd.DataFrame(data)


def r_transitions(df: pd.DataFrame, with_ids: bool = False) -> pd.DataFrame:
    """One row per scooter event with a previous event: the R-DBN's w, t, i, aR, al columns."""
    prev, cur = _pairs(df, "scooter")
    intention = list(cur["intention"])
    action = list(cur["scooter_action"])
    al = [pd.NA if pd.isna(i) else (ALIGNED if int(i) == int(a) else NOT_ALIGNED) for i, a in zip(intention, action)]
    cols = {
        "w[k-1]": _bins(prev["wellbeing"]),
        "t[k-1]": _bins(prev["trust"]),
        "i[k]": intention,
        "aR[k]": action,
        "al[k]": al,
        "t[k]": _bins(cur["trust"]),
        "w[k]": _bins(cur["wellbeing"]),
    }
    return _table(cols, cur, with_ids, R_COLUMNS)


def o_transitions(df: pd.DataFrame, with_ids: bool = False) -> pd.DataFrame:
    """One row per robot event with a previous event: the O-DBN's w, t, aO columns."""
    prev, cur = _pairs(df, "robot")
    cols = {
        "w[k-1]": _bins(prev["wellbeing"]),
        "t[k-1]": _bins(prev["trust"]),
        "aO[k]": list(cur["robot_action"]),
        "t[k]": _bins(cur["trust"]),
        "w[k]": _bins(cur["wellbeing"]),
    }
    return _table(cols, cur, with_ids, O_COLUMNS)


def initial_states(df: pd.DataFrame, with_ids: bool = False) -> pd.DataFrame:
    """One row per participant: the first measurement as t[k-1], w[k-1] and (role swap) wO[k-1]."""
    first = df[df["event"] == 0]
    w = _bins(first["wellbeing"])
    cols = {"t[k-1]": _bins(first["trust"]), "w[k-1]": w, "wO[k-1]": list(w)}
    return _table(cols, first, with_ids, INITIAL_COLUMNS)


def r_other_transitions(df: pd.DataFrame, with_ids: bool = False) -> pd.DataFrame:
    """R-DBN wO rows by role swap: riders' w transitions in robot events, aO renamed aR[k]."""
    prev, cur = _pairs(df, "robot")
    cols = {"wO[k-1]": _bins(prev["wellbeing"]), "aR[k]": list(cur["robot_action"]), "wO[k]": _bins(cur["wellbeing"])}
    return _table(cols, cur, with_ids, R_OTHER_COLUMNS)


def o_other_transitions(df: pd.DataFrame, with_ids: bool = False) -> pd.DataFrame:
    """O-DBN wO rows by role swap: riders' w transitions in scooter events."""
    prev, cur = _pairs(df, "scooter")
    cols = {"wO[k-1]": _bins(prev["wellbeing"]), "wO[k]": _bins(cur["wellbeing"])}
    return _table(cols, cur, with_ids, O_OTHER_COLUMNS)


#: (section, variable) -> the table builder its training rows come from.
SOURCES = {
    ("initial", "t[k-1]"): initial_states,
    ("initial", "w[k-1]"): initial_states,
    ("initial", "wO[k-1]"): initial_states,
    ("r_dbn", "i[k]"): r_transitions,
    ("r_dbn", "t[k]"): r_transitions,
    ("r_dbn", "w[k]"): r_transitions,
    ("r_dbn", "wO[k]"): r_other_transitions,
    ("o_dbn", "t[k]"): o_transitions,
    ("o_dbn", "w[k]"): o_transitions,
    ("o_dbn", "wO[k]"): o_other_transitions,
}


def training_tables(df: pd.DataFrame) -> Tables:
    """``tables[section][variable]``: int64 DataFrame with columns ``[variable, *parents]``
    (the CPD's parent order), one row per transition in which all of them are measured."""
    built: dict[Callable[[pd.DataFrame], pd.DataFrame], pd.DataFrame] = {}
    out: Tables = {}
    for section, specs in SECTIONS.items():
        out[section] = {}
        for spec in specs:
            if not spec.fitted:
                continue
            builder = SOURCES[(section, spec.variable)]
            if builder not in built:
                built[builder] = builder(df)
            out[section][spec.variable] = cpd_rows(built[builder], spec)
    return out


def cpd_rows(table: pd.DataFrame, spec: CPDSpec) -> pd.DataFrame:
    """Rows of ``table`` where the CPD's variable and parents are all measured, as int64."""
    cols = [spec.variable, *spec.parents]
    return table[cols].dropna().astype("int64").reset_index(drop=True)


def count_tensor(rows: pd.DataFrame, spec: CPDSpec) -> np.ndarray:
    """Counts N in the CPD's tensor layout ``(card, *parent_cards)``; unseen states count 0."""
    counts = np.zeros(spec.tensor_shape)
    if len(rows):
        idx = tuple(rows[c].to_numpy() for c in (spec.variable, *spec.parents))
        np.add.at(counts, idx, 1.0)
    return counts


def transition_counts(df: pd.DataFrame) -> dict[str, int]:
    """Rows per training table (for the model metadata and reports)."""
    return {
        "initial": int(initial_states(df)[list(INITIAL_COLUMNS)].notna().all(axis=1).sum()),
        "r_dbn": int(r_transitions(df)[list(R_COLUMNS)].notna().all(axis=1).sum()),
        "o_dbn": int(o_transitions(df)[list(O_COLUMNS)].notna().all(axis=1).sum()),
        "r_dbn_wO": int(r_other_transitions(df)[list(R_OTHER_COLUMNS)].notna().all(axis=1).sum()),
        "o_dbn_wO": int(o_other_transitions(df)[list(O_OTHER_COLUMNS)].notna().all(axis=1).sum()),
    }


# --------------------------------------------------------------------------------------------
# The authors' proxy for wO (swap_action_3seq.csv) and the comparison with ours.


def proxy_other_tables(path: str | os.PathLike) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """The authors' wO training rows from ``swap_action_3seq.csv`` (folder or file).

    Their DBN data has slices 0, 1, 2 = before the ride-0 scooter event, after it, after the
    ride-1 robot event; ``ror_ow0 -> ror_ow1`` with scooter action ``a_1`` is the R-DBN wO
    transition, ``ror_ow1 -> ror_ow2`` the O-DBN one, ``ror_ow0`` the initial wO.  Returns
    ``(initial, r_other, o_other)`` DataFrames with our column names.
    """

    path = Path(path)
    if path.is_dir():
        path = path / PROXY_CSV
    if not path.is_file():
        raise StudyDataError(f"{path}:0: proxy file not found")
    swap = pd.read_csv(path)
    missing = [c for c in ("a_1", "ror_ow0", "ror_ow1", "ror_ow2") if c not in swap.columns]
    if missing:
        raise StudyDataError(f"{path}:1: missing column(s) {missing}")
    for pos, row in enumerate(swap[["a_1", "ror_ow0", "ror_ow1", "ror_ow2"]].itertuples(index=False)):
        if row.a_1 not in (0, 1) or not all(1 <= v <= 7 for v in row[1:]):
            raise StudyDataError(f"{path}:{pos + 2}: a_1 must be 0/1 and ror_ow0..2 on 1..7")
    b0, b1, b2 = (_bins(swap[c]) for c in ("ror_ow0", "ror_ow1", "ror_ow2"))
    initial = pd.DataFrame({"wO[k-1]": pd.array(b0, dtype="Int64")})
    r_other = pd.DataFrame(
        {
            "wO[k-1]": pd.array(b0, dtype="Int64"),
            "aR[k]": pd.array(list(swap["a_1"]), dtype="Int64"),
            "wO[k]": pd.array(b1, dtype="Int64"),
        }
    )
    o_other = pd.DataFrame({"wO[k-1]": pd.array(b1, dtype="Int64"), "wO[k]": pd.array(b2, dtype="Int64")})
    return initial, r_other, o_other


@dataclass(frozen=True)
class TableAgreement:
    """One wO CPD built two ways: counts and how far apart the normalised columns are."""

    section: str
    variable: str
    rows_ours: int
    rows_authors: int
    counts_ours: np.ndarray  # tensor layout (card, *parent_cards)
    counts_authors: np.ndarray
    #: Mean over parent configurations seen by both of the total-variation distance between the
    #: maximum-likelihood columns (0 = identical conditionals, 1 = disjoint support).
    mean_tv_distance: float
    #: Fraction of count mass that would have to move to turn one histogram into the other,
    #: after scaling the authors' counts to our row total (0 = same shape).
    count_mismatch: float
    #: Mean over parent configurations seen by both of |E_ours[wO[k] | u] - E_authors[wO[k] | u]|
    #: on the [0, 1] scale (maximum-likelihood columns): how much the choice moves the prediction.
    mean_expected_gap: float

    def as_dict(self) -> dict:
        return {
            "section": self.section,
            "variable": self.variable,
            "rows_ours": self.rows_ours,
            "rows_authors": self.rows_authors,
            "mean_tv_distance": self.mean_tv_distance,
            "count_mismatch": self.count_mismatch,
            "mean_expected_gap": self.mean_expected_gap,
            "counts_ours": self.counts_ours.tolist(),
            "counts_authors": self.counts_authors.tolist(),
        }


def _agreement(section: str, spec: CPDSpec, ours: pd.DataFrame, theirs: pd.DataFrame) -> TableAgreement:
    a = count_tensor(cpd_rows(ours, spec), spec)
    b = count_tensor(cpd_rows(theirs, spec), spec)
    ca, cb = a.reshape(spec.card, -1), b.reshape(spec.card, -1)
    na, nb = ca.sum(axis=0), cb.sum(axis=0)
    both = (na > 0) & (nb > 0)
    pa, pb = ca[:, both] / na[both], cb[:, both] / nb[both]
    tv = 0.5 * np.abs(pa - pb).sum(axis=0)
    gap = np.abs(BIN_VALUES @ pa - BIN_VALUES @ pb)
    scale = a.sum() / b.sum() if b.sum() else 0.0
    mismatch = 0.5 * np.abs(a - b * scale).sum() / a.sum() if a.sum() else float("nan")
    return TableAgreement(
        section,
        spec.variable,
        int(a.sum()),
        int(b.sum()),
        a,
        b,
        float(tv.mean()) if tv.size else float("nan"),
        float(mismatch),
        float(gap.mean()) if gap.size else float("nan"),
    )


def compare_other_wellbeing(df: pd.DataFrame, proxy_path: str | os.PathLike) -> list[TableAgreement]:
    """Our role-swap wO tables against the authors' ``ror_ow`` proxy, for the three wO CPDs.

    Expected by construction: the R-DBN table agrees closely (both are riders' w transitions in
    ride-1 robot events, the authors re-assign them to participants whose scooter action
    matches); the O-DBN table differs in size (we use both scooter events, they use the
    ride-1 one) and the initial marginal differs in timing (ours: after event 0; theirs: after
    the ride-0 scooter event).
    """
    initial, r_other, o_other = proxy_other_tables(proxy_path)
    spec = {(s, c.variable): c for s, cs in SECTIONS.items() for c in cs}
    return [
        _agreement("initial", spec[("initial", "wO[k-1]")], initial_states(df), initial),
        _agreement("r_dbn", spec[("r_dbn", "wO[k]")], r_other_transitions(df), r_other),
        _agreement("o_dbn", spec[("o_dbn", "wO[k]")], o_other_transitions(df), o_other),
    ]
