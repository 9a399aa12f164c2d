"""Expected counts per rider CPD: what a rider's completed trips add to the population model.

A rider's counts are, per personalised CPD, a table in the model's tensor layout
``(card, *parent_cards)`` (parents in ``wbt_ros/model/definition.py``'s order, exactly the
shape of the CPD it updates), summed over trips, plus the number of trips.  Expected counts
are real numbers (a latent state contributes its posterior probability), not integers.

Personalised: the rider's own CPDs -- the initial ``t[k-1]``, ``w[k-1] | t[k-1]``, the
R-DBN's ``i[k]``, ``t[k]``, ``w[k]`` and the O-DBN's ``t[k]``, ``w[k]``.  Not personalised: the
other road user's ``wO`` CPDs (they describe the robot, not the rider, and are never measured)
and the fixed ones (alignment, action roots).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model.model_file import WBTModel

#: (section, variable) of every CPD personalisation updates, in a fixed order (the store's).
PERSONALISED_CPDS: tuple[tuple[str, str], ...] = (
    ("initial", "t[k-1]"),
    ("initial", "w[k-1]"),
    ("r_dbn", "i[k]"),
    ("r_dbn", "t[k]"),
    ("r_dbn", "w[k]"),
    ("o_dbn", "t[k]"),
    ("o_dbn", "w[k]"),
)


def count_shapes(model: WBTModel) -> dict[tuple[str, str], tuple[int, ...]]:
    """Shape of each personalised CPD's counts for ``model`` (its intention may read ``ip``)."""
    return {key: model.spec(*key).tensor_shape for key in PERSONALISED_CPDS}


@dataclass
class RiderCounts:
    """Summed expected counts of a rider's completed trips under one population model.

    ``fingerprint``: the population model's fingerprint (counts for another model are never
    applied to this one); ``trips``: completed trips summed in; ``tables``: per personalised
    CPD, the counts in tensor layout.
    """

    fingerprint: str
    trips: int = 0
    tables: dict[tuple[str, str], np.ndarray] = field(default_factory=dict)

    def add(self, other: RiderCounts) -> RiderCounts:
        """The sum of two sets of counts of the same model (a new object)."""
        if other.fingerprint != self.fingerprint:
            raise ValueError("counts of different models cannot be added")
        if set(other.tables) != set(self.tables):
            raise ValueError("counts with different CPDs cannot be added")
        tables = {key: self.tables[key] + other.tables[key] for key in self.tables}
        return RiderCounts(self.fingerprint, self.trips + other.trips, tables)

    def check(self, model: WBTModel) -> None:
        """Raise ValueError (one line) unless these counts fit ``model``'s CPDs."""
        if self.fingerprint != model.fingerprint():
            raise ValueError("these counts belong to another model (fingerprint differs)")
        shapes = count_shapes(model)
        if set(self.tables) != set(shapes):
            raise ValueError(f"counts hold CPDs {sorted(self.tables)}, expected {sorted(shapes)}")
        for key, shape in shapes.items():
            table = self.tables[key]
            if table.shape != shape:
                raise ValueError(f"counts of {key[0]}/{key[1]} have shape {table.shape}, expected {shape}")
            if not np.all(np.isfinite(table)) or np.any(table < 0):
                raise ValueError(f"counts of {key[0]}/{key[1]} must be finite and non-negative")
        if self.trips < 0:
            raise ValueError(f"trip count must be >= 0, got {self.trips}")

    def to_vector(self) -> np.ndarray:
        """All tables flattened in ``PERSONALISED_CPDS`` order (float64): the store's blob."""
        return np.concatenate([self.tables[key].ravel() for key in PERSONALISED_CPDS]).astype("<f8")

    @classmethod
    def from_vector(cls, model: WBTModel, vector: np.ndarray, trips: int) -> RiderCounts:
        """Inverse of :meth:`to_vector` for ``model``'s shapes (ValueError on a wrong length)."""
        shapes = count_shapes(model)
        sizes = [int(np.prod(shapes[key])) for key in PERSONALISED_CPDS]
        if vector.shape != (sum(sizes),):
            raise ValueError(f"counts vector holds {vector.size} numbers, this model needs {sum(sizes)}")
        tables, start = {}, 0
        for key, size in zip(PERSONALISED_CPDS, sizes):
            tables[key] = np.array(vector[start : start + size], dtype=float).reshape(shapes[key])
            start += size
        return cls(model.fingerprint(), trips, tables)


def zero_counts(model: WBTModel) -> RiderCounts:
    """No trips yet: zero tables of ``model``'s shapes."""
    return RiderCounts(model.fingerprint(), 0, {key: np.zeros(shape) for key, shape in count_shapes(model).items()})
