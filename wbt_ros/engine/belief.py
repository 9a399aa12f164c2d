"""The belief state and the pure, exact filtering steps on it.

Every function returns a new :class:`Belief`; nothing mutates in place, so a rejected input
can never leave a half-updated belief behind.  Probabilities are over bins; "means" are on
[0, 1] (bin values 0, 0.2, ..., 1.0).
"""

from __future__ import annotations

from dataclasses import FrozenInstanceError, dataclass
from typing import NamedTuple

import numpy as np

from ..model.definition import ALIGNED, BIN_VALUES, N_BINS, NOT_ALIGNED, YIELD
from .kernels import N_JOINT, CompiledModel


class ImpossibleEvidence(ValueError):
    """Evidence with zero probability under the current belief (cannot be conditioned on)."""


class _Fields(NamedTuple):
    wt: np.ndarray
    wo: np.ndarray


class Belief(_Fields):
    """``wt``: P(w, t) flattened (index w * 6 + t), ``wo``: P(wO).

    Immutable like the frozen dataclass it was (same ``==``, ``repr``, unhashable, assignment
    raises ``FrozenInstanceError``, pickles as ``Belief(wt, wo)``).  A tuple of its two arrays
    underneath, so the steps below build one at C level (``tuple.__new__``, as ``TrackerSnapshot``
    is built) rather than through a Python ``__init__``: a rewind builds one per re-applied belief
    step.  Read it by field name (``wt``, ``wo``: the NamedTuple's C-level getters), never by position.
    """

    __slots__ = ()

    def __setattr__(self, name: str, value: object) -> None:
        raise FrozenInstanceError(f"cannot assign to field {name!r}")

    def __delattr__(self, name: str) -> None:
        raise FrozenInstanceError(f"cannot delete field {name!r}")

    def __eq__(self, other: object) -> bool:
        if other.__class__ is not self.__class__:
            return NotImplemented
        assert isinstance(other, Belief)
        return (self.wt, self.wo) == (other.wt, other.wo)

    def __ne__(self, other: object) -> bool:
        eq = self.__eq__(other)
        return eq if eq is NotImplemented else not eq

    __hash__ = None  # type: ignore[assignment]  # arrays: unhashable, as the dataclass was

    def __repr__(self) -> str:
        return f"Belief(wt={self.wt!r}, wo={self.wo!r})"

    def __reduce__(self):  # pickle and copy through the constructor (not as a plain tuple)
        return Belief, (self.wt, self.wo)

    @property
    def joint(self) -> np.ndarray:
        """P(w, t) as a 6x6 array indexed [w, t]."""
        return self.wt.reshape(N_BINS, N_BINS)

    @property
    def w(self) -> np.ndarray:
        return self.joint.sum(axis=1)

    @property
    def t(self) -> np.ndarray:
        return self.joint.sum(axis=0)


#: ``_new_tuple(Belief, (wt, wo))`` is ``Belief(wt, wo)`` without the NamedTuple's Python-level
#: ``__new__``: the steps below build their result so.
_new_tuple = tuple.__new__


def prior(cm: CompiledModel) -> Belief:
    return Belief(cm.prior_wt.copy(), cm.prior_wo.copy())


#: ``ndarray.sum`` without its Python-level wrapper (``numpy._core._methods._sum``): the same
#: reduction (pairwise summation), ~0.1 µs less per conditioning step.
_sum = np.add.reduce


def _normalised(vec: np.ndarray, what: str) -> np.ndarray:
    """``vec / vec.sum()``, divided in place: ``vec`` is the caller's fresh product (no second
    array; the same quotients)."""
    total = _sum(vec)
    if not total > 0.0:
        raise ImpossibleEvidence(f"{what} has probability 0 under the current belief")
    vec /= total
    return vec


def robot_step(cm: CompiledModel, b: Belief, action: int) -> Belief:
    """O-DBN event: the robot contributes ``action``."""
    return _new_tuple(Belief, (b.wt.dot(cm.o_rows[action]), b.wo.dot(cm.o_other)))


def condition_on_intention(cm: CompiledModel, b: Belief, intention: int, context: int = 0) -> Belief:
    """Evidence ``i[k] = intention``: informative about w[k-1] through P(i | w[k-1], ip).

    ``context``: the previous stated intention's ``ip`` state (0 = none), which selects the
    column of an intention CPD that depends on it (models without it ignore ``context``).
    """
    return _new_tuple(Belief, (_normalised(b.wt * cm.intention_rows[context][intention], "this intention"), b.wo))


def scooter_step(cm: CompiledModel, b: Belief, action: int, intention: int | None, context: int = 0) -> Belief:
    """R-DBN event.  ``b`` must already be conditioned on ``intention`` when it is known."""
    if intention is None:
        wt = b.wt.dot(cm.r_marg_rows[context][action])
    else:
        wt = b.wt.dot(cm.r_rows[action][ALIGNED if intention == action else NOT_ALIGNED])  # definition.alignment
    return _new_tuple(Belief, (wt, b.wo.dot(cm.r_other_rows[action])))


def condition_on_joint_likelihood(b: Belief, likelihood: np.ndarray, what: str) -> Belief:
    """Multiply P(w, t) by a likelihood over the 36 joint states and renormalise."""
    return _new_tuple(Belief, (_normalised(b.wt * likelihood, what), b.wo))


def condition_on_bin(b: Belief, variable: str, index: int) -> Belief:
    """Hard evidence ``variable = index`` (``'w'`` or ``'t'``, the current slice)."""
    mask = np.zeros((N_BINS, N_BINS))
    if variable == "w":
        mask[index, :] = 1.0
    elif variable == "t":
        mask[:, index] = 1.0
    else:
        raise KeyError(variable)
    return condition_on_joint_likelihood(b, mask.reshape(N_JOINT), f"{variable} in bin {index}")


def p_intention_yield(cm: CompiledModel, b: Belief, context: int = 0) -> float:
    """P(i[k] = yield) for the next scooter event, under the current belief."""
    return float(b.wt @ cm.intention_by_context[context, YIELD])


@dataclass(frozen=True)
class Summary:
    """Means and standard deviations on [0, 1], most likely bins, P(intention = yield)."""

    mean_w: float
    mean_t: float
    mean_wo: float
    sd_w: float
    sd_t: float
    sd_wo: float
    map_w: int
    map_t: int
    map_wo: int
    p_intention_yield: float

    def as_dict(self) -> dict[str, float]:
        return dict(self.__dict__)


def moments(p: np.ndarray) -> tuple[float, float]:
    """(mean, sd) on [0, 1] of a distribution over the bins."""
    return _moments(p)


def _moments(p: np.ndarray) -> tuple[float, float]:
    mean = float(p @ BIN_VALUES)
    var = float(p @ (BIN_VALUES - mean) ** 2)
    return mean, float(np.sqrt(max(var, 0.0)))


def summarise(cm: CompiledModel, b: Belief, p_yield: float | None = None, context: int = 0) -> Summary:
    """``p_yield`` overrides P(intention = yield) when the intention is already observed."""
    pw, pt = b.w, b.t
    (mw, sw), (mt, st), (mo, so) = _moments(pw), _moments(pt), _moments(b.wo)
    return Summary(
        mw,
        mt,
        mo,
        sw,
        st,
        so,
        int(np.argmax(pw)),
        int(np.argmax(pt)),
        int(np.argmax(b.wo)),
        p_intention_yield(cm, b, context) if p_yield is None else float(p_yield),
    )
