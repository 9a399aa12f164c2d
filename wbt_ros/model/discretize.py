"""Likert 1..7 answers to the model's 6 bins (the paper's equal-width discretisation)."""

from __future__ import annotations

import math

import numpy as np

from .definition import LIKERT_EDGES, LIKERT_MAX, LIKERT_MIN


def likert_to_bin(score: float) -> int:
    """Bin index 0..5 of a Likert score on 1..7 (a mean of items may be fractional).

    Bins are right-closed, ``(e[i], e[i+1]]``, as ``pandas.cut`` with the authors' edges, so
    1 falls in bin 0 and 7 in bin 5.  Raises ``ValueError`` outside [1, 7] or for NaN.
    """
    if not isinstance(score, (int, float, np.integer, np.floating)) or math.isnan(score):
        raise ValueError(f"Likert score must be a number in [1, 7], got {score!r}")
    if not LIKERT_MIN <= score <= LIKERT_MAX:
        raise ValueError(f"Likert score must be in [1, 7], got {score!r}")
    return int(np.digitize(score, LIKERT_EDGES[1:-1], right=True))


def likert_to_bins(scores) -> np.ndarray:
    """Vectorised :func:`likert_to_bin` (raises on any value outside [1, 7])."""
    arr = np.asarray(scores, dtype=float)
    if np.isnan(arr).any() or (arr < LIKERT_MIN).any() or (arr > LIKERT_MAX).any():
        raise ValueError("Likert scores must be numbers in [1, 7]")
    return np.digitize(arr, LIKERT_EDGES[1:-1], right=True).astype(int)
