"""Tidy event logs sampled from a known model: data for which the right answers are known.

The generative story is the one the fitting code assumes (:mod:`wbt_ros.fitting.estimators.transitions`):

* event 0's measured state (w, t) is drawn from the model's initial slice
  ``P(t[k-1]) P(w[k-1] | t[k-1])`` (the prior describes the state measured after the first
  event, whatever that event's action);
* every later event is one step of the R-DBN (scooter contributes: intention drawn from
  ``P(i | w[k-1])``, then ``t[k] | t[k-1], aR, al`` and ``w[k] | w[k-1], al, t[k]``) or of the
  O-DBN (robot contributes: ``t[k] | t[k-1]``, ``w[k] | w[k-1], aO, t[k]``);
* actions are uniform (the model's fixed roots); a scooter event at position 0 draws its
  intention from the initial slice's well-being marginal.

Likert answers are drawn uniformly inside each bin's Likert interval (the bin edges
``LIKERT_EDGES`` clipped to [1, 7]), so :func:`~wbt_ros.model.likert_to_bin` of every answer
gives back the sampled bin.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from ...model.definition import LIKERT_EDGES, LIKERT_MAX, LIKERT_MIN
from ...model.model_file import WBTModel
from .event_log import validate_events

STUDY_SEQUENCE = ("robot", "scooter", "robot", "scooter")


def likert_in_bin(bins: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A Likert value on [1, 7] inside each bin's interval (right-closed, as the discretiser)."""
    lo = np.maximum(LIKERT_EDGES[bins], LIKERT_MIN)
    hi = np.minimum(LIKERT_EDGES[bins + 1], LIKERT_MAX)
    u = rng.uniform(0.0, 1.0, size=len(bins))
    # (lo, hi]: 1 - u is in (0, 1], so lo itself (the bin below's upper edge) is never drawn
    return lo + (1.0 - u) * (hi - lo) if len(bins) else np.zeros(0)


def _draw(p_columns: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One categorical draw per row of ``p_columns`` (n, card)."""
    cum = np.cumsum(p_columns, axis=1)
    u = rng.uniform(0.0, 1.0, size=(len(p_columns), 1)) * cum[:, -1:]
    return np.minimum((u > cum).sum(axis=1), p_columns.shape[1] - 1)


def sample_states(
    model: WBTModel, n_participants: int, rng: np.random.Generator, sequence: Sequence[str] = STUDY_SEQUENCE
) -> dict[str, np.ndarray]:
    """Sampled bins and actions, arrays of shape ``(n_participants, len(sequence))``.

    Keys: ``w``, ``t`` (bins after each event), ``action`` (0/1), ``intention`` (0/1, -1 for
    robot events), ``scooter`` (bool).
    """
    n, k_max = n_participants, len(sequence)
    for who in sequence:
        if who not in ("robot", "scooter"):
            raise ValueError(f"sequence entries must be 'robot' or 'scooter', got {who!r}")
    w = np.zeros((n, k_max), dtype=np.int64)
    t = np.zeros((n, k_max), dtype=np.int64)
    action = rng.integers(0, 2, size=(n, k_max))
    intention = np.full((n, k_max), -1, dtype=np.int64)
    scooter = np.array([who == "scooter" for who in sequence])

    p_t0 = model.tensor("initial", "t[k-1]")
    p_w0 = model.tensor("initial", "w[k-1]")  # (w, t)
    p_i = model.tensor("r_dbn", "i[k]")  # (i, w)
    # the filter's wide layouts (definition.WIDE_SPECS): the same numbers for a paper-shaped model
    p_t_r = model.wide_tensor("r_dbn", "t[k]")  # (t', t, aR, al, w)
    p_w_r = model.wide_tensor("r_dbn", "w[k]")  # (w', w, al, t', t, aR)
    p_t_o = model.wide_tensor("o_dbn", "t[k]")  # (t', t, w, aO)
    p_w_o = model.wide_tensor("o_dbn", "w[k]")  # (w', w, aO, t', t)

    t[:, 0] = _draw(np.tile(p_t0, (n, 1)), rng)
    w[:, 0] = _draw(p_w0[:, t[:, 0]].T, rng)
    if scooter[0]:
        p_w_marg = p_w0 @ p_t0
        intention[:, 0] = _draw(np.tile(p_i @ p_w_marg, (n, 1)), rng)
    for k in range(1, k_max):
        wp, tp, a = w[:, k - 1], t[:, k - 1], action[:, k]
        if scooter[k]:
            i = _draw(p_i[:, wp].T, rng)
            al = (i == a).astype(np.int64)
            t[:, k] = _draw(p_t_r[:, tp, a, al, wp].T, rng)
            w[:, k] = _draw(p_w_r[:, wp, al, t[:, k], tp, a].T, rng)
            intention[:, k] = i
        else:
            t[:, k] = _draw(p_t_o[:, tp, wp, a].T, rng)
            w[:, k] = _draw(p_w_o[:, wp, a, t[:, k], tp].T, rng)
    return {"w": w, "t": t, "action": action, "intention": intention, "scooter": np.tile(scooter, (n, 1))}


def sample_event_log(
    model: WBTModel,
    n_participants: int,
    rng: np.random.Generator,
    sequence: Sequence[str] = STUDY_SEQUENCE,
    prefix: str = "s",
    validate: bool = True,
) -> pd.DataFrame:
    """A tidy event log (the fitting helper's in-memory format) sampled from ``model``.

    Participant ids are ``f"{prefix}{number:05d}"`` so that sorting keeps sampling order.
    ``validate`` runs it through ``event_log.validate_events`` (row by row: skip it for very
    large logs; the columns are built in the validated dtypes either way).
    """
    s = sample_states(model, n_participants, rng, sequence)
    n, k_max = s["w"].shape
    flat = {key: v.reshape(-1) for key, v in s.items()}
    scooter = flat["scooter"]
    act = flat["action"]

    def nullable(values: np.ndarray, present: np.ndarray) -> pd.api.extensions.ExtensionArray:
        return pd.array([int(v) if p else pd.NA for v, p in zip(values, present)], dtype="Int64")

    df = pd.DataFrame(
        {
            "participant": np.repeat([f"{prefix}{p:05d}" for p in range(n)], k_max).astype(object),
            "event": np.tile(np.arange(k_max), n).astype(np.int64),
            "contributor": np.where(scooter, "scooter", "robot").astype(object),
            "robot_action": nullable(act, ~scooter),
            "scooter_action": nullable(act, scooter),
            "intention": nullable(flat["intention"], flat["intention"] >= 0),
            "wellbeing": likert_in_bin(flat["w"], rng),
            "trust": likert_in_bin(flat["t"], rng),
        }
    )
    for col in ("participant", "contributor"):  # pandas 3 would infer its str dtype
        df[col] = df[col].astype(object)
    if validate:
        df = validate_events(df, where="<synthetic>")
    return df
