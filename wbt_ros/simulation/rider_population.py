"""Simulated riders who really differ: CPDs drawn around the fitted model (hierarchical Dirichlet).

Each rider's personalised CPD column ``u`` (the rider's own CPDs, as
:data:`~wbt_ros.riders.counts.PERSONALISED_CPDS`) is drawn from
``Dirichlet(concentration * P_pop(. | u))``: the population model is the riders' mean, and
``concentration`` their spread (small = riders differ a lot, large = everyone is the
population).  It is the same prior the personalisation puts on a rider at strength ``s``, so
the default concentration is the strength personalisation chose on the study by held-out
evidence (1 pseudo-count per column; see docs/riders.md) -- an assumption the simulated
learning curves rest on, not a measurement of the riders' spread (two events a ride, a grid,
the one-pass approximation).  The other road user's ``wO``
CPDs stay the population's.
"""

from __future__ import annotations

import numpy as np

from ..model.model_file import WBTModel
from ..riders.counts import PERSONALISED_CPDS

#: Columns are floored at this probability before drawing (a zero population entry would give
#: a Dirichlet parameter 0); it keeps every rider's CPDs strictly positive.
FLOOR = 1e-6


def sample_rider(population: WBTModel, concentration: float, rng: np.random.Generator) -> WBTModel:
    """One rider's CPDs: every personalised column drawn around the population's."""
    if not (np.isfinite(concentration) and concentration > 0):
        raise ValueError(f"concentration must be a finite number > 0, got {concentration!r}")
    cpds = {section: dict(tables) for section, tables in population.cpds.items()}
    for section, variable in PERSONALISED_CPDS:
        p = population.cpds[section][variable]
        columns = p.reshape(p.shape[0], -1).T  # (columns, card)
        alpha = concentration * np.maximum(columns, FLOOR)
        drawn = rng.gamma(alpha)  # Dirichlet by normalised gammas (vectorised over columns)
        drawn = np.maximum(drawn, 1e-300)
        drawn /= drawn.sum(axis=1, keepdims=True)
        cpds[section][variable] = drawn.T.reshape(p.shape)
    return WBTModel(cpds=cpds, metadata={"origin": f"simulated rider, concentration {concentration:g}"})
