"""Likelihood of a rider's self-report given the true bin (configurable, not fitted).

A report ``r`` on 1..7 is discretised with the model's own edges into bin ``j``; the
likelihood of true bin ``b`` is a discretised Gaussian on bin indices,
``P(j | b) = exp(-(j - b)^2 / (2 sd^2)) / Z_b`` (columns normalised over ``j``).  ``sd_bins``
expresses how far a self-report may sit from the state the model tracks (answer noise,
questionnaire granularity): 0 makes a report exact hard evidence, large values make it
nearly uninformative.  The default, 0.5 bins, is an assumption, documented in docs/model.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.definition import N_BINS
from ..model.discretize import likert_to_bin

DEFAULT_SD_BINS = 0.5


@dataclass(frozen=True)
class ReportLikelihood:
    sd_bins: float = DEFAULT_SD_BINS

    def __post_init__(self):
        if not (isinstance(self.sd_bins, (int, float)) and math.isfinite(self.sd_bins) and self.sd_bins >= 0):
            raise ValueError(f"report sd_bins must be a finite number >= 0, got {self.sd_bins!r}")

    def matrix(self) -> np.ndarray:
        """``M[j, b] = P(report bin j | true bin b)``; each column sums to 1."""
        idx = np.arange(N_BINS)
        if self.sd_bins == 0:
            return np.eye(N_BINS)
        m = np.exp(-((idx[:, None] - idx[None, :]) ** 2) / (2.0 * self.sd_bins**2))
        return m / m.sum(axis=0, keepdims=True)

    def likelihood(self, score: float) -> np.ndarray:
        """Likelihood over the 6 true bins of a report ``score`` on 1..7."""
        return self.matrix()[likert_to_bin(score)]
