"""The fitted model as a generative rider: latent w, t, wO, intentions and self-reports.

The story is the one the model was fitted on (and :mod:`wbt_ros.fitting.data.synthetic` samples):
the state before the first event is drawn from the initial slice; a scooter event draws the
intention from ``P(i | w[k-1])`` (``P(i | w[k-1], ip)`` for a model whose intention depends on
the rider's previous stated intention ``ip``, which the caller carries), then
``t[k] | t[k-1], aR, al``, ``w[k] | w[k-1], al, t[k]`` and ``wO[k] | wO[k-1], aR``; a robot
event draws ``t[k] | t[k-1]``, ``w[k] | w[k-1], aO, t[k]`` and ``wO[k] | wO[k-1]``.  A
model whose selection picked a CPD on the filter's wider parents (``definition.WIDE_SPECS``, e.g.
``logit_pooled`` for ``w[k] | w[k-1], al, t[k-1], aR``) draws from that table: the transitions
are read in the wide layout, which holds every layout a selection can write (the engine's
tables are the same numbers, constant along the parents they lack).  A
self-report of a true bin ``b`` is bin ``j`` with probability ``M[j, b]`` of the report
likelihood (the node's own assumption), given as a Likert value inside bin ``j``.  Every draw
takes its uniform number from the caller, so policies compared on the same uniforms see the
same riders (common random numbers).  numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.definition import LIKERT_EDGES, LIKERT_MAX, LIKERT_MIN, N_BINS
from ..model.model_file import WBTModel

#: A Likert value inside each bin (the middle of its interval): reports are binned back exactly.
BIN_LIKERT = (np.maximum(LIKERT_EDGES[:-1], LIKERT_MIN) + np.minimum(LIKERT_EDGES[1:], LIKERT_MAX)) / 2.0


def draw(cum_rows: np.ndarray, u: np.ndarray) -> np.ndarray:
    """One categorical draw per row from cumulative probabilities ``cum_rows`` (n, card)."""
    return np.minimum((u[:, None] * cum_rows[:, -1:] > cum_rows).sum(axis=1), cum_rows.shape[1] - 1)


@dataclass(frozen=True)
class GenerativeRider:
    """Cumulative CPD tables of a model, indexed by parents, last axis = the drawn variable."""

    t0: np.ndarray  # (6,)
    w0: np.ndarray  # (t, w)
    wo0: np.ndarray  # (6,)
    p_yield: np.ndarray  # (w, ip) P(i = yield | w[k-1], ip); the three ip columns equal without ip
    # the rider transitions in the wide layout (definition.WIDE_SPECS), drawn variable last
    t_r: np.ndarray  # (t, aR, al, w, t')
    w_r: np.ndarray  # (w, al, t', t, aR, w')
    wo_r: np.ndarray  # (wO, aR, wO')
    t_o: np.ndarray  # (t, w, aO, t')
    w_o: np.ndarray  # (w, aO, t', t, w')
    wo_o: np.ndarray  # (wO, wO')

    @classmethod
    def from_model(cls, model: WBTModel) -> GenerativeRider:
        c = lambda x, axis: np.cumsum(np.moveaxis(x, axis, -1), axis=-1)  # noqa: E731
        return cls(
            t0=np.cumsum(model.tensor("initial", "t[k-1]")),
            w0=c(model.tensor("initial", "w[k-1]"), 0),
            wo0=np.cumsum(model.tensor("initial", "wO[k-1]")),
            p_yield=_p_yield_by_context(model.tensor("r_dbn", "i[k]")),
            t_r=c(model.wide_tensor("r_dbn", "t[k]"), 0),
            w_r=c(model.wide_tensor("r_dbn", "w[k]"), 0),
            wo_r=c(model.tensor("r_dbn", "wO[k]"), 0),
            t_o=c(model.wide_tensor("o_dbn", "t[k]"), 0),
            w_o=c(model.wide_tensor("o_dbn", "w[k]"), 0),
            wo_o=c(model.tensor("o_dbn", "wO[k]"), 0),
        )

    def initial(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(w, t, wO) bins from uniforms ``u`` of shape (3, n)."""
        n = u.shape[1]
        t = draw(np.broadcast_to(self.t0, (n, N_BINS)), u[0])
        w = draw(self.w0[t], u[1])
        wo = draw(np.broadcast_to(self.wo0, (n, N_BINS)), u[2])
        return w, t, wo

    def intention(self, w: np.ndarray, u: np.ndarray, context=None) -> np.ndarray:
        """The rider's intention (0/1) given w[k-1] bins and ``context``, the ``ip`` states (None = none)."""
        ctx = np.zeros(len(w), dtype=np.int64) if context is None else np.asarray(context, dtype=np.int64)
        return (u < self.p_yield[w, ctx]).astype(np.int64)

    def scooter(self, w, t, wo, action, intention, u) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Next (w, t, wO) after the scooter's ``action``; ``u`` (3, n) uniforms for t, w, wO."""
        al = (intention == action).astype(np.int64)
        t2 = draw(self.t_r[t, action, al, w], u[0])
        w2 = draw(self.w_r[w, al, t2, t, action], u[1])
        wo2 = draw(self.wo_r[wo, action], u[2])
        return w2, t2, wo2

    def robot(self, w, t, wo, action, u) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t2 = draw(self.t_o[t, w, action], u[0])
        w2 = draw(self.w_o[w, action, t2, t], u[1])
        wo2 = draw(self.wo_o[wo], u[2])
        return w2, t2, wo2


def _p_yield_by_context(p_i: np.ndarray) -> np.ndarray:
    """(6, 3) P(i = yield | w[k-1], ip) from an intention tensor (i, w) or (i, w, ip)."""
    p = p_i[1]
    return np.repeat(p[:, None], 3, axis=1) if p.ndim == 1 else p.copy()


def report_values(true_bins: np.ndarray, matrix: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Likert 1..7 self-reports of ``true_bins`` drawn from ``matrix[j, b]`` (columns sum to 1)."""
    cum = np.cumsum(matrix.T, axis=1)  # (true bin, reported bin)
    return BIN_LIKERT[draw(cum[true_bins], u)]
