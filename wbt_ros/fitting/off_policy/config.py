"""The off-policy evaluation's settings and the policies it evaluates."""

from __future__ import annotations

from dataclasses import dataclass

#: P(yield) of every study decision: the study assigned the scooter's action by design.
STUDY_PROPENSITY = 0.5


@dataclass(frozen=True)
class OPEConfig:
    """Folds, seed, bootstrap resamples, the logged propensity, the policies' yield cost and
    horizon, and the fold models' prior."""

    folds: int = 5
    seed: int = 0
    bootstrap: int = 2000
    propensity: float = STUDY_PROPENSITY
    yield_cost: float = 0.0
    horizon: int = 3
    prior: str = "bdeu"
    ess: float = 20.0
    alpha: float | None = None


#: (name, description) of every policy evaluated, in report order.
POLICIES = (
    ("cim-wellbeing", "CIM, U = w (held-out model)"),
    ("cim-trust", "CIM, U = t (held-out model)"),
    ("cim-tradeoff", "CIM, U = w + wO - C (held-out model)"),
    ("lookahead", "look-ahead H events, U = w, study alternation, intentions stated (held-out model)"),
    ("follow-intention", "follow the stated intention"),
    ("always-yield", "always yield"),
    ("always-unyield", "always unyield"),
    ("study-random", "the study's own random assignment (P(yield) = 1/2): the logged data"),
    ("shipped-cim-wellbeing", "CIM, U = w, shipped model (fitted on all riders: in-sample)"),
)
