"""A progress bar on stderr for the long offline runs (fleet partitions, simulated trips).

Optional by design: tqdm comes with the 'fit' extra, and without it, or when the caller did not
ask for one, there is no bar (``None``) and the run is otherwise the same.  Callers update the
bar themselves (``bar.update(n)``) and close it.  Standard library only until a bar is made.
"""

from __future__ import annotations

import sys
from typing import Any


def progress_bar(total: int, enabled: bool, desc: str, unit: str, unit_scale: bool = False) -> Any:
    """A tqdm bar of ``total`` ``unit``\\ s labelled ``desc``; None when not ``enabled`` or without tqdm."""
    if not enabled:
        return None
    try:
        from tqdm import tqdm  # optional (the 'fit' extra): no bar without it
    except ImportError:
        return None
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, unit_scale=unit_scale)
