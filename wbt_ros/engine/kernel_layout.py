"""Which of a compiled model's 36x36 rider transitions each event takes: the kernel numbering.

One event moves the rider's joint (w, t) belief by one matrix of :class:`~.kernels.CompiledModel`,
chosen by the event's discrete context: a scooter event with its action and, when the rider
stated an intention, the alignment; a scooter event without a stated intention (the intention
marginalised, per previous-stated-intention context ``ip`` for models whose intention depends on
it); a robot event with the robot's action.  Batched consumers (the evaluation, the baselines'
"condition" input) stack every matrix in one array and index it by one kernel id per event; this
module is the one place that fixes that numbering, and its sizes come from the model definition's
cardinalities.
"""

from __future__ import annotations

import numpy as np

from ..model.definition import card
from .kernels import N_JOINT, CompiledModel

#: Scooter kernels with a stated intention: one per (action, alignment), id ``action * N_ALIGNMENTS + alignment``.
N_ALIGNMENTS = card("al[k]")
N_STATED = card("aR[k]") * N_ALIGNMENTS
#: Kernels of :func:`kernel_ids`: stated (action, alignment), then not stated (per action), then robot (per action).
N_KERNELS = N_STATED + card("aR[k]") + card("aO[k]")
#: Not-stated scooter kernels of :func:`context_kernel_ids`: one per (``ip`` context, action).
N_CONTEXT_MARGINAL = card("ip[k]") * card("aR[k]")
#: Kernels of :func:`context_kernel_ids`: as :data:`N_KERNELS` with "not stated" per ``ip`` context.
N_CONTEXT_KERNELS = N_STATED + N_CONTEXT_MARGINAL + card("aO[k]")


def kernel_stack(cm: CompiledModel) -> np.ndarray:
    """All rider transitions of ``cm``, ``(N_KERNELS, 36, 36)``, indexed by :func:`kernel_ids`.

    0..3: scooter with action a and alignment al (id a*2+al); 4..5: scooter, intention not
    stated (id 4+a); 6..7: robot with action a (id 6+a).
    """
    return np.concatenate([cm.r_joint.reshape(N_STATED, N_JOINT, N_JOINT), cm.r_joint_marg, cm.o_joint])


def kernel_ids(scooter: np.ndarray, action: np.ndarray, alignment: np.ndarray) -> np.ndarray:
    """Kernel id of every event in :func:`kernel_stack`; ``alignment`` is -1 where no intention was stated."""
    n_marg = card("aR[k]")
    return np.where(
        scooter,
        np.where(alignment >= 0, action * N_ALIGNMENTS + np.maximum(alignment, 0), N_STATED + action),
        N_STATED + n_marg + action,
    )


def context_kernel_stack(cm: CompiledModel) -> np.ndarray:
    """:func:`kernel_stack` with the not-stated scooter steps per ``ip`` context, ``(N_CONTEXT_KERNELS, 36, 36)``.

    0..3 as there; 4 + ctx * 2 + a: scooter, intention not stated, ``ip`` state ctx; 10 + a:
    robot.  For a model whose intention ignores ``ip`` the contexts coincide.
    """
    return np.concatenate(
        [
            cm.r_joint.reshape(N_STATED, N_JOINT, N_JOINT),
            cm.r_joint_marg_by_context.reshape(N_CONTEXT_MARGINAL, N_JOINT, N_JOINT),
            cm.o_joint,
        ]
    )


def context_kernel_ids(
    scooter: np.ndarray, action: np.ndarray, alignment: np.ndarray, prev_intention: np.ndarray
) -> np.ndarray:
    """Kernel id of every event in :func:`context_kernel_stack` (``prev_intention``: ``ip`` state)."""
    n_ar = card("aR[k]")
    return np.where(
        scooter,
        np.where(
            alignment >= 0,
            action * N_ALIGNMENTS + np.maximum(alignment, 0),
            N_STATED + prev_intention * n_ar + action,
        ),
        N_STATED + card("ip[k]") * n_ar + action,
    )
