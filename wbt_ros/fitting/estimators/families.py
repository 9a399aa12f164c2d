"""Parsimonious CPD families, and the candidates a selection searches.

Why: a tabular CPD such as ``w[k] | w[k-1], al[k], t[k]`` has 72 columns of 5 free numbers
each to fill from 598 transitions; held out, a rider pays for every sparse column.  The
families below describe a whole CPD with a handful of numbers and are then *compiled* into
exactly the 6-bin table the engine, the node, the policies, the exports and the equivalence
tests already use -- nothing downstream changes.

* ``tabular``: the counts plus a Dirichlet prior (BDeu or uniform alpha), as before.
* ``ordinal``: cumulative logit (proportional odds).  ``P(X <= j | u) = logistic(theta_j -
  eta_u)`` with free ordered thresholds ``theta`` and a location ``eta_u = beta . x_u`` linear
  in the parents: a bin-valued parent enters as its value on [0, 1], a binary one as 0/1, the
  previous stated intention as two indicators (unyield, yield; none = 0, 0).
* ``ordinal_cat`` / ``sticky_cat``: the same with a bin-valued parent entering the location as
  5 indicators (a free location per bin) instead of a linear term.
* ``sticky_var``: ``sticky`` with ``logit(pi_u) = rho + gamma . x_u`` (penalised like ``beta``).
* ``sticky_cat_var``: both -- a free location *and* a free stay logit per bin of a bin-valued
  parent.  Why: held out, the answers' stay rate is U-shaped in the previous bin (trust: 0.51,
  0.34, 0.41, 0.46, 0.56, 0.77 from bin 0 to 5), which a stay logit linear in the bin value
  cannot follow; where it errs, the CPD's most likely bin leaves a bin the rider mostly keeps.
* ``sticky_stay_cat``: ``sticky_var`` whose stay logit (only) takes a bin-valued parent as 5
  indicators: the location stays linear, the stay probability is free per previous bin.
* ``logit``: a multinomial logistic regression on the parents as one-hot inputs -- the logistic
  baseline's parametrisation (:mod:`.logit_family`), on the parents the filter can carry
  (:data:`LOGIT_PARENTS`, in the wide layouts of ``definition.WIDE_SPECS``).
* ``logit_pooled``: that regression fitted once on the transitions of both networks, with the
  event's condition one-hot -- the logistic baseline's one-step model itself (it pools scooter
  and robot events); each network's CPD is the fit on its own configurations.
* ``sticky``: ``pi * [X = X_prev] + (1 - pi) * ordinal``: the ordinal CPD mixed with "the
  answer stays in the same bin", which Likert answers often do (persistence is the best
  exact-bin predictor one step ahead).  ``pi = logistic(rho)`` is one more parameter.  Only for
  ``w[k]`` and ``t[k]`` with their own previous state among the parents.

A candidate may also *drop* parents of the engine's CPD (a sub-structure of the paper's
networks): its table is then constant along the dropped parents' axes.

This module is the catalogue (the families, one :class:`Candidate` per way to fit a CPD, and
the search space of each CPD); :mod:`.parametric` fits the parametric families,
:mod:`.family_tables` turns any candidate into fitted tables.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ...model.definition import CPDSpec, base_name, card

FAMILIES = (
    "tabular",
    "ordinal",
    "sticky",
    "ordinal_cat",
    "sticky_cat",
    "sticky_var",
    "sticky_cat_var",
    "sticky_stay_cat",
    "shrunk_sticky",
    "shrunk_sticky_var",
    "shrunk_stay_cat",
    "logit",
    "logit_pooled",
)
#: ``shrunk_*``: the tabular posterior mean under a Dirichlet prior whose *mean* is a parametric
#: fit (this inner family, penalty :data:`SHRINK_INNER_LAM`) and whose strength is ``alpha``
#: pseudo-counts per column: dense columns follow their counts, sparse ones the parametric shape
#: (empirical Bayes).
SHRUNK = {"shrunk_sticky": "sticky", "shrunk_sticky_var": "sticky_var", "shrunk_stay_cat": "sticky_stay_cat"}
SHRINK_INNER_LAM = 0.3
#: Families whose location takes a bin-valued parent as 5 indicators (one per bin above the
#: lowest) instead of one linear term: a location free per bin, still one shared shape.
CATEGORICAL = ("ordinal_cat", "sticky_cat", "sticky_cat_var")
STICKY = ("sticky", "sticky_cat", "sticky_var", "sticky_cat_var", "sticky_stay_cat")
#: Sticky families whose stay probability also varies with the parents (logit linear in the
#: same location features): e.g. answers at the scale's ends may stay more often.
VARYING_STAY = ("sticky_var", "sticky_cat_var", "sticky_stay_cat")
#: Varying-stay families whose stay logit takes bin-valued parents as indicators while the
#: location stays linear in them.
CATEGORICAL_STAY = ("sticky_stay_cat",)


@dataclass(frozen=True)
class Candidate:
    """One way to fit one CPD: its family, the parents it uses and its prior.

    ``prior_kind``: ``bdeu`` (``strength`` = equivalent sample size) or ``dirichlet``
    (``strength`` = alpha per cell) for tabular; ``l2`` (``strength`` = lam) otherwise.
    """

    family: str
    parents: tuple[str, ...]
    prior_kind: str
    strength: float

    def __post_init__(self):
        if self.family not in FAMILIES:
            raise ValueError(f"family must be one of {FAMILIES}, got {self.family!r}")
        ok = {"tabular": ("bdeu", "dirichlet"), **{f: ("column",) for f in SHRUNK}}.get(self.family, ("l2",))
        if self.prior_kind not in ok:
            raise ValueError(f"{self.family} CPDs take a prior in {ok}, got {self.prior_kind!r}")
        if not (self.strength > 0 and np.isfinite(self.strength)):
            raise ValueError(f"prior strength must be positive and finite, got {self.strength!r}")

    def label(self) -> str:
        parents = ", ".join(self.parents) if self.parents else "no parents"
        prior = {"bdeu": "BDeu ESS", "dirichlet": "alpha", "l2": "lam", "column": "pseudo-counts per column"}[
            self.prior_kind
        ]
        return f"{self.family} on {parents}, {prior} {self.strength:g}"

    def as_dict(self) -> dict:
        return {
            "family": self.family,
            "parents": list(self.parents),
            "prior": self.prior_kind,
            "strength": float(self.strength),
        }

    @classmethod
    def from_dict(cls, d: dict) -> Candidate:
        return cls(str(d["family"]), tuple(d["parents"]), str(d["prior"]), float(d["strength"]))


#: Parent sets of the ``logit`` candidates per CPD, each in its (wide) spec's parent order: the
#: logistic baseline's inputs (``w[k-1]``, ``t[k-1]``, the condition), the paper's parents and,
#: for t[k], those without ``w[k-1]``.  Few on purpose: each fit is a (features x classes)^2 Newton
#: system per fold, and the nested selection's time budget is a minute.
LOGIT_PARENTS: dict[tuple[str, str], tuple[tuple[str, ...], ...]] = {
    ("r_dbn", "i[k]"): (("w[k-1]", "ip[k]"), ("w[k-1]",)),
    ("r_dbn", "t[k]"): (("t[k-1]", "aR[k]", "al[k]", "w[k-1]"), ("t[k-1]", "aR[k]", "al[k]")),
    ("r_dbn", "w[k]"): (("w[k-1]", "al[k]", "t[k-1]", "aR[k]"), ("w[k-1]", "al[k]", "t[k]")),
    ("o_dbn", "t[k]"): (("t[k-1]", "w[k-1]", "aO[k]"), ("t[k-1]",)),
    ("o_dbn", "w[k]"): (("w[k-1]", "aO[k]", "t[k-1]"), ("w[k-1]", "aO[k]", "t[k]")),
}
LOGIT_PENALTIES = (0.3, 1.0, 3.0)
#: Parents of the ``logit_pooled`` candidates (:data:`.logit_family.POOLED_PARENTS`): one fit on
#: both networks' transitions, the logistic baseline's one-step model.
POOLED_LOGIT = {
    "w[k]": {"r_dbn": ("w[k-1]", "al[k]", "t[k-1]", "aR[k]"), "o_dbn": ("w[k-1]", "aO[k]", "t[k-1]")},
    "t[k]": {"r_dbn": ("t[k-1]", "aR[k]", "al[k]", "w[k-1]"), "o_dbn": ("t[k-1]", "w[k-1]", "aO[k]")},
}


def logit_candidates(section: str, variable: str, penalties=LOGIT_PENALTIES) -> list[Candidate]:
    """The ``logit`` candidates of one CPD (none for a CPD without :data:`LOGIT_PARENTS`)."""
    out = [
        Candidate("logit", parents, "l2", lam)
        for parents in LOGIT_PARENTS.get((section, variable), ())
        for lam in penalties
    ]
    pooled = POOLED_LOGIT.get(variable, {}).get(section)
    return out + ([Candidate("logit_pooled", pooled, "l2", lam) for lam in penalties] if pooled else [])


def stay_parent(spec: CPDSpec) -> str | None:
    """The previous-slice copy of the variable among the parents (w[k] -> w[k-1]), if any."""
    if not spec.variable.endswith("[k]"):
        return None
    prev = base_name(spec.variable) + "[k-1]"
    return prev if prev in spec.parents else None


def shrink_inner(cand: Candidate) -> Candidate:
    """The parametric fit a ``shrunk_*`` candidate's prior mean comes from."""
    return Candidate(SHRUNK[cand.family], cand.parents, "l2", SHRINK_INNER_LAM)


def parent_subsets(spec: CPDSpec) -> list[tuple[str, ...]]:
    """Every subset of the CPD's parents, in the spec's order (largest first)."""
    out = []
    for r in range(len(spec.parents), -1, -1):
        out += list(itertools.combinations(spec.parents, r))
    return out


def candidates_for(
    spec: CPDSpec,
    tabular_priors=(("bdeu", 1.0), ("bdeu", 5.0), ("bdeu", 20.0), ("dirichlet", 0.5)),
    penalties=(0.03, 0.3, 3.0),
    shrink_strengths=(3.0, 10.0, 30.0),
) -> list[Candidate]:
    """The search space of one CPD: parent subsets x families x priors."""
    out = []
    for parents in parent_subsets(spec):
        for kind, strength in tabular_priors:
            out.append(Candidate("tabular", parents, kind, strength))
        prev = stay_parent(spec)
        has_bins = any(card(p) > 3 for p in parents)
        for lam in penalties:
            for family in ("ordinal", "sticky", "sticky_var") + (
                ("ordinal_cat", "sticky_cat", "sticky_cat_var", "sticky_stay_cat") if has_bins else ()
            ):
                if family in STICKY and (prev is None or prev not in parents):
                    continue
                out.append(Candidate(family, parents, "l2", lam))
        if prev is not None and prev in parents:
            for family in ("shrunk_sticky", "shrunk_sticky_var") + (("shrunk_stay_cat",) if has_bins else ()):
                for alpha in shrink_strengths:
                    out.append(Candidate(family, parents, "column", alpha))
    return out
