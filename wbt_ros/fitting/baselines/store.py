"""Where the baselines' held-out predictions go: one :class:`PartialPredictions` per (baseline, setting).

Every baseline fills its part of the same store fold by fold (or all folds at once), so the
store's layout -- which baseline predicts which targets in which setting -- is defined here once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...model.definition import N_BINS
from ..crossval.predictions import ScoredRows

#: The baselines, as named in the store and in the results (``baselines.<name>...``).
NAMES = ("persistence", "majority", "logistic", "beta_reputation")


@dataclass
class PartialPredictions:
    """One baseline's predictions of the scored rows in one setting; None: a target it does not predict."""

    w: np.ndarray | None
    t: np.ndarray | None
    i: np.ndarray | None


def ensure_store(store: dict, scored: ScoredRows) -> None:
    """Give an empty store every (baseline, setting) entry, zero-filled over the scored rows."""
    if not store:
        for name, settings in (
            ("persistence", ("one_step",)),
            ("majority", ("one_step", "open_loop")),
            ("logistic", ("one_step", "open_loop")),
            ("beta_reputation", ("one_step", "open_loop")),
        ):
            for s in settings:
                trust_only = name == "beta_reputation"
                store[(name, s)] = PartialPredictions(
                    None if trust_only else np.zeros((len(scored.w), N_BINS)),
                    np.zeros((len(scored.t), N_BINS)),
                    None if trust_only else np.zeros(len(scored.i)),
                )
