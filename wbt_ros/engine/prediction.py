"""Open-loop prediction: the belief n events ahead under given future actions."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from ..model.definition import BIN_VALUES
from .belief import Belief, condition_on_intention, prior, robot_step, scooter_step
from .kernels import CompiledModel

#: A planned event: ("robot", action) or ("scooter", action) or ("scooter", action, intention).
PlannedEvent = Sequence


def predict(cm: CompiledModel, b: Belief, future: Iterable[PlannedEvent]) -> list[Belief]:
    """Beliefs after each planned event (intention marginalised unless given)."""
    out = []
    for ev in future:
        kind, action = ev[0], int(ev[1])
        if kind == "robot":
            b = robot_step(cm, b, action)
        elif kind == "scooter":
            intention = int(ev[2]) if len(ev) > 2 and ev[2] is not None else None
            if intention is not None:
                b = condition_on_intention(cm, b, intention)
            b = scooter_step(cm, b, action, intention)
        else:
            raise ValueError(f"planned event kind must be 'robot' or 'scooter', got {kind!r}")
        out.append(b)
    return out


def scooter_curve(
    cm: CompiledModel, action: int, aligned: bool, n_events: int = 10, start: Belief | None = None
) -> dict[str, np.ndarray]:
    """Expected w, t, wO over ``n_events`` consecutive scooter events (paper Fig. 5).

    Action and alignment are fixed evidence at every event; alignment with a known action
    fixes the intention (aligned: i = aR), so each event conditions on that intention, as
    observing ``al[k]`` would in the unrolled network.  Index 0 is the starting belief.
    """
    b = prior(cm) if start is None else start
    intention = action if aligned else 1 - action
    beliefs = [b] + predict(cm, b, [("scooter", action, intention)] * n_events)
    return {
        "event": np.arange(n_events + 1),
        "w": np.array([x.w @ BIN_VALUES for x in beliefs]),
        "t": np.array([x.t @ BIN_VALUES for x in beliefs]),
        "wO": np.array([x.wo @ BIN_VALUES for x in beliefs]),
    }
