"""The per-event inputs every baseline reads, computed once per evaluation from the event arrays.

The baselines differ in what they condition on (a condition, the previous bins, the rider's
history so far) but not in where those come from: one pass over each rider's events builds
all of them, with categorical codes so that a fit can aggregate rows with equal inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...engine.kernel_layout import N_KERNELS
from ...model.definition import N_BINS
from ..data.event_arrays import EventArrays

#: The "condition" input of majority and logistic regression: the event's transition kernel id
#: (contributor, action, alignment or "intention not stated"; ``EventArrays.kernel_ids``).
N_CONDITIONS = N_KERNELS


@dataclass(frozen=True)
class Features:
    """Per-event inputs of every baseline (arrays over all events of the log)."""

    condition: np.ndarray  # 0..N_CONDITIONS-1 (EventArrays.kernel_ids)
    prev_condition: np.ndarray  # condition of the previous event, -1 for the first
    prev_intention: np.ndarray  # rider's last stated intention before this event, -1 none
    position: np.ndarray  # event index within the rider, capped at 9
    robot_yields: np.ndarray  # counts before this event (inclusive for this event's own step)
    aligned_so_far: np.ndarray  # aligned scooter events up to and including this one
    misaligned_so_far: np.ndarray
    one_step_code: np.ndarray  # categorical code of the one-step inputs (w/t)
    one_step_i_code: np.ndarray  # ... of the intention inputs
    open_code: np.ndarray  # ... of the open-loop inputs (w/t)
    open_i_code: np.ndarray

    @classmethod
    def of(cls, ev: EventArrays) -> Features:
        cond = ev.kernel_ids()
        n = len(ev.group)
        prev_cond = np.where(ev.prev >= 0, cond[np.maximum(ev.prev, 0)], -1)
        seq = ev.sequence_matrix()
        prev_int = np.full(n, -1)
        yields = np.zeros(n, dtype=np.int64)
        ali = np.zeros(n, dtype=np.int64)
        mis = np.zeros(n, dtype=np.int64)
        last = np.full(ev.n_groups, -1)
        cy = np.zeros(ev.n_groups, dtype=np.int64)
        ca = np.zeros(ev.n_groups, dtype=np.int64)
        cm = np.zeros(ev.n_groups, dtype=np.int64)
        al = ev.alignment
        for k in range(seq.shape[1]):
            g = np.flatnonzero(seq[:, k] >= 0)
            r = seq[g, k]
            prev_int[r] = last[g]
            cy[g] += (~ev.scooter[r]) & (ev.action[r] == 1)
            ca[g] += ev.scooter[r] & (al[r] == 1)
            cm[g] += ev.scooter[r] & (al[r] == 0)
            yields[r], ali[r], mis[r] = cy[g], ca[g], cm[g]
            asked = ev.scooter[r] & (ev.intention[r] >= 0)
            last[g[asked]] = ev.intention[r[asked]]
        own_al = (ev.scooter & (al == 1)).astype(np.int64)
        own_mis = (ev.scooter & (al == 0)).astype(np.int64)
        pos = np.minimum(ev.event, 9)
        wp, tp = np.maximum(ev.w_prev, 0), np.maximum(ev.t_prev, 0)
        cap = lambda x: np.minimum(x, 9)  # noqa: E731
        one = (wp * N_BINS + tp) * N_CONDITIONS + cond
        one_i = (wp * N_BINS + tp) * (N_CONDITIONS + 1) + (prev_cond + 1)
        hist = (cap(yields) * 10 + cap(ali)) * 10 + cap(mis)
        # the intention is predicted before it is stated: this event's own alignment is excluded
        hist_i = (cap(yields) * 10 + cap(ali - own_al)) * 10 + cap(mis - own_mis)
        open_ = (hist * 10 + pos) * N_CONDITIONS + cond
        open_i = (hist_i * 10 + pos) * (N_CONDITIONS + 1) + (prev_cond + 1)
        return cls(cond, prev_cond, prev_int, pos, yields, ali, mis, one, one_i, open_, open_i)

    def one_hot_inputs(self, ev: EventArrays, rows: np.ndarray, setting: str, target: str) -> np.ndarray:
        """Design matrix (one-hot blocks, plus the history counts for open loop)."""
        blocks = []

        def hot(values, size):
            out = np.zeros((len(rows), size))
            out[np.arange(len(rows)), values] = 1.0
            return out

        if setting == "one_step":
            blocks += [hot(np.maximum(ev.w_prev[rows], 0), N_BINS), hot(np.maximum(ev.t_prev[rows], 0), N_BINS)]
        else:
            ali, mis = self.aligned_so_far[rows], self.misaligned_so_far[rows]
            if target == "i":  # predicted before it is stated: not this event's own alignment
                al = ev.alignment[rows]
                ali, mis = ali - (ev.scooter[rows] & (al == 1)), mis - (ev.scooter[rows] & (al == 0))
            blocks += [
                hot(self.position[rows], 10),
                self.robot_yields[rows, None].astype(float),
                ali[:, None].astype(float),
                mis[:, None].astype(float),
            ]
        if target == "i":
            blocks.append(hot(self.prev_condition[rows] + 1, N_CONDITIONS + 1))
        else:
            blocks.append(hot(self.condition[rows], N_CONDITIONS))
        return np.hstack(blocks)
