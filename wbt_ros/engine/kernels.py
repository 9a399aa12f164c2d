"""A model compiled into the few dense matrices the filter and the decision rule need.

The rider's belief is the joint ``P(w, t)`` flattened to 36 states (index ``w * 6 + t``)
because the in-slice edge ``t -> w`` couples them; the other road user's ``P(wO)`` is a
separate 6-vector (no path links it to ``w, t`` once actions are observed or decided).
One event is then one 36x36 mat-vec: cheap enough for a per-message path in Python.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from ..model.definition import BIN_VALUES, N_BINS, alignment
from ..model.model_file import WBTModel

N_JOINT = N_BINS * N_BINS
#: Utility over the 36 joint states (w', t'): U = w' and U = t'.
W_OF_STATE = np.repeat(BIN_VALUES, N_BINS)
T_OF_STATE = np.tile(BIN_VALUES, N_BINS)


def _joint_kernel(p_t: np.ndarray, p_w: np.ndarray) -> np.ndarray:
    """``K[(w,t),(w',t')] = P(t' | t, w, .) P(w' | w, t', t, .)`` for fixed discrete context.

    ``p_t[t', t, w]`` and ``p_w[w', w, t', t]`` (the wide layouts of ``definition.WIDE_SPECS``;
    the paper's tables are constant along the added axes).  Every entry is one product, so the
    kernel of a widened paper table is the paper's kernel bit for bit.
    """
    return np.einsum("qtw,vwqt->wtvq", p_t, p_w).reshape(N_JOINT, N_JOINT)


@dataclass(frozen=True)
class CompiledModel:
    """Transition matrices of both networks; rows are "from", columns "to"."""

    model: WBTModel
    prior_wt: np.ndarray  # (36,) P(w[k-1], t[k-1]) of the initial slice
    prior_wo: np.ndarray  # (6,)
    p_intention: np.ndarray  # (2, 6): P(i[k] | w[k-1]) with no previous stated intention
    intention_by_state: np.ndarray  # (2, 36): P(i | w) repeated over t (no previous intention)
    r_joint: np.ndarray  # (2 aR, 2 al, 36, 36): rider step given action and alignment
    r_joint_marg: np.ndarray  # (2 aR, 36, 36): intention marginalised through P(i | w[k-1])
    r_other: np.ndarray  # (2 aR, 6, 6): wO step of a scooter event
    o_joint: np.ndarray  # (2 aO, 36, 36)
    o_other: np.ndarray  # (6, 6): wO step of a robot event
    fingerprint: str
    #: By previous stated intention ``ip`` (0 none, 1 unyield, 2 yield; see
    #: ``definition.previous_intention_state``): the same three tables per context.  For a model
    #: whose intention ignores ``ip`` (the paper's) the three contexts are identical.
    p_intention_by_context: np.ndarray  # (3, 2, 6)
    intention_by_context: np.ndarray  # (3, 2, 36)
    r_joint_marg_by_context: np.ndarray  # (3, 2 aR, 36, 36)
    uses_previous_intention: bool = False
    #: The kernel rows the per-event steps of ``belief`` use, as tuples of views of the arrays
    #: above (the same memory, so every product is bit for bit the one on the array): indexing a
    #: tuple costs ~0.02 µs where ``o_joint[action]`` builds a new view (~0.2-0.35 µs) per step.
    o_rows: tuple[np.ndarray, ...] = field(init=False, repr=False, compare=False)  # [aO]
    r_rows: tuple[tuple[np.ndarray, ...], ...] = field(init=False, repr=False, compare=False)  # [aR][al]
    r_marg_rows: tuple[tuple[np.ndarray, ...], ...] = field(init=False, repr=False, compare=False)  # [ip][aR]
    r_other_rows: tuple[np.ndarray, ...] = field(init=False, repr=False, compare=False)  # [aR]
    intention_rows: tuple[tuple[np.ndarray, ...], ...] = field(init=False, repr=False, compare=False)  # [ip][i]

    def __post_init__(self) -> None:
        rows = {
            "o_rows": tuple(self.o_joint),
            "r_rows": tuple(tuple(by_alignment) for by_alignment in self.r_joint),
            "r_marg_rows": tuple(tuple(by_action) for by_action in self.r_joint_marg_by_context),
            "r_other_rows": tuple(self.r_other),
            "intention_rows": tuple(tuple(by_i) for by_i in self.intention_by_context),
        }
        for name, value in rows.items():
            object.__setattr__(self, name, value)  # frozen: the one place these are set

    def __reduce__(self):  # rebuilt through __init__, so the rows are views of the unpickled arrays
        return type(self), tuple(getattr(self, f.name) for f in fields(self) if f.init)

    @classmethod
    def from_model(cls, model: WBTModel) -> CompiledModel:
        p_t0 = model.tensor("initial", "t[k-1]")  # (6,)
        p_w0 = model.tensor("initial", "w[k-1]")  # (w, t)
        prior_wt = (p_w0 * p_t0[None, :]).reshape(N_JOINT)
        prior_wo = model.tensor("initial", "wO[k-1]").copy()

        p_i_ctx = model.tensor("r_dbn", "i[k]")  # (i, w) or (i, w, ip)
        uses_ip = p_i_ctx.ndim == 3
        if not uses_ip:
            p_i_ctx = np.repeat(p_i_ctx[:, :, None], 3, axis=2)
        p_i = p_i_ctx[:, :, 0]
        p_t_r = model.wide_tensor("r_dbn", "t[k]")  # (t', t, aR, al, w)
        p_w_r = model.wide_tensor("r_dbn", "w[k]")  # (w', w, al, t', t, aR)
        p_wo_r = model.tensor("r_dbn", "wO[k]")  # (wO', wO, aR)
        r_joint = np.empty((2, 2, N_JOINT, N_JOINT))
        for a in range(2):
            for al in range(2):
                r_joint[a, al] = _joint_kernel(p_t_r[:, :, a, al, :], p_w_r[:, :, al, :, :, a])
        intention_by_context = np.stack([np.repeat(p_i_ctx[:, :, c], N_BINS, axis=1) for c in range(3)])
        r_joint_marg_by_context = np.empty((3, 2, N_JOINT, N_JOINT))
        for c in range(3):
            for a in range(2):
                r_joint_marg_by_context[c, a] = sum(
                    intention_by_context[c, i][:, None] * r_joint[a, alignment(i, a)] for i in range(2)
                )
        intention_by_state = intention_by_context[0].copy()
        r_joint_marg = r_joint_marg_by_context[0].copy()
        r_other = np.stack([p_wo_r[:, :, a].T for a in range(2)])

        p_t_o = model.wide_tensor("o_dbn", "t[k]")  # (t', t, w, aO)
        p_w_o = model.wide_tensor("o_dbn", "w[k]")  # (w', w, aO, t', t)
        o_joint = np.stack([_joint_kernel(p_t_o[:, :, :, a], p_w_o[:, :, a, :, :]) for a in range(2)])
        o_other = model.tensor("o_dbn", "wO[k]").T.copy()

        arrays = dict(
            prior_wt=prior_wt,
            prior_wo=prior_wo,
            p_intention=p_i.copy(),
            intention_by_state=intention_by_state,
            r_joint=r_joint,
            r_joint_marg=r_joint_marg,
            r_other=r_other,
            o_joint=o_joint,
            o_other=o_other,
            p_intention_by_context=np.moveaxis(p_i_ctx, 2, 0).copy(),
            intention_by_context=intention_by_context,
            r_joint_marg_by_context=r_joint_marg_by_context,
        )
        for arr in arrays.values():
            arr.setflags(write=False)
        return cls(model=model, fingerprint=model.fingerprint(), uses_previous_intention=uses_ip, **arrays)
