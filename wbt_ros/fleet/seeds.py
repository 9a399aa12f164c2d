"""Seeds per partition: a block's random stream depends on (seed, block index) only.

Why: a result must not depend on how many workers ran the blocks, or in which order they
finished.  ``numpy.random.SeedSequence([seed, block])`` gives statistically independent
streams for different blocks (numpy's documented way to seed parallel work) and the same
stream for the same block wherever it runs.
"""

from __future__ import annotations

import numpy as np


def block_seed(seed: int, block: int) -> int:
    """The integer seed of block ``block`` of a run seeded with ``seed`` (a 64-bit value)."""
    return int(np.random.SeedSequence([int(seed), int(block)]).generate_state(1, np.uint64)[0])
