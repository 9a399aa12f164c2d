"""The engine's compiled transition matrices for many cross-validation folds at once.

Why: a 5 x 100 evaluation compiles 500 fold models per model it scores (the paper's and the
selected one).  :meth:`~wbt_ros.engine.kernels.CompiledModel.from_model` does it one model at a
time (a few dozen small numpy calls, a fingerprint); here the same products are taken on arrays
with a leading fold axis.  The arithmetic is the same, element by element (products of two
probabilities, one sum of two terms), so every fold's matrices are bit for bit those of
``CompiledModel.from_model`` on that fold's model (``tests/test_fold_kernels.py``).

Only what the evaluation reads is built: :class:`FoldView` has the attributes of a
``CompiledModel`` that :mod:`.predictions` and :mod:`wbt_ros.fitting.paper.protocol` use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...engine.kernel_layout import N_CONTEXT_KERNELS, N_CONTEXT_MARGINAL, N_STATED
from ...engine.kernels import N_JOINT
from ...model.definition import ALTERNATIVE_SPECS, N_BINS, CPDSpec, alignment, widen_for
from ...model.model_file import spec_for
from ..data.event_arrays import EventArrays
from ..estimators.structures import O_DBN, R_DBN, ROOTS, CountLayout, Prior, cpd_from_counts
from .predictions import ScoredRows


@dataclass(frozen=True)
class FoldView:
    """One fold's compiled matrices (views into :class:`FoldKernels`), shaped as in CompiledModel."""

    prior_wt: np.ndarray
    p_intention_by_context: np.ndarray
    intention_by_context: np.ndarray
    r_joint: np.ndarray
    r_joint_marg_by_context: np.ndarray
    o_joint: np.ndarray
    uses_previous_intention: bool

    @property
    def r_joint_marg(self) -> np.ndarray:
        return self.r_joint_marg_by_context[0]

    @property
    def intention_by_state(self) -> np.ndarray:
        return self.intention_by_context[0]


@dataclass(frozen=True)
class FoldKernels:
    """Compiled matrices of ``n`` fold models, fold axis first (shapes as in CompiledModel)."""

    prior_wt: np.ndarray  # (n, 36)
    p_intention_by_context: np.ndarray  # (n, 3, 2, 6)
    intention_by_context: np.ndarray  # (n, 3, 2, 36)
    r_joint: np.ndarray  # (n, 2, 2, 36, 36)
    r_joint_marg_by_context: np.ndarray  # (n, 3, 2, 36, 36)
    o_joint: np.ndarray  # (n, 2, 36, 36)
    uses_previous_intention: bool

    def __len__(self) -> int:
        return len(self.prior_wt)

    def rows(self, first: int, n: int) -> FoldKernels:
        """Folds ``first .. first + n - 1`` (views)."""
        sl = slice(first, first + n)
        return FoldKernels(
            self.prior_wt[sl],
            self.p_intention_by_context[sl],
            self.intention_by_context[sl],
            self.r_joint[sl],
            self.r_joint_marg_by_context[sl],
            self.o_joint[sl],
            self.uses_previous_intention,
        )

    def fold(self, f: int) -> FoldView:
        return FoldView(
            self.prior_wt[f],
            self.p_intention_by_context[f],
            self.intention_by_context[f],
            self.r_joint[f],
            self.r_joint_marg_by_context[f],
            self.o_joint[f],
            self.uses_previous_intention,
        )


def _joint_kernels(p_t: np.ndarray, p_w: np.ndarray) -> np.ndarray:
    """``engine.kernels._joint_kernel`` with a fold axis: ``p_t[f, t', t, w]``, ``p_w[f, w', w, t', t]``."""
    return np.einsum("fqtw,fvwqt->fwtvq", p_t, p_w).reshape(len(p_t), N_JOINT, N_JOINT)


def _wide(tables: dict, section: str, variable: str) -> np.ndarray:
    """A fold table ``(n, card, *parents)`` of the definition's or an alternative spec (told apart
    by its shape, as ``WBTModel.spec`` does) in the filter's wide layout."""
    table = tables[(section, variable)]
    for spec in (spec_for(section, variable),) + ALTERNATIVE_SPECS.get((section, variable), ()):
        if table.shape[1:] == spec.tensor_shape:
            return widen_for(section, table, spec, lead=1)
    raise ValueError(f"{section}/{variable}: table shape {table.shape[1:]} matches no allowed spec")


def compile_folds(tables: dict[tuple[str, str], np.ndarray]) -> FoldKernels:
    """Compile fold tables ``{(section, variable): (n, card, *parent_cards)}`` of the rider's CPDs.

    Needs ``initial`` t[k-1], w[k-1] and ``r_dbn`` i[k] (with or without the ``ip[k]`` parent),
    t[k], w[k] and ``o_dbn`` t[k], w[k] (wO is not evaluated); a transition table may have the
    definition's parents or the wide ones (``definition.WIDE_SPECS``).
    """
    p_t0 = tables[("initial", "t[k-1]")]  # (n, 6)
    p_w0 = tables[("initial", "w[k-1]")]  # (n, w, t)
    n = len(p_t0)
    prior_wt = (p_w0 * p_t0[:, None, :]).reshape(n, N_JOINT)
    p_i_ctx = tables[("r_dbn", "i[k]")]  # (n, i, w) or (n, i, w, ip)
    uses_ip = p_i_ctx.ndim == 4
    if not uses_ip:
        p_i_ctx = np.repeat(p_i_ctx[:, :, :, None], 3, axis=3)
    p_t_r = _wide(tables, "r_dbn", "t[k]")  # (n, t', t, aR, al, w)
    p_w_r = _wide(tables, "r_dbn", "w[k]")  # (n, w', w, al, t', t, aR)
    r_joint = np.empty((n, 2, 2, N_JOINT, N_JOINT))
    for a in range(2):
        for al in range(2):
            r_joint[:, a, al] = _joint_kernels(p_t_r[:, :, :, a, al, :], p_w_r[:, :, :, al, :, :, a])
    intention_by_context = np.stack([np.repeat(p_i_ctx[:, :, :, c], N_BINS, axis=2) for c in range(3)], axis=1)
    marg = np.empty((n, 3, 2, N_JOINT, N_JOINT))
    for c in range(3):
        for a in range(2):
            # CompiledModel sums the two intentions' terms with Python's sum(): 0 + x0 + x1
            marg[:, c, a] = (
                0
                + intention_by_context[:, c, 0][:, :, None] * r_joint[:, a, alignment(0, a)]
                + intention_by_context[:, c, 1][:, :, None] * r_joint[:, a, alignment(1, a)]
            )
    p_t_o = _wide(tables, "o_dbn", "t[k]")  # (n, t', t, w, aO)
    p_w_o = _wide(tables, "o_dbn", "w[k]")  # (n, w', w, aO, t', t)
    o_joint = np.stack([_joint_kernels(p_t_o[:, :, :, :, a], p_w_o[:, :, :, a, :, :]) for a in range(2)], axis=1)
    return FoldKernels(prior_wt, np.moveaxis(p_i_ctx, 3, 1), intention_by_context, r_joint, marg, o_joint, uses_ip)


def count_tables(counts: np.ndarray, layout: CountLayout, prior: Prior) -> dict[tuple[str, str], np.ndarray]:
    """The paper structure's rider tables of every fold from its counts ``(n, layout.size)``:
    the posterior means of :func:`.fold_models.model_from_counts`, fold axis first."""

    def cpd(key: str, spec: CPDSpec) -> np.ndarray:
        return cpd_from_counts(counts[:, layout.bounds(key, spec)], spec, prior)

    out = {("initial", "t[k-1]"): cpd("initial", ROOTS[0]), ("initial", "w[k-1]"): cpd("initial", ROOTS[1])}
    out.update({("r_dbn", s.variable): cpd("r", s) for s in R_DBN.cpds[2:]})
    out.update({("o_dbn", s.variable): cpd("o", s) for s in O_DBN.cpds[2:]})
    return out


def kernel_stacks(kernels: FoldKernels) -> np.ndarray:
    """``kernel_layout.context_kernel_stack`` of every fold, stacked: ``(n * N_CONTEXT_KERNELS, 36,
    36)``; fold f's kernel id k is row ``f * N_CONTEXT_KERNELS + k``."""
    n = len(kernels)
    return np.concatenate(
        [
            kernels.r_joint.reshape(n, N_STATED, N_JOINT, N_JOINT),
            kernels.r_joint_marg_by_context.reshape(n, N_CONTEXT_MARGINAL, N_JOINT, N_JOINT),
            kernels.o_joint,
        ],
        axis=1,
    ).reshape(n * N_CONTEXT_KERNELS, N_JOINT, N_JOINT)


def predict_repeat(
    kernels: FoldKernels,
    first: int,
    n_folds: int,
    fold_of_group: np.ndarray,
    ev: EventArrays,
    scored: ScoredRows,
    seq: np.ndarray,
    kid: np.ndarray,
    positions: tuple[np.ndarray, np.ndarray, np.ndarray],
    preds: dict,
) -> None:
    """One repeat's held-out one-step and open-loop predictions, every fold at once.

    Fold f's model is ``kernels`` row ``first + f``; ``fold_of_group`` the fold of every rider;
    ``positions``: event row -> position among the scored w, t, i rows (-1 = not scored).  The
    same numbers as the engine's models fold by fold (``tests/fold_reference.py``): every row's
    arithmetic is the same (a matrix-vector product whose rounding depends on the batch --
    P(yield) of a model without an ``ip`` context -- is taken fold by fold, on the same rows in
    the same order).
    """
    repeat = kernels.rows(first, n_folds)
    stack = kernel_stacks(repeat)
    _one_step_repeat(repeat, stack, fold_of_group, ev, scored, kid, preds["one_step"])
    _open_loop_repeat(
        kernels, first, n_folds, stack, repeat, fold_of_group, ev, seq, kid, positions, preds["open_loop"]
    )


def _one_step_repeat(repeat: FoldKernels, stack, fold_of_group, ev, scored, kid, out) -> None:
    """:func:`wbt_ros.fitting.crossval.one_step.one_step` of every fold's test riders at once."""
    row_fold = fold_of_group[ev.group]
    gid = row_fold * N_CONTEXT_KERNELS + kid
    s_prev = ev.w_prev * N_BINS + ev.t_prev
    for rows, axis, target in ((scored.w, 2, "w"), (scored.t, 1, "t")):
        joint = stack[gid[rows], s_prev[rows]].reshape(len(rows), N_BINS, N_BINS)
        getattr(out, target)[:] = joint.sum(axis=axis)
    ri = scored.i
    out.i[:] = repeat.p_intention_by_context[row_fold[ri], ev.prev_intention[ri], 1, ev.w_prev[ri]]


def _open_loop_repeat(kernels, first, n_folds, stack, repeat, fold_of_group, ev, seq, kid, positions, out) -> None:
    """:func:`wbt_ros.fitting.crossval.open_loop.open_loop` of every rider, each with its fold's model."""
    by_context = repeat.intention_by_context  # (F, ip, i, 36)
    gfold = fold_of_group[np.arange(len(fold_of_group))]
    belief = kernels.prior_wt[first + gfold].copy()
    uses_ip = kernels.uses_previous_intention
    pos_w, pos_t, pos_i = positions
    for k in range(1, seq.shape[1]):
        rows = seq[:, k]
        live = rows >= 0
        if not live.any():
            break
        r = rows[live]
        b = belief[live]
        f_r = gfold[live]
        p_yes = np.full(len(r), np.nan)
        sc = ev.scooter[r]
        if sc.any():
            ctx = ev.prev_intention[r] if uses_ip else np.zeros(len(r), dtype=np.int64)
            if uses_ip:
                p_yes[sc] = np.einsum("ns,ns->n", b[sc], by_context[f_r[sc], ctx[sc], 1])
            else:
                for f in range(n_folds):
                    sel = sc & (f_r == f)
                    if sel.any():
                        p_yes[sel] = b[sel] @ by_context[f, 0, 1]
            known = sc & (ev.intention[r] >= 0)
            if known.any():
                lik = by_context[f_r[known], ctx[known], ev.intention[r[known]]]
                post = b[known] * lik
                b[known] = post / post.sum(axis=1, keepdims=True)
        b = np.einsum("ni,nij->nj", b, stack[f_r * N_CONTEXT_KERNELS + kid[r]])
        belief[live] = b
        joint = b.reshape(len(r), N_BINS, N_BINS)
        for target, pos, values in (
            ("w", pos_w, joint.sum(axis=2)),
            ("t", pos_t, joint.sum(axis=1)),
            ("i", pos_i, p_yes),
        ):
            sel = pos[r] >= 0
            getattr(out, target)[pos[r[sel]]] = values[sel]
