"""The checked form of a BeliefTracker's checkpoint state (``BeliefTracker.state_dict``).

Strict: types at every level (a JSON ``true`` is not a count, a string is not a vector),
probability vectors that are finite, non-negative and sum to 1, identities within the bounds
of :mod:`.text_bounds`, at most ``max_other_agents`` road users.  One CheckpointError line.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model.definition import N_BINS
from . import belief as B
from .checkpoint import CheckpointError
from .json_checks import is_int
from .kernels import N_JOINT
from .text_bounds import identity_problem

IDLE, ROBOT_TURN, DECISION_OPEN = "idle", "robot_turn", "decision_open"
#: Agent id of the other road user when a producer names none (the dyadic case).
DEFAULT_AGENT = ""


def parse_tracker_state(
    fingerprint: str, state: Any, where: str = "checkpoint", max_agents: int | None = None
) -> tuple:
    """The checked values of ``BeliefTracker.state_dict`` (belief, phase, intention, count, agent,
    others, previous intention); CheckpointError naming the fault."""
    if not isinstance(state, dict):
        raise CheckpointError(f"{where}: belief state is not a mapping")
    if state.get("model_fingerprint") != fingerprint:
        raise CheckpointError(f"{where}: written for another model (fingerprint mismatch)")
    try:
        wt = _probability_vector(state["wt"], N_JOINT, "wt", where)
        wo = _probability_vector(state["wo"], N_BINS, "wo", where)
        phase, intention, count = state["phase"], state["intention"], state["events_processed"]
        previous = state.get("previous_intention")
    except KeyError as exc:
        raise CheckpointError(f"{where}: missing field {exc}") from None
    if (
        phase not in (IDLE, ROBOT_TURN, DECISION_OPEN)
        or not _is_index_or_none(intention)
        or (intention is not None and phase != DECISION_OPEN)
        or not (is_int(count) and count >= 0)
        or not _is_index_or_none(previous)
    ):
        raise CheckpointError(f"{where}: inconsistent protocol state")
    agent, others_raw = state.get("agent", DEFAULT_AGENT), state.get("others", {})
    if (
        not (agent is None or identity_problem(agent, "agent") is None)
        or not isinstance(others_raw, dict)
        or (agent is None and others_raw)
        or (max_agents is not None and len(others_raw) + 1 > max_agents)
    ):
        raise CheckpointError(f"{where}: malformed agent table")
    others = {}
    for name, vec in others_raw.items():
        problem = identity_problem(name, "other road user")
        if problem or name == agent:
            raise CheckpointError(f"{where}: agent table: {problem or f'{name!r} is also the focused one'}")
        others[name] = _probability_vector(vec, N_BINS, f"wO of agent {name!r}", where)
    return B.Belief(wt, wo), phase, intention, count, agent, others, previous


def _is_index_or_none(value: Any) -> bool:
    return value is None or (is_int(value) and value in (0, 1))


def _probability_vector(value: Any, size: int, name: str, where: str) -> np.ndarray:
    """A float64 probability vector of length ``size`` from JSON (a list of numbers), or CheckpointError."""
    if (
        not isinstance(value, list)
        or len(value) != size
        or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in value)
    ):
        raise CheckpointError(f"{where}: belief '{name}' is not a list of {size} numbers")
    arr = np.asarray(value, dtype=float)
    if not np.isfinite(arr).all() or (arr < 0).any() or abs(arr.sum() - 1) > 1e-9:
        raise CheckpointError(f"{where}: belief '{name}' is not a probability vector of length {size}")
    return arr
