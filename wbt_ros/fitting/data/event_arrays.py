"""The tidy event log as flat integer arrays: what every fold, prediction and baseline indexes.

One entry per event, sorted by (rider, event); bins, actions and intentions as small integers
(-1 = not measured) so that a fold's rows, a transition's kernel and a rider's previous event
are array lookups, not DataFrame operations (the evaluation does thousands of them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ...engine.kernel_layout import context_kernel_ids, kernel_ids
from ...model.definition import ALIGNED, NOT_ALIGNED
from ...model.discretize import likert_to_bins


@dataclass(frozen=True)
class EventArrays:
    """The tidy event log as integer arrays, one entry per event, sorted by (rider, event).

    States are bin indices 0..5, actions/intentions 0 (unyield) / 1 (yield); -1 = not
    measured (or, for intention, not asked / robot event).  ``prev`` is the row of the
    previous event of the same rider, -1 for a rider's first event.
    """

    participants: tuple[str, ...]
    group: np.ndarray
    event: np.ndarray
    scooter: np.ndarray
    action: np.ndarray
    intention: np.ndarray
    w: np.ndarray
    t: np.ndarray
    prev: np.ndarray
    #: ``ip`` state of the rider's last stated intention before this event (0 none, 1 + intention)
    prev_intention: np.ndarray

    @classmethod
    def from_log(cls, df: pd.DataFrame) -> EventArrays:

        df = df.sort_values(["participant", "event"], kind="mergesort").reset_index(drop=True)
        participants, group = np.unique(df["participant"].astype(str).to_numpy(), return_inverse=True)
        scooter = (df["contributor"] == "scooter").to_numpy()
        robot_a = pd.to_numeric(df["robot_action"], errors="coerce").to_numpy(dtype=float, na_value=np.nan)
        scooter_a = pd.to_numeric(df["scooter_action"], errors="coerce").to_numpy(dtype=float, na_value=np.nan)
        action = np.where(scooter, scooter_a, robot_a)
        if np.isnan(action).any():
            raise ValueError("event log: an event has no action for its contributor")
        intention = pd.to_numeric(df["intention"], errors="coerce").to_numpy(dtype=float, na_value=np.nan)

        def bins(col):
            v = df[col].to_numpy(dtype=float)
            out = np.full(len(v), -1, dtype=np.int64)
            ok = ~np.isnan(v)
            out[ok] = likert_to_bins(v[ok])
            return out

        event = df["event"].to_numpy(dtype=np.int64)
        rows = np.arange(len(df))
        prev = np.where(event > 0, rows - 1, -1)
        if len(df) and (
            (event[prev >= 0] - 1 != event[prev[prev >= 0]]).any() or (group[prev >= 0] != group[prev[prev >= 0]]).any()
        ):
            raise ValueError("event log: events of a participant must be 0, 1, 2, ... (validate it first)")
        stated = np.where(np.isnan(intention) | ~scooter, -1, intention).astype(np.int64)
        ip = np.zeros(len(df), dtype=np.int64)
        for n in range(1, len(df)):
            if prev[n] >= 0:
                ip[n] = 1 + stated[n - 1] if stated[n - 1] >= 0 else ip[n - 1]
        return cls(
            tuple(participants),
            group.astype(np.int64),
            event,
            scooter,
            action.astype(np.int64),
            stated,
            bins("wellbeing"),
            bins("trust"),
            prev,
            ip,
        )

    @property
    def n_groups(self) -> int:
        return len(self.participants)

    def _prev_of(self, values: np.ndarray) -> np.ndarray:
        return np.where(self.prev >= 0, values[np.maximum(self.prev, 0)], -1)

    @property
    def w_prev(self) -> np.ndarray:
        return self._prev_of(self.w)

    @property
    def t_prev(self) -> np.ndarray:
        return self._prev_of(self.t)

    @property
    def alignment(self) -> np.ndarray:
        return np.where(self.intention >= 0, np.where(self.intention == self.action, ALIGNED, NOT_ALIGNED), -1)

    def row_sets(self) -> dict[str, tuple[dict[str, np.ndarray], np.ndarray]]:
        """The rows every CPD is counted from, as
        :func:`wbt_ros.fitting.estimators.structures.count_matrix` wants them."""
        first = self.prev < 0
        r = self.scooter & ~first
        o = ~self.scooter & ~first
        wp, tp, al = self.w_prev, self.t_prev, self.alignment
        rows_r = {
            "t[k-1]": tp[r],
            "w[k-1]": wp[r],
            "i[k]": self.intention[r],
            "aR[k]": self.action[r],
            "al[k]": al[r],
            "t[k]": self.t[r],
            "w[k]": self.w[r],
            "ip[k]": self.prev_intention[r],
        }
        rows_o = {"t[k-1]": tp[o], "w[k-1]": wp[o], "aO[k]": self.action[o], "t[k]": self.t[o], "w[k]": self.w[o]}
        rows_i = {"t[k-1]": self.t[first], "w[k-1]": self.w[first]}
        return {"initial": (rows_i, self.group[first]), "r": (rows_r, self.group[r]), "o": (rows_o, self.group[o])}

    def kernel_ids(self) -> np.ndarray:
        """Each event's transition in :func:`~wbt_ros.engine.kernel_layout.kernel_stack`."""
        return kernel_ids(self.scooter, self.action, self.alignment)

    def context_kernel_ids(self) -> np.ndarray:
        """Each event's transition in :func:`~wbt_ros.engine.kernel_layout.context_kernel_stack`."""
        return context_kernel_ids(self.scooter, self.action, self.alignment, self.prev_intention)

    def sequence_matrix(self) -> np.ndarray:
        """``(n_groups, max_events)`` row index of each rider's k-th event, -1 past its end."""
        n_max = int(self.event.max()) + 1 if len(self.event) else 0
        out = np.full((self.n_groups, n_max), -1, dtype=np.int64)
        out[self.group, self.event] = np.arange(len(self.group))
        return out
