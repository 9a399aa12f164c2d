"""Many tidy event logs through the batched filter at once: one belief row per event.

Why: scoring or replaying thousands of recorded trips (a fleet's logs, a simulated study) one
``BeliefTracker`` at a time costs ~30 us per event; :func:`filter_log` runs them all through
:func:`wbt_ros.engine.batch.filter_trips` (about 1 us per event).  It is a pure function of one
pandas DataFrame, so a partitioned data set maps over it: ``wbt filter`` (:mod:`wbt_ros.fleet.filter`)
runs it per partition of a fleet log, serially or on Dask.  Every participant's events must sit
in one partition.  The partitions' results equal one run over the whole set to rounding only
(a few ulp: the batched products are blocked by the number of trips and the BLAS threads; see
docs/fitting.md, "Fleet scale on Dask").  With ``answers_as_reports`` the measured
well-being/trust after each event are fed back as rider self-reports (what a node with a
rating HMI would see); otherwise the belief uses actions and stated intentions only.
"""

from __future__ import annotations

import os

import numpy as np
import pandas as pd

from ...engine import batch
from ...engine.kernels import CompiledModel
from ...engine.report_likelihood import ReportLikelihood
from ...model import WBTModel, load_model
from ...paths import DEFAULT_MODEL

COLUMNS = ("participant", "event", "mean_w", "mean_t", "mean_wo", "eu_unyield", "eu_yield", "recommended")


def filter_log_meta() -> pd.DataFrame:
    """Empty DataFrame with the columns and dtypes :func:`filter_log` returns (Dask's ``meta``)."""
    return pd.DataFrame(
        {
            "participant": pd.Series([], dtype=object),
            "event": pd.Series([], dtype="int64"),
            **{c: pd.Series([], dtype="float64") for c in COLUMNS[2:7]},
            "recommended": pd.Series([], dtype=object),
        }
    )


def log_matrices(df: pd.DataFrame, width: int = 1) -> dict:
    """A tidy log (any row order) as ``(trips, events * width)`` arrays, event k in column k * width.

    Keys: ``participants`` (sorted ids; trip = their index), ``trip`` and ``column`` of every row of
    the log sorted by (participant, event), ``kind`` (ROBOT/SCOOTER, PAD elsewhere), ``action``,
    ``intention`` (-1 = not stated) and the answers ``wellbeing``/``trust`` on 1..7 (NaN = none).
    """
    df = df.sort_values(["participant", "event"], kind="mergesort")
    pids, trip = np.unique(df["participant"].astype(str).to_numpy(), return_inverse=True)
    k = df["event"].to_numpy(dtype=np.int64)
    shape = (len(pids), (int(k.max()) + 1) * width if len(k) else 0)
    out: dict[str, np.ndarray] = {
        "trip": trip,
        "column": k * width,
        "kind": np.zeros(shape, dtype=np.int64),
        "action": np.zeros(shape, dtype=np.int64),
        "intention": np.full(shape, -1, dtype=np.int64),
        "wellbeing": np.full(shape, np.nan),
        "trust": np.full(shape, np.nan),
    }
    col = out["column"]
    scooter = (df["contributor"] == "scooter").to_numpy()
    out["kind"][trip, col] = np.where(scooter, batch.SCOOTER, batch.ROBOT)
    act = np.where(
        scooter,
        pd.to_numeric(df["scooter_action"]).to_numpy(dtype=float, na_value=np.nan),
        pd.to_numeric(df["robot_action"]).to_numpy(dtype=float, na_value=np.nan),
    )
    out["action"][trip, col] = act.astype(np.int64)
    inten = pd.to_numeric(df["intention"]).to_numpy(dtype=float, na_value=np.nan)
    out["intention"][trip, col] = np.where(np.isnan(inten), -1, inten).astype(np.int64)
    out["wellbeing"][trip, col] = df["wellbeing"].to_numpy(dtype=float)
    out["trust"][trip, col] = df["trust"].to_numpy(dtype=float)
    return {"participants": list(pids), **out}


def trips_from_log(
    df: pd.DataFrame, answers_as_reports: bool = False
) -> tuple[list[str], np.ndarray, np.ndarray, batch.TripEvents]:
    """``(participants, column of every event, its trip, TripEvents)``; with ``answers_as_reports``
    each event is followed by a REPORT of the answers measured after it (PAD when none)."""
    width = 2 if answers_as_reports else 1
    m = log_matrices(df, width)
    kind, trip, col = m["kind"], m["trip"], m["column"]
    rw, rt = np.full(kind.shape, np.nan), np.full(kind.shape, np.nan)
    if answers_as_reports:
        w, t = m["wellbeing"][trip, col], m["trust"][trip, col]
        have = ~(np.isnan(w) & np.isnan(t))
        kind[trip[have], col[have] + 1] = batch.REPORT
        rw[trip, col + 1], rt[trip, col + 1] = w, t
    return m["participants"], col, trip, batch.TripEvents.build(kind, m["action"], m["intention"], rw, rt)


def filter_log(
    df: pd.DataFrame,
    model: str | os.PathLike | WBTModel | CompiledModel | None = None,
    objective: str = "wellbeing",
    yield_cost: float = 0.0,
    answers_as_reports: bool = False,
    report_sd_bins: float = 0.5,
) -> pd.DataFrame:
    """One row per event: belief means after it, the decision's EU (scooter events) and recommendation.

    ``model``: a model file path, a ``WBTModel`` or a ``CompiledModel`` (default: the shipped model).
    """

    if len(df) == 0:
        return filter_log_meta()
    model = DEFAULT_MODEL if model is None else model
    m = model if isinstance(model, (WBTModel, CompiledModel)) else load_model(model)
    cm = m if isinstance(m, CompiledModel) else CompiledModel.from_model(m)
    pids, col, trip, ev = trips_from_log(df, answers_as_reports)
    out = batch.filter_trips(cm, ev, objective, yield_cost, ReportLikelihood(report_sd_bins))
    last = col + (1 if answers_as_reports else 0)  # the belief after the event (and its report)
    if answers_as_reports:  # a PAD report column: the belief after the event itself
        pad = ev.kind[trip, last] == batch.PAD
        last = np.where(pad, col, last)
    rec = out.recommended[trip, col]
    res = pd.DataFrame(
        {
            "participant": np.asarray(pids, dtype=object)[trip],
            "event": col // (2 if answers_as_reports else 1),
            "mean_w": out.mean_w[trip, last],
            "mean_t": out.mean_t[trip, last],
            "mean_wo": out.mean_wo[trip, last],
            "eu_unyield": out.eu[trip, col, 0],
            "eu_yield": out.eu[trip, col, 1],
            "recommended": np.where(rec == 1, "yield", np.where(rec == 0, "unyield", "")).astype(object),
        }
    )
    return res.sort_values(["participant", "event"], kind="mergesort").reset_index(drop=True)
